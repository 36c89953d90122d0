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


# ---- --config: every section reaches every stage that reads it, or is refused ----------------------------
_FAST_GAIT = "nmpc:\n  formulation: condensed\n  solver: gauss-newton\n  max_iter: 10\n  time_limit_s: 1.0\n" \
             "planning:\n  gait_fallback_paths: []\n"


def test_a_cpg_section_reaches_the_gait_stage_and_the_commands_that_regenerate_its_joints(tmp_path: Path) -> None:
    """`cobra plan --config F` with a `cpg:` section plans with those CPG settings: the plan's joints are
    those of the changed CPG, so export-gait and simulate with the same --config accept the plan and
    without it refuse it (the CPG settings differ)."""
    cfg = tmp_path / "f.yaml"
    cfg.write_text(_FAST_GAIT + "cpg:\n  mu: 8.0\n")
    plan = tmp_path / "o" / "plan.json"
    r = _run("plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path / "o"), "--config", str(cfg))
    assert r.returncode in (0, 1) and plan.exists(), r.stderr  # 1 s of simulated time: usually not reached
    ok = _run("export-gait", str(plan), "-o", str(tmp_path / "g.csv"), "--config", str(cfg))
    assert ok.returncode == 0, ok.stderr
    bad = _run("export-gait", str(plan), "-o", str(tmp_path / "g2.csv"))
    assert bad.returncode == 2 and "CPG settings differ" in bad.stderr
    ok = _run("simulate", str(plan), "--out", str(tmp_path / "s"), "--config", str(cfg))
    assert ok.returncode == 0, ok.stderr
    bad = _run("simulate", str(plan), "--out", str(tmp_path / "s2"))
    assert bad.returncode == 2 and "CPG settings differ" in bad.stderr


@pytest.mark.parametrize(("text", "expect"), [
    ("cgp:\n  mu: 5.0\n", "cgp: unknown section (did you mean 'cpg'?)"),
    ("planning: {}\nnmcp:\n  max_iter: 3\n", "nmcp: unknown section (did you mean 'nmpc'?)"),
    ("cobra:\n  name: x\n", "cobra: not read from --config (the robot description: --robot)"),
    ("cpg: 3\n", "cpg: expected a mapping of settings"),
])
def test_a_section_no_stage_reads_is_refused_with_one_line(tmp_path: Path, text: str, expect: str) -> None:
    cfg = tmp_path / "f.yaml"
    cfg.write_text(text)
    for args in (["plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path / "o")],
                 ["export-gait", "--gait", "sidewind-left", "--duration", "1", "-o", str(tmp_path / "g.csv")]):
        r = _run(*args, "--config", str(cfg))
        assert r.returncode == 2
        assert r.stderr.splitlines() == [r.stderr.strip()] and r.stderr.startswith(f"error: {cfg}: {expect}")
    assert not (tmp_path / "o").exists() and not (tmp_path / "g.csv").exists()


def test_config_file_sends_each_section_to_its_loader(tmp_path: Path) -> None:
    """A file of sections goes to every loader (each takes its own section or the defaults); a file without
    sections only to the command's own section; other commands' sections are accepted and left to them."""
    from cobra_cli.config import config_file
    from cobra_cli.control.stage import GaitSettings
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.robot.cpg import load_cpg_settings

    f = tmp_path / "f.yaml"
    f.write_text("cpg:\n  gamma: 12.0\nexport:\n  max_duration_s: 5.0\nrom:\n  epsilon_m: 0.02\n")
    cf = config_file(f, "cobra plan", ("planning", "cpg"), flat="planning")
    assert cf.sectioned and cf.path_for("cpg") == f and cf.path_for("nmpc") == f
    gs = GaitSettings.load(cf)
    assert gs.cpg.gamma == 12.0 and gs.rom.epsilon_m == 0.02 and gs.cpg.mu == load_cpg_settings().mu
    assert gs.planning == load_planning_settings()
    flat = tmp_path / "p.yaml"
    flat.write_text("clearance_m: 0.12\n")
    cf = config_file(flat, "cobra plan", ("planning", "cpg"), flat="planning")
    assert not cf.sectioned and cf.path_for("planning") == flat and cf.path_for("cpg") is None
    assert load_planning_settings(cf.path_for("planning")).clearance_m == 0.12
    assert GaitSettings.load(cf).cpg == load_cpg_settings()
    with pytest.raises(InvalidInput, match="expected sections|unknown section"):
        config_file(flat, "cobra simulate", ("cpg",))  # simulate has no section of its own


def test_validate_rom_reads_the_nmpc_section_of_its_config(tmp_path: Path, monkeypatch) -> None:
    """validate-rom's contact model is the NMPC's (configs/nmpc.yaml ``model``): a --config ``nmpc:`` section
    reaches it, next to the ``mujoco:`` one."""
    from typer.testing import CliRunner

    import cobra_cli.sim.validation as validation
    from cobra_cli.cli import app
    from cobra_cli.control.nmpc import load_nmpc_settings

    seen = {}

    class Stop(Exception):
        pass

    def fake_run(desc, gait, duration, settings, **kw):  # noqa: ANN001, ANN003
        seen.update(kw, settings=settings)
        raise Stop

    monkeypatch.setattr(validation, "run_validation", fake_run)
    eps = load_nmpc_settings().model.contact_epsilon_m * 2
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"nmpc:\n  model:\n    contact_epsilon_m: {eps}\nmujoco:\n  physics:\n    impratio: 2.0\n")
    res = CliRunner().invoke(app, ["validate-rom", "--out", str(tmp_path / "v"), "--config", str(cfg)])
    assert isinstance(res.exception, Stop), res.output
    assert seen["model_settings"].contact_epsilon_m == eps
    assert seen["settings"].physics.impratio == 2.0
