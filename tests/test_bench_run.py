"""benchmarks/run.py's Markdown page (docs/BENCHMARKS.md): the tables of a run, its date, machine and command."""

from __future__ import annotations

import json
import sys
import types

from benchmarks import run  # pyproject's pytest pythonpath puts the repo root on sys.path

FAKE = {
    "machine": {"cpus": 2, "python": "3.11.7", "platform": "Linux-test"},
    "started": "2026-12-22T13:00:00Z",
    "benchmarks": {
        "bench_alpha": {
            "title": "alpha things",
            "notes": "what is timed: everything | nothing",
            "wall_s": 12.3,
            "results": {
                "solve/fast": {"median_ms": 1.23456, "p95_ms": 2.5, "met": True},
                "solve/slow": {"median_ms": 40.0, "note": "a|b"},
                "plan/map": {"wall_s": 3.0},
            },
        },
        "bench_beta": {"title": "beta", "notes": "", "wall_s": 1.0, "results": {"rtf": 31.25, "ok": False}},
    },
}


def _table_rows(text: str, header_start: str) -> list[list[str]]:
    """The rows (cells stripped) of the Markdown table whose header line starts with header_start."""
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[i:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return rows


def test_markdown_page_has_the_tables_date_machine_and_command() -> None:
    md = run.format_markdown(FAKE, "COBRA_BENCH_BATCH_MAPS=4 python -m benchmarks.run")
    assert "2026-12-22T13:00:00Z" in md
    assert "2 CPUs, Python 3.11.7, Linux-test" in md
    assert "`COBRA_BENCH_BATCH_MAPS=4 python -m benchmarks.run`" in md
    assert "bench_alpha (12 s), bench_beta (1 s)" in md
    assert "## alpha things" in md and "## beta" in md
    # grouped by the prefix before '/', one table per group, each row's cells in the column order
    assert "### solve" in md and "### plan" in md
    solve = _table_rows(md, "| name | median_ms")
    assert solve[0] == ["name", "median_ms", "p95_ms", "met", "note"]
    assert solve[2] == ["solve/fast", "1.235", "2.5", "True", ""]
    assert solve[3] == ["solve/slow", "40", "", "", "a\\|b"]  # a '|' in a cell is escaped
    assert len(solve) == 4
    flat = _table_rows(md, "| name | value")
    assert flat[2:] == [["rtf", "31.25"], ["ok", "False"]]
    assert "what is timed: everything | nothing" in md  # notes verbatim, in a code block


def test_default_page_paths(monkeypatch) -> None:
    monkeypatch.delenv("BENCH_QUICK", raising=False)
    assert run.default_markdown_path(None, ["bench_a", "bench_b"]) == run.DOCS / "BENCHMARKS.md"
    assert run.default_markdown_path(["nmpc"], ["bench_nmpc"]) == run.DOCS / "BENCHMARKS-nmpc.md"
    monkeypatch.setenv("BENCH_QUICK", "1")
    assert run.default_markdown_path(None, ["bench_a"]) is None
    assert run.command_line(["--only", "x"]) == "BENCH_QUICK=1 python -m benchmarks.run --only x"


def test_main_writes_results_and_page(tmp_path, monkeypatch) -> None:
    mod = types.ModuleType("benchmarks.bench_fake")
    mod.TITLE = "fake bench"
    mod.run = lambda: {"row/a": {"ms": 2.0}, "row/b": {"ms": 3.0}}
    broken = types.ModuleType("benchmarks.bench_broken")

    def boom() -> dict:
        raise RuntimeError("no solver")

    broken.run = boom
    monkeypatch.setitem(sys.modules, "benchmarks.bench_fake", mod)
    monkeypatch.setitem(sys.modules, "benchmarks.bench_broken", broken)
    monkeypatch.setattr(run, "discover", lambda only=None: ["bench_broken", "bench_fake"])
    out, md = tmp_path / "r.json", tmp_path / "B.md"
    assert run.main(["--out", str(out), "--md", str(md)]) == 1  # one module failed
    rep = json.loads(out.read_text())
    assert rep["benchmarks"]["bench_fake"]["results"]["row/b"]["ms"] == 3.0
    page = md.read_text()
    assert "## fake bench" in page and "| row/b | 3 |" in page
    assert "RuntimeError: no solver" in page
    assert f"--md {md}" in page
    assert run.main(["--out", str(out), "--md", ""]) == 1 and not (tmp_path / "BENCHMARKS.md").exists()


def test_notes_are_wrapped_keeping_the_indent() -> None:
    text = run.wrap_notes("short\n  " + "word " * 60, width=40)
    lines = text.splitlines()
    assert lines[0] == "short" and all(len(line) <= 40 for line in lines)
    assert lines[1].startswith("  word") and all(line.startswith("    word") for line in lines[2:])
    assert text.split() == ("short\n  " + "word " * 60).split()
