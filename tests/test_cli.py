"""The error handler of cobra_cli/cli.py (main) and the output checks of cobra_cli/io.py: every bad input
is one line on stderr and exit 2, before any work, and nothing is written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cobra_cli.errors import InvalidInput
from cobra_cli.io import check_output, write_text

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=120)


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["plan", "maps/open_field.yaml", "--planner", "nosuch", "--out", "OUT"], "'--planner'"),
        (["plan", "maps/open_field.yaml", "--seed", "-5", "--planner", "rrtconnect", "--out", "OUT"], "'--seed'"),
        (["plan", "--out", "OUT"], "Missing argument 'MAP'"),
        (["gaits", "--no-such-option"], "No such option: --no-such-option"),
        (["export-gait", "--gait", "sidewind-left", "--format", "xml", "--out", "OUT/g.xml"], "'--format'"),
        (["nosuchcommand"], "No such command 'nosuchcommand'"),
    ],
)
def test_usage_errors_are_one_line_and_exit_2(tmp_path: Path, args: list[str], expect: str) -> None:
    out = tmp_path / "out"
    r = _run(*[a.replace("OUT", str(out)) for a in args])
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: cobra") and expect in lines[0], r.stderr
    assert "--help" in lines[0] and r.stdout == ""
    assert not out.exists()


def test_no_arguments_prints_the_help() -> None:
    r = _run()
    assert r.returncode == 2 and "Usage: cobra" in r.stdout and "plan" in r.stdout


def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for args in (
        ["plan", "maps/narrow_corridor.yaml", "--out", str(blocker / "sub")],  # a parent is a file
        ["simulate", "--gait", "sidewind-left", "--duration", "1", "--out", str(blocker)],  # a file, not a folder
        ["generate-map", "--kind", "clutter", "--seed", "1", "-o", str(tmp_path)],  # a folder, not a file
        ["mjcf", "-o", str(blocker / "m.xml")],
    ):
        r = _run(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.count("\n") == 1 and "cannot write" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"] and blocker.read_text() == "x"


def test_check_output_accepts_new_and_existing_paths(tmp_path: Path) -> None:
    assert check_output(tmp_path / "new" / "deeper", folder=True) == tmp_path / "new" / "deeper"
    assert check_output(tmp_path, folder=True) == tmp_path
    assert check_output(tmp_path / "new" / "f.json", folder=False) == tmp_path / "new" / "f.json"
    assert not (tmp_path / "new").exists()  # creates nothing


def test_atomic_write_under_a_file_is_one_invalid_input_line(tmp_path: Path) -> None:
    """The backstop for paths check_output cannot foresee: the folder cannot be made."""
    (tmp_path / "f").write_text("x")
    with pytest.raises(InvalidInput, match="cannot write"):
        write_text(tmp_path / "f" / "x.json", "{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_a_folder_no_file_can_be_made_in_is_refused_even_for_root(tmp_path: Path) -> None:
    """/proc passes permission checks for root but takes no new files: the probe catches it before the
    pipeline runs (it used to run the whole plan and end in a traceback)."""
    with pytest.raises(InvalidInput, match=r"cannot write in /proc"):
        check_output("/proc/cobra-test-out", folder=True)
    r = _run("plan", "maps/narrow_corridor.yaml", "--out", "/proc/cobra-test-out")
    assert r.returncode == 2 and r.stderr.startswith("error: /proc/cobra-test-out: cannot write") and r.stdout == ""
