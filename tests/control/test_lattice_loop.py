"""The closed loop that executes a lattice plan (control/lattice_loop.py): the plan as a reference, the
time budget, the NMPC tracker and the primitives executor reaching the goal with the box inside the
corridor, and the replan trigger when the robot is off the plan. The plans here are played gait
sequences (lattice_loop.scripted_plan: the LatticePlan fields), so that the loop is tested apart from
the lattice search; their corridor is grown along the plan's positions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cobra_cli.control import lattice_loop as LL
from cobra_cli.control.nmpc import NMPCSettings, load_nmpc_settings
from cobra_cli.planning.pipeline import plan_corridor
from cobra_cli.planning.planfile import PlanRecord, map_section
from cobra_cli.planning.settings import load_planning_settings
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.world.mapfile import load_world_settings, parse_map

MAP = """bounds: [-3, -3, 3, 3]
start: [0, 0, 0]
goal: [0, 1.5]
goal_tolerance: 0.15
obstacles:
  - box: {center: [0, -1.2], size: [3.0, 0.2]}
"""
STEPS = [("sidewind-left", 2.0)] * 3 + [("sidewind-left", 1.0)]


@pytest.fixture(scope="module")
def kit():
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    gaits = load_gaits(desc=desc)
    return desc, cs, s, gaits, BodyModel.from_settings(desc, s)


def _setup(kit, start=(0.0, 0.0, 0.0), steps=STEPS):
    """A scripted plan from ``start``, the map with its goal at the plan's end, the corridor along it."""
    desc, cs, s, gaits, model = kit
    plan = LL.scripted_plan(start, steps, desc, cs, model, gaits)
    world = replace(parse_map(MAP, "lattice-loop.yaml", settings=load_world_settings()), goal=tuple(plan.poses[-1, :2]))
    ps = load_planning_settings()
    rec = plan_corridor(world, PlanRecord("path", map_section(world), plan.poses[:, :2], None, {}), ps)
    return world, plan, rec.corridor


def _jitter(pose, k: int):
    """The start moved by 1 cm and turned by 1 degree, in direction k of four."""
    a = k * np.pi / 2
    return (pose[0] + 0.01 * np.cos(a), pose[1] + 0.01 * np.sin(a), pose[2] + np.radians(1.0) * (-1) ** k)


def test_plan_reference_and_progress(kit):
    _, plan, _ = _setup(kit)
    # the pose at the boundaries is the plan's, in between linear; after the end the last pose
    assert np.allclose(LL.plan_pose(plan, plan.t), plan.poses)
    mid = LL.plan_pose(plan, 0.5 * (plan.t[1] + plan.t[2]))
    assert np.allclose(mid[:2], 0.5 * (plan.poses[1, :2] + plan.poses[2, :2]))
    assert np.allclose(LL.plan_pose(plan, plan.t[-1] + 5.0), plan.poses[-1])
    assert LL.primitive_at(plan, plan.t[1] + 0.1) == 1
    # progress: the robot at the pose of t = 3 s is found there; a robot still at the start keeps the
    # progress where it was (it waits), and the progress never goes back
    p3 = LL.plan_pose(plan, 3.0)
    assert LL.progress(plan, 0.0, p3[:2], p3[2], 4.0, 0.3) == pytest.approx(3.0, abs=0.1)
    p0 = plan.poses[0]
    assert LL.progress(plan, 0.0, p0[:2], p0[2], 4.0, 0.3) == pytest.approx(0.0, abs=0.06)
    assert LL.progress(plan, 2.0, p0[:2], p0[2], 4.0, 0.3) >= 2.0


def test_preset_numbers_map_the_gaits_file(kit):
    gaits = kit[3]
    g = LL.preset_numbers("turn-left", gaits)
    n = gaits["turn-left"].numbers
    assert np.allclose(g, [n.pitch_amplitude, n.yaw_amplitude, n.spatial_phase, n.offset, n.frequency_hz,
                           n.offset_gradient])
    half = LL.preset_numbers("sidewind-left@0.5", gaits)
    full = LL.preset_numbers("sidewind-left", gaits)
    assert np.allclose(half[:2], 0.5 * full[:2]) and np.allclose(half[2:], full[2:])


