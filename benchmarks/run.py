"""``make bench``: run every ``benchmarks/bench_*.py`` module, print a table, write bench-results.json.

Interface for a benchmark module ``benchmarks/bench_<name>.py``:

- it exposes ``run() -> dict``: a mapping from a result name (a short string, e.g. ``"corridor/scattered"``)
  either to a number / string / boolean, or to a flat dict of them (e.g. ``{"ours_ms": 1.2, "ratio": 2.1,
  "target": "<= 3", "met": True}``; dict rows are printed as table columns). Use medians over repeats
  and measure any ratio within the same run. Values must be JSON-serialisable (numpy scalars are fine).
- optional ``TITLE`` (str) used as the section heading, and ``NOTES`` (str) printed under it: say there
  exactly what is timed (what is included and excluded).
- a module may read ``BENCH_QUICK=1`` from the environment to use fewer repeats (used by the tests).

Modules are imported and run in name order; one that raises is reported (``{"error": "..."}``) and the
others still run. Output: a plain text table per module on stdout and ``bench-results.json`` in the
current folder (or ``--out FILE``), written atomically, with the machine (CPU count, Python, platform).

Usage: ``python -m benchmarks.run [--only NAME ...] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time
import traceback
from pathlib import Path

from cobra_cli.io import write_json

HERE = Path(__file__).resolve().parent


def discover(only: list[str] | None = None) -> list[str]:
    names = sorted(p.stem for p in HERE.glob("bench_*.py"))
    if only:
        names = [n for n in names if n in only or n.removeprefix("bench_") in only]
    return names


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def format_table(title: str, results: dict) -> str:
    """Rows = result names; a row whose value is a dict spreads over columns (the union of the keys),
    a scalar goes in the column "value"."""
    cols: list[str] = []
    for row in results.values():
        for k in row if isinstance(row, dict) else ["value"]:
            if k not in cols:
                cols.append(k)
    head = ["name", *cols]
    rows = []
    for name, r in results.items():
        d = r if isinstance(r, dict) else {"value": r}
        rows.append([str(name), *(_fmt(d.get(c, "")) for c in cols)])
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))
    out = [f"== {title} ==", line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def format_report(title: str, results: dict) -> str:
    """One table per group of results; the group is the name's prefix before '/' (or the name)."""
    groups: dict[str, dict] = {}
    for name, r in results.items():
        groups.setdefault(str(name).split("/", 1)[0], {})[name] = r
    if all(not isinstance(r, dict) for r in results.values()):
        return format_table(title, results)
    return "\n".join(format_table(f"{title}: {g}", rows) for g, rows in groups.items())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="benchmark module names (bench_x or x)")
    ap.add_argument("--out", default="bench-results.json", help="result file (default: bench-results.json)")
    args = ap.parse_args(argv)
    report: dict = {
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform()},
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "benchmarks": {},
    }
    failed = 0
    for name in discover(args.only):
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(f"benchmarks.{name}")
            results = mod.run()
            title = getattr(mod, "TITLE", name)
            notes = getattr(mod, "NOTES", "")
        except Exception as exc:  # noqa: BLE001 - report and go on with the other modules
            failed += 1
            results = {"error": {"error": f"{type(exc).__name__}: {exc}"}}
            title, notes = name, traceback.format_exc(limit=3)
        wall = time.perf_counter() - t0
        report["benchmarks"][name] = {"title": title, "notes": notes, "wall_s": wall, "results": results}
        print(format_report(title, results))
        if notes:
            print(notes.rstrip())
        print(f"({name}: {wall:.1f} s)\n", flush=True)
    write_json(args.out, report)
    print(f"wrote {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
