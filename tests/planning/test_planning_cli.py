"""`cobra plan` end to end (subprocess: exit codes and the one-line errors come from main())."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, env=env, cwd=ROOT, timeout=180
    )


def test_plan_writes_json_and_png(tmp_path: Path) -> None:
    r = _run("plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path), "--until", "corridor")
    assert r.returncode == 0, r.stderr
    assert "corridor" in r.stdout and "plan.json" in r.stdout
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["format"] == "cobra-plan/2" and d["status"] == "corridor"
    assert d["map"]["name"] == "narrow-corridor" and d["map"]["file"].endswith("narrow_corridor.yaml")
    assert d["nominal_path"][0] == [0.0, 0.0] and d["nominal_path"][-1] == [0.6, 0.0]
    assert len(d["corridor"]) >= 1 and d["timings"]["corridor_s"] >= 0
    png = (tmp_path / "plan.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert r.stderr == ""


def test_until_path(tmp_path: Path) -> None:
    r = _run("plan", "maps/open_field.yaml", "--out", str(tmp_path / "p"), "--until", "path")
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert d["status"] == "path" and d["corridor"] is None and "corridor_s" not in d["timings"]


def test_no_path_exit_1_and_status(tmp_path: Path) -> None:
    m = tmp_path / "walled.yaml"
    m.write_text(
        "bounds: [-3, -3, 3, 3]\nstart: [0.0, -1.5, 0.0]\ngoal: [0.0, 1.5]\n"
        "obstacles:\n  - box: {center: [0.0, 0.0], size: [6.0, 0.2]}\n"
    )
    for planner in ("astar", "rrtconnect"):
        out = tmp_path / planner
        r = _run("plan", str(m), "--out", str(out), "--planner", planner, "--time-limit", "0.3", "--until", "corridor")
        assert r.returncode == 1
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "no collision-free path exists" in lines[0] and lines[0].startswith("error:")
        d = json.loads((out / "plan.json").read_text())
        assert d["status"] == "no_path" and d["nominal_path"] is None
        assert (out / "plan.png").exists()


@pytest.mark.parametrize(
    "text",
    ["bounds: [0, 0, 1]\nstart: [0, 0, 0]\ngoal: [1, 1]\n", "not: [valid", "bounds: [-3,-3,3,3]\nstrat: [0,0,0]\n"],
)
def test_invalid_map_exit_2_nothing_written(tmp_path: Path, text: str) -> None:
    m = tmp_path / "bad.yaml"
    m.write_text(text)
    r = _run("plan", str(m), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error:")
    assert not (tmp_path / "out").exists()


def test_bad_config_exit_2(tmp_path: Path) -> None:
    cfg = tmp_path / "planning.yaml"
    cfg.write_text("clearance_m: 0.1\ngrid_resolutoin_m: 0.05\n")
    r = _run("plan", "maps/open_field.yaml", "--out", str(tmp_path / "out"), "--config", str(cfg))
    assert r.returncode == 2 and "did you mean 'grid_resolution_m'" in r.stderr
    assert not (tmp_path / "out").exists()


def test_config_override_changes_the_plan(tmp_path: Path) -> None:
    cfg = tmp_path / "planning.yaml"
    cfg.write_text("planning:\n  clearance_m: 0.1\n  corridor_max_segment_m: 0.25\n")
    r = _run("plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path / "o"), "--config", str(cfg), "--until", "corridor")
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert len(d["corridor"]) == 3  # 0.6 m path in pieces of at most 0.25 m