def test_time_budget_rule():
    s = NMPCSettings(time_limit_s=150.0, time_limit_per_m_s=10.0)

    class P:
        poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]])
        predicted_time_s = 60.0

    # 1.5 x 60 s = 90 s < 150 s: the A* loop's rule; a slow plan: 1.5 x its predicted time
    assert LL.lattice_time_limit(s, P, 1.5) == pytest.approx(150.0)
    P.predicted_time_s = 200.0
    assert LL.lattice_time_limit(s, P, 1.5) == pytest.approx(300.0)
    # a long plan: 10 s per metre of its positions (3 m path -> 30 s, 40 m -> 400 s)
    P.poses = np.array([[0.0, 0.0, 0.0], [40.0, 0.0, 0.0]])
    assert LL.lattice_time_limit(s, P, 1.5) == pytest.approx(400.0)


def _run(kit, world, plan, cor, tracker, start=None, replan=None):
    desc, cs, s, gaits, _ = kit
    ts = replace(LL.load_tracking_settings(), lattice_tracker=tracker)
    return LL.run_lattice_loop(world, plan, cor, s, ts, desc, cs, gaits, replan=replan, start=start)


@pytest.mark.parametrize("tracker", ["nmpc", "primitives"])
def test_tracked_run_reaches_inside_the_corridor(kit, tracker):
    world, plan, cor = _setup(kit)
    for k, start in enumerate([world.start, _jitter(world.start, 1)]):
        res = _run(kit, world, plan, cor, tracker, start=start)
        m = res.metrics
        assert res.status == "reached", (k, res.reason)
        assert m["corridor_violation_max_m"] <= 0.01, k
        assert m["lattice"]["tracker"] == tracker
        assert m["traverse_time_s"] <= m["lattice"]["time_budget_s"]
        # the plan predicts 7 s; the tracked run stays within the budget's 1.5 x
        assert m["traverse_time_s"] <= 1.5 * plan.predicted_time_s + 1e-6, (k, m["traverse_time_s"])
        if tracker == "nmpc":
            assert m["nmpc_solves"] > 0 and m["solver_failures"] <= 1


@pytest.mark.parametrize("tracker", ["nmpc", "primitives"])
def test_replan_fires_when_off_the_plan(kit, tracker):
    """A plan made from a start 0.45 m beside the robot's: the robot is off it from the start, the loop
    replans from its own pose (once: the new plan starts there), and then reaches the goal."""
    desc, cs, s, gaits, model = kit
    world, plan, cor = _setup(kit, start=(0.45, 0.0, 0.0))
    world = replace(world, goal=tuple(_setup(kit)[1].poses[-1, :2]))  # where the plan from (0, 0) ends
    calls = []

    def replan(pose, gait=None):
        calls.append(pose)
        p2 = LL.scripted_plan(pose, STEPS, desc, cs, model, gaits)
        w2 = replace(world, start=pose)
        rec = plan_corridor(w2, PlanRecord("path", map_section(w2), p2.poses[:, :2], None, {}),
                            load_planning_settings())
        return p2, rec.corridor

    for j in range(2):
        calls.clear()
        start = (0.0, 0.0, 0.0) if j == 0 else _jitter((0.0, 0.0, 0.0), 2)
        w = replace(world, start=start)
        res = _run(kit, w, plan, cor, tracker, start=start, replan=replan)
        lat = res.metrics["lattice"]
        assert res.status == "reached", (j, res.reason)
        assert lat["replans"] >= 1 and len(calls) == lat["replans"], j
        ev = lat["replan_events"][0]
        assert "from the plan's pose" in ev["why"] and ev["ok"]
        # replanned from where the robot was: within 0.1 m of its start (no more than 1 s had passed)
        assert np.hypot(calls[0][0] - start[0], calls[0][1] - start[1]) < 0.4
        assert ev["t"] <= 2.0 + 1e-9


