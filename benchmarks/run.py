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

The same tables as Markdown (:func:`format_markdown`: date, machine, command, then each module's tables
and notes) go to ``--md FILE``; by default the whole set writes docs/BENCHMARKS.md, and a run of some
modules (``--only``) writes a sibling, docs/BENCHMARKS-<names>.md, so that the page of the whole set
only ever shows one complete run. ``BENCH_QUICK=1`` runs (few repeats) write no Markdown unless
``--md`` is given; ``--md ''`` writes none.

Usage: ``python -m benchmarks.run [--only NAME ...] [--out FILE] [--md FILE]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import textwrap
import time
import traceback
from pathlib import Path

from cobra_cli.io import write_json, write_text

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs"
#: environment variables that change what the benchmarks run (written into the command line of the page)
ENV_KNOBS = ("BENCH_QUICK", "COBRA_BENCH_BATCH_MAPS", "COBRA_BENCH_MUJOCO_REPEATS", "COBRA_BENCH_SQPMETHOD")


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


def wrap_notes(notes: str, width: int = 110) -> str:
    """Notes with each line longer than ``width`` wrapped (continuation lines keep its indent + 2)."""
    out: list[str] = []
    for line in notes.rstrip().splitlines():
        ind = line[: len(line) - len(line.lstrip())]
        out += textwrap.wrap(line, width, subsequent_indent=ind + "  ", break_on_hyphens=False) or [""]
    return "\n".join(out)


def _md_cell(v: object) -> str:
    return _fmt(v).replace("|", "\\|").replace("\n", " ")


def markdown_table(results: dict) -> str:
    """One Markdown table of results (rows and columns as :func:`format_table`)."""
    cols: list[str] = []
    for row in results.values():
        for k in row if isinstance(row, dict) else ["value"]:
            if k not in cols:
                cols.append(k)
    out = ["| " + " | ".join(["name", *cols]) + " |", "|" + " --- |" * (len(cols) + 1)]
    for name, r in results.items():
        d = r if isinstance(r, dict) else {"value": r}
        out.append("| " + " | ".join([_md_cell(name), *(_md_cell(d.get(c, "")) for c in cols)]) + " |")
    return "\n".join(out)


def format_markdown(report: dict, command: str) -> str:
    """The page of one run: date, machine, command, the modules run, then per module its tables (grouped
    as :func:`format_report`) and its notes. report: the bench-results.json dict."""
    m = report["machine"]
    benches = report["benchmarks"]
    lines = [
        "# Benchmarks",
        "",
        "Generated by `benchmarks/run.py` (do not edit by hand: run the command again).",
        "",
        f"- date: {report['started']}",
        f"- machine: {m['cpus']} CPUs, Python {m['python']}, {m['platform']}",
        f"- command: `{command}`",
        "- modules: " + (", ".join(f"{n} ({b['wall_s']:.0f} s)" for n, b in benches.items()) or "none"),
    ]
    for name, b in benches.items():
        lines += ["", f"## {b['title']}", "", f"`benchmarks/{name}.py`", ""]
        results = b["results"]
        groups: dict[str, dict] = {}
        for rname, r in results.items():
            groups.setdefault(str(rname).split("/", 1)[0], {})[rname] = r
        if all(not isinstance(r, dict) for r in results.values()) or len(groups) == 1:
            lines.append(markdown_table(results))
        else:
            for g, rows in groups.items():
                lines += [f"### {g}", "", markdown_table(rows), ""]
        if b.get("notes"):
            lines += ["", "```text", wrap_notes(b["notes"]), "```"]
    return "\n".join(lines).rstrip() + "\n"


def default_markdown_path(only: list[str] | None, names: list[str]) -> Path | None:
    """docs/BENCHMARKS.md for the whole set, docs/BENCHMARKS-<names>.md for an --only run, None for a
    BENCH_QUICK run."""
    if os.environ.get("BENCH_QUICK") == "1":
        return None
    if not only:
        return DOCS / "BENCHMARKS.md"
    return DOCS / f"BENCHMARKS-{'-'.join(n.removeprefix('bench_') for n in names) or 'none'}.md"


def command_line(argv: list[str]) -> str:
    """The command as it can be typed again: the environment knobs set, then python -m benchmarks.run ARGV."""
    env = [f"{k}={os.environ[k]}" for k in ENV_KNOBS if k in os.environ]
    return " ".join([*env, "python -m benchmarks.run", *argv])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="benchmark module names (bench_x or x)")
    ap.add_argument("--out", default="bench-results.json", help="result file (default: bench-results.json)")
    ap.add_argument("--md", default=None, help="Markdown page of the tables ('' = none; default: docs/BENCHMARKS.md "
                    "for the whole set, docs/BENCHMARKS-<names>.md with --only, none with BENCH_QUICK=1)")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    names = discover(args.only)
    report: dict = {
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform()},
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "benchmarks": {},
    }
    failed = 0
    for name in names:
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
            print(wrap_notes(notes))
        print(f"({name}: {wall:.1f} s)\n", flush=True)
    write_json(args.out, report)
    print(f"wrote {args.out}")
    md = default_markdown_path(args.only, names) if args.md is None else (Path(args.md) if args.md else None)
    if md is not None:
        write_text(md, format_markdown(report, command_line(argv)))
        print(f"wrote {md}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
