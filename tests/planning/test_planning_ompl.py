"""OMPL planners (cobra_cli/planning/ompl_planners.py): exact validity, seeds, logging, no leak noise."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.planning.geometry import FreeSpace, path_length
from cobra_cli.planning.ompl_planners import PLANNERS, plan_ompl
from cobra_cli.planning.pipeline import find_path
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.mapfile import load_map, load_world_settings, parse_map

ROOT = Path(__file__).resolve().parents[2]
ROOM = ROOT / "maps" / "corridor_room_turn.yaml"
# The runs end at the cost threshold or the iteration count; the wall-clock limit is only the safety
# net, generous so that a loaded machine does not end them first (2 s did, with two other jobs running)
ST = replace(PlanningSettings(), ompl_time_limit_s=10.0)


@pytest.mark.parametrize("planner", PLANNERS)
def test_each_planner_finds_an_exactly_valid_path(planner: str) -> None:
    w = load_map(ROOM, settings=load_world_settings())
    # PRM* always grows its roadmap for the whole time limit (OMPL's own timer)
    path = find_path(w, ST, planner, seed=1, time_limit=3.0 if planner == "prmstar" else 10.0)
    assert path is not None
    assert np.allclose(path[0], w.start[:2]) and np.allclose(path[-1], w.goal)
    assert FreeSpace.from_world(w, ST.clearance_m).path_valid(path)
    # the room detour is about 2.25 m; a sampled path after shortcutting is not much longer
    assert 2.2 < path_length(path) < 3.5


def test_unreachable_goal_returns_none() -> None:
    w = parse_map(
        """
bounds: [-3, -3, 3, 3]
start: [0.0, -1.5, 0.0]
goal: [0.0, 1.5]
obstacles:
  - box: {center: [0.0, 0.0], size: [6.0, 0.2]}
""",
        "walled.yaml", settings=load_world_settings()
    )
    free = FreeSpace.from_world(w, 0.1)
    assert plan_ompl(free, w.start, w.goal, "rrtconnect", 0.2, seed=0, max_iterations=2000) is None


def test_ompl_log_goes_to_python_logging(caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture) -> None:
    w = load_map(ROOM, settings=load_world_settings())
    free = FreeSpace.from_world(w, 0.1)
    capfd.readouterr()
    with caplog.at_level(logging.INFO, logger="cobra.ompl"):
        assert plan_ompl(free, w.start, w.goal, "rrtconnect", 1.0) is not None
    out, err = capfd.readouterr()
    assert "RRTConnect" not in out and "RRTConnect" not in err  # nothing printed by OMPL itself
    assert any("RRTConnect" in r.getMessage() for r in caplog.records if r.name == "cobra.ompl")


def _cli_plan(tmp: Path, planner: str, seed: int) -> tuple[dict, str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run(
        [sys.executable, "-m", "cobra_cli", "plan", str(ROOM), "--out", str(tmp), "--until", "path",
         "--planner", planner, "--seed", str(seed), "--time-limit", "5"],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return json.loads((tmp / "plan.json").read_text()), r.stderr


@pytest.mark.parametrize("planner", ["rrtconnect", "rrtstar"])
def test_same_seed_same_path_and_no_leak_noise(tmp_path: Path, planner: str) -> None:
    a, err_a = _cli_plan(tmp_path / "a", planner, 7)
    b, err_b = _cli_plan(tmp_path / "b", planner, 7)
    assert a["nominal_path"] == b["nominal_path"]
    c, _ = _cli_plan(tmp_path / "c", planner, 8)
    assert c["nominal_path"] != a["nominal_path"]  # the seed matters, so the equality above means something
    assert a["status"] == "path" and a["planner"] == planner
    for err in (err_a, err_b):
        assert "leaked" not in err
        assert "Info:" not in err and "Warning:" not in err