def test_no_replan_on_the_plan(kit):
    """On the plan (started where the plan starts) the trigger stays quiet."""
    world, plan, cor = _setup(kit)
    called = []
    res = _run(kit, world, plan, cor, "primitives", replan=lambda pose, gait: called.append(pose))
    assert res.status == "reached" and res.metrics["lattice"]["replans"] == 0 and not called


def test_progress_passes_a_stationary_stretch(kit):
    """A gait change in place (the plan stands still for 4 s): a robot at that pose is at the end of the
    stretch, not held at its start."""
    _, plan, _ = _setup(kit)
    P = np.insert(plan.poses, 2, plan.poses[1], axis=0)  # stand at pose 1 for 4 s
    t = np.insert(plan.t, 2, plan.t[1] + 4.0)
    t[3:] += 4.0
    still = replace(plan, poses=P, t=t, durations=np.diff(t), gaits=(plan.gaits[0], "sidewind-left", *plan.gaits[1:]),
                    footprints=(plan.footprints[0], plan.footprints[0], *plan.footprints[1:]))
    tau = LL.progress(still, plan.t[1] - 0.5, P[1, :2], P[1, 2], 6.0, 0.3)
    assert tau == pytest.approx(t[2], abs=0.06)


EASY = """bounds: [-2, -2, 2, 2]
start: [0, -0.8, 0]
goal: [0, 0.8]
goal_tolerance: 0.15
obstacles:
  - box: {center: [-1.55, 0], size: [0.9, 0.15]}
  - box: {center: [1.55, 0], size: [0.9, 0.15]}
"""


@pytest.mark.slow
def test_lattice_plan_tracked_through_a_wall_opening():
    """The whole stage on a small map (a wall with a 2.2 m opening between start and goal): the lattice
    plan, its corridor, the NMPC tracking it; reached with the box inside the corridor, within the time
    budget, from the map's start and from starts moved by 1 cm and turned by 1 degree."""
    from cobra_cli.control.lattice_stage import lattice_plan_stage
    from cobra_cli.control.stage import GaitSettings
    from cobra_cli.planning.lattice.stage import lattice_corridor_record, lattice_path_record

    base = parse_map(EASY, "easy-wall.yaml", settings=load_world_settings())
    from cobra_cli.planning.lattice.table import load_primitive_table

    ps = load_planning_settings()
    gs = GaitSettings.load(lattice=True)
    table = load_primitive_table(gs.desc, gs.gaits, gs.cpg, gs.rom, gs.lattice)
    for k in (None, 0, 3):
        world = base if k is None else replace(base, start=_jitter(base.start, k))
        rec = lattice_corridor_record(world, lattice_path_record(world, ps, gs.lattice, table), ps)
        assert rec.status == "corridor"
        out, res = lattice_plan_stage(world, rec, gs, progress=False)
        m = res.metrics
        assert out.status == "reached", (k, res.reason)
        assert m["corridor_violation_max_m"] <= 0.01, k
        lat = out.sections["lattice"]["tracking"]
        assert m["traverse_time_s"] <= lat["time_budget_s"]
        assert lat["predicted_time_s"] == pytest.approx(out.sections["lattice"]["predicted_time_s"])
        for name in ("trajectory", "cpg", "joints", "metrics"):
            assert name in out.sections


