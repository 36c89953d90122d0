"""A plan replayed on an engine, scored against the plan's goal and corridor (cobra_cli.planning.outcome)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.outcome import replay_outcome
from cobra_cli.planning.planfile import PlanTask, _plan_task
from cobra_cli.sim.result import SimResult, read_sim_json

STRIP = [np.array([[-1.0, -0.2], [2.0, -0.2], [2.0, 0.2], [-1.0, 0.2]])]  # y in [-0.2, 0.2]


def _straight_run(T: int = 101, half_width: float = 0.05) -> SimResult:
    """The CoM along x from 0 to 1 m in 1 s, heading 0, box 0.5 x half_width about the CoM."""
    t = np.linspace(0.0, 1.0, T)
    com = np.column_stack([t, np.zeros(T), np.full(T, 0.05)])
    half = np.tile([0.5, half_width, 0.05], (T, 1))
    return SimResult("kinematic", t, com, np.zeros(T), half, np.zeros((T, 12), bool), 50.0)


def test_a_replay_inside_its_corridor_that_ends_at_the_goal():
    task = PlanTask(np.array([1.0, 0.0]), 0.155, STRIP)
    o = replay_outcome(_straight_run(), task, radius=0.05)  # box half-width 0.05 + 0.05 < 0.2
    assert o["reached"] and o["final_distance_m"] == pytest.approx(0.0, abs=1e-12)
    assert o["traverse_time_s"] == pytest.approx(0.85)  # first sample within 0.155 m of the goal
    assert o["corridor_violation_max_m"] == 0.0


def test_the_link_radius_is_part_of_the_box():
    """Eq. 6's box of the link origins fits (0.12 < 0.2); grown by the 0.1 m radius it is 0.02 m out."""
    task = PlanTask(np.array([1.0, 0.0]), 0.15, STRIP)
    assert replay_outcome(_straight_run(half_width=0.12), task, radius=0.0)["corridor_violation_max_m"] == 0.0
    o = replay_outcome(_straight_run(half_width=0.12), task, radius=0.1)
    assert o["corridor_violation_max_m"] == pytest.approx(0.02, abs=1e-9)


def test_a_replay_that_falls_short_and_a_plan_without_corridor():
    task = PlanTask(np.array([1.5, 0.0]), 0.15, [])
    o = replay_outcome(_straight_run(), task, radius=0.05)
    assert not o["reached"] and o["final_distance_m"] == pytest.approx(0.5)
    assert o["traverse_time_s"] is None and o["corridor_violation_max_m"] is None


def test_plan_task_needs_a_goal_and_tolerance_and_refuses_bad_polygons():
    m = {"goal": [1.0, 2.0], "goal_tolerance": 0.1}
    good = {"vertices": [[0, 0], [1, 0], [0, 1]]}
    t = _plan_task("p.json", m, [good])
    assert t is not None and t.goal.tolist() == [1.0, 2.0] and t.goal_tolerance == 0.1
    assert len(t.corridor) == 1 and t.corridor[0].shape == (3, 2)
    for i, bad in ((1, {"vertices": [[0, 0], [1, 0]]}), (1, {"vertices": "x"}), (1, 3),
                   (1, {"vertices": [[0, 0], [1, 0], [np.inf, 1]]}), (1, {"vertices": [[0, 0], [1, 0], [2, 0]]})):
        with pytest.raises(InvalidInput, match=rf"^p\.json: corridor\[{i}\]\.vertices: "):
            _plan_task("p.json", m, [good, bad])
    with pytest.raises(InvalidInput, match=r"^p\.json: corridor: expected a list"):
        _plan_task("p.json", m, {"vertices": good["vertices"]})
    assert _plan_task("p.json", {"goal": [1.0, 2.0]}, None) is None  # no tolerance
    assert _plan_task("p.json", {"goal": "far", "goal_tolerance": 0.1}, None) is None
    assert _plan_task("p.json", {"goal": [np.nan, 0.0], "goal_tolerance": 0.1}, None) is None
    assert _plan_task("p.json", None, None) is None


def test_cli_simulate_refuses_a_plan_with_a_malformed_corridor_polygon(tmp_path):
    """`cobra simulate PLAN.json` with a corridor polygon of two points: exit 2, one line naming the file
    and the polygon (no replay scored against the rest of the corridor)."""
    plan = {
        "format": "cobra-plan/1",
        "status": "reached",
        "map": {"start": [0.0, 0.0, 0.0], "goal": [0.0, 3.0], "goal_tolerance": 0.15},
        "corridor": [{"vertices": [[-3, -3], [3, -3], [3, 3], [-3, 3]]}, {"vertices": [[0, 0], [1, 0]]}],
        "cpg": {"t": [0.0], "amplitude": [[0.0] * 11], "frequency": [[3.0] * 11], "phase": [[0.0] * 10],
                "duration_s": 1.0},
    }
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(plan))
    r = subprocess.run([sys.executable, "-m", "cobra_cli", "simulate", str(f), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [f"error: {f}: corridor[1].vertices: expected 3 or more [x, y] points "
                                             "(finite numbers)"]
    assert not (tmp_path / "o" / "sim.json").exists()


def test_cli_simulate_scores_a_plan_replay(tmp_path):
    """`cobra simulate PLAN.json` writes the outcome against the plan's goal and corridor into sim.json
    and prints it; the numbers are those of the simulated CoM and box."""
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits

    desc = load_description()
    p = load_gaits(desc=desc)["sidewind-left"].params
    plan = {
        "format": "cobra-plan/1",
        "status": "reached",
        "map": {"start": [0.0, 0.0, 0.0], "goal": [0.0, 3.0], "goal_tolerance": 0.15},
        "corridor": [{"vertices": [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]}],
        "cpg": {"t": [0.0], "amplitude": [p.amplitude.tolist()], "frequency": [p.frequency.tolist()],
                "phase": [p.phase.tolist()], "duration_s": 2.0},
    }
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    r = subprocess.run([sys.executable, "-m", "cobra_cli", "simulate", str(tmp_path / "plan.json"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = read_sim_json(tmp_path / "o" / "sim.json")
    o = res.outcome
    d = float(np.linalg.norm(res.com[-1, :2] - [0.0, 3.0]))
    assert o["final_distance_m"] == pytest.approx(d) and not o["reached"] and d > 0.15
    # the 1.7 m body does not fit a 0.6 m square: its box leaves it by more than half a metre
    assert o["corridor_violation_max_m"] > 0.5
    assert f"not reached, {d:.3f} m from the goal" in r.stdout and "box out of the corridor" in r.stdout