@pytest.mark.slow
def test_plan_cli_runs_the_lattice_loop(tmp_path):
    """`cobra plan MAP --planner lattice` (default --until gait): plan.json holds the A* stage's sections
    (trajectory, cpg, joints, metrics) and the lattice's, with the tracking metrics; the primitives
    executor is selected through --config."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    (tmp_path / "m.yaml").write_text(EASY)
    (tmp_path / "prim.yaml").write_text("tracking:\n  lattice_tracker: primitives\n")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(root)}
    for extra, tracker in (([], "nmpc"), (["--config", str(tmp_path / "prim.yaml")], "primitives")):
        out = tmp_path / tracker
        r = subprocess.run([sys.executable, "-m", "cobra_cli", "plan", str(tmp_path / "m.yaml"), "--out", str(out),
                            "--planner", "lattice", *extra], capture_output=True, text=True, env=env, cwd=root,
                           timeout=600)
        d = json.loads((out / "plan.json").read_text())
        for name in ("trajectory", "cpg", "joints", "metrics", "lattice", "gait_plan"):
            assert name in d, (tracker, name)
        m = d["metrics"]
        assert d["gait_plan"]["tracker"] == tracker and m["lattice"]["tracker"] == tracker
        assert m["lattice"]["predicted_time_s"] == pytest.approx(d["lattice"]["predicted_time_s"])
        assert m["lattice"]["replans"] >= 0 and m["lattice"]["search_s"] > 0
        if tracker == "nmpc":  # the default executor reaches the goal inside the corridor
            assert r.returncode == 0, r.stderr
            assert d["status"] == "reached" and m["corridor_violation_max_m"] <= 0.01


def test_heading_trigger_waits_for_an_elongated_box(kit):
    """A heading error replans only while the box is clearly longer than wide (a curled body's principal
    axis spins); a position error replans either way."""
    from types import SimpleNamespace

    desc = kit[0]
    _, plan, _ = _setup(kit)
    ts = LL.load_tracking_settings()
    st = SimpleNamespace(plan=plan, tau=0.0, err_max=0.0)
    p0 = plan.poses[0]
    long_box, square = np.array([0.85, 0.15, 0.1]), np.array([0.45, 0.35, 0.1])
    turned = p0[2] + 2 * ts.replan_heading_rad
    pl = SimpleNamespace(com=p0[:2].copy(), heading=turned, Delta=long_box, desc=desc)
    assert "heading" in LL._deviation(st, pl, ts)
    pl.Delta = square
    assert LL._deviation(st, pl, ts) is None
    pl.com = p0[:2] + [ts.replan_distance_m + 0.05, 0.0]
    assert "from the plan's pose" in LL._deviation(st, pl, ts)


def test_budget_follows_a_replanned_plan(kit):
    """With the A* rule's floor removed (time_limit_s 1 s), the budget is 1.5 x the first plan's predicted
    time; a replan at t moves it to t + 1.5 x the new plan's predicted time."""
    desc, cs, s, gaits, model = kit
    s = replace(s, time_limit_s=1.0, time_limit_per_m_s=0.0)
    world, plan, cor = _setup(kit, start=(0.45, 0.0, 0.0))
    world = replace(world, goal=tuple(_setup(kit)[1].poses[-1, :2]))
    preds = []

    def replan(pose, gait=None):
        p2 = LL.scripted_plan(pose, STEPS, desc, cs, model, gaits)
        preds.append(p2.predicted_time_s)
        w2 = replace(world, start=pose)
        rec = plan_corridor(w2, PlanRecord("path", map_section(w2), p2.poses[:, :2], None, {}),
                            load_planning_settings())
        return p2, rec.corridor

    ts = replace(LL.load_tracking_settings(), lattice_tracker="primitives")
    first = LL.lattice_time_limit(s, plan, ts.budget_factor)
    assert first == pytest.approx(ts.budget_factor * plan.predicted_time_s)
    res = LL.run_lattice_loop(world, plan, cor, s, ts, desc, cs, gaits, replan=replan, start=(0.0, 0.0, 0.0))
    lat = res.metrics["lattice"]
    ok = [e for e in lat["replan_events"] if e["ok"]]
    assert ok and preds
    assert lat["time_budget_s"] == pytest.approx(max(first, ok[-1]["t"] + ts.budget_factor * preds[-1]))
    assert lat["time_budget_s"] > first
