"""Two parts of the lattice loop (control/lattice_loop.py) around replanning: a replanned corridor's
polygons cut down to the NMPC's fixed number of sides (fewer_sides), and the final approach (a stall near
the goal: replan, then play that plan open loop; _finish_due, _play_plan)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import Polygon as SP

from cobra_cli.control import lattice_loop as LL
from cobra_cli.control.closed_loop import as_polygons, make_plant
from cobra_cli.control.nmpc import load_nmpc_settings
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits


def test_fewer_sides_keeps_each_polygon_inside_itself():
    th = np.sort(np.random.default_rng(3).uniform(0, 2 * np.pi, 25))
    round_ = np.c_[1.0 + 0.8 * np.cos(th), -0.5 + 0.3 * np.sin(th)]  # a 25-gon, vertices in no set order
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    polys = as_polygons([round_[::-1], square])
    assert len(polys[0].b) == 25
    out = LL.fewer_sides(polys, 12)
    assert len(out) == 2 and len(out[0].b) == 12 and len(out[0].vertices) == 12
    assert out[1] is polys[1]  # already within the limit: unchanged
    big, small = SP(round_).convex_hull, SP(out[0].vertices)
    assert big.buffer(1e-9).covers(small)  # inside: still clear of whatever the original was clear of
    assert small.area >= 0.9 * big.area  # the small triangles go first
    # rows normalised, the vertices on the boundary, so the NMPC reads it as any other polygon
    assert np.allclose(np.linalg.norm(out[0].A, axis=1), 1.0)
    assert np.max(out[0].vertices @ out[0].A.T - out[0].b) <= 1e-9
    assert len(LL.fewer_sides(polys, 2)[0].b) == 3


def test_finish_due_only_near_the_goal_after_a_stall():
    ts = LL.load_tracking_settings()
    goal = np.array([1.0, 0.0])
    st = SimpleNamespace(tau_moved_at=10.0, t_plan=0.0)
    near = goal + [ts.finish_distance_m - 0.05, 0.0]
    pl = SimpleNamespace(t=10.0 + ts.finish_stall_s + 0.1, com=near)
    assert LL._finish_due(st, pl, goal, ts)
    pl.t = 10.0 + ts.finish_stall_s - 0.1  # not long enough still
    assert not LL._finish_due(st, pl, goal, ts)
    pl.t, pl.com = 10.0 + ts.finish_stall_s + 0.1, goal + [ts.finish_distance_m + 0.05, 0.0]  # too far
    assert not LL._finish_due(st, pl, goal, ts)
    from dataclasses import replace

    pl.com = near
    assert not LL._finish_due(st, pl, goal, replace(ts, finish_distance_m=0.0))  # off


@pytest.mark.parametrize("reach", [True, False])
def test_play_plan_runs_the_plan_open_loop(reach):
    """The plan in force played from its start reaches its end (the goal there); with the goal elsewhere
    the play ends at the plan's end with the progress there, for the NMPC to resume."""
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    gaits, model = load_gaits(desc=desc), BodyModel.from_settings(desc, s)
    steps = [("sidewind-left", 2.0), ("sidewind-left", 1.0)]
    plan = LL.scripted_plan((0.0, 0.0, 0.0), steps, desc, cs, model, gaits)
    sq = np.array([[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]])
    st = LL._LoopState(plan, as_polygons([sq]), True)
    st.T_lim = 100.0
    st.u = None
    pl = make_plant("model", desc, cs, model, (0.0, 0.0, 0.0), None)
    goal = plan.poses[-1, :2] if reach else plan.poses[-1, :2] + [2.0, 2.0]
    seen = []

    def record(samples, idx):
        seen.append(len(samples[0]))
        return bool(np.linalg.norm(goal - pl.com) <= 0.15)

    end = LL._play_plan(st, pl, goal, 0.15, cs, desc, gaits, record, model)
    assert len(seen) >= 1
    moved = float(np.linalg.norm(pl.com - plan.poses[0, :2]))
    assert moved > 0.1
    if reach:
        assert end == ("reached", "")
    else:
        assert end is None
        assert len(seen) == len(steps)
        assert st.tau == pytest.approx(plan.t[-1])
        assert np.linalg.norm(pl.com - plan.poses[-1, :2]) < 0.05  # the same play as the plan's
        assert pl.t == pytest.approx(plan.t[-1], abs=0.02)


def test_play_plan_refuses_a_primitive_that_leaves_the_corridor():
    """A corridor that holds only the straight body at rest: the sidewind would take the box out of it
    (exact-model prediction), so nothing is played and the NMPC resumes."""
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    gaits, model = load_gaits(desc=desc), BodyModel.from_settings(desc, s)
    plan = LL.scripted_plan((0.0, 0.0, 0.0), [("sidewind-left", 2.0)], desc, cs, model, gaits)
    tight = np.array([[-1.2, -0.12], [1.2, -0.12], [1.2, 0.12], [-1.2, 0.12]])
    st = LL._LoopState(plan, as_polygons([tight]), True)
    st.T_lim, st.u = 100.0, None
    pl = make_plant("model", desc, cs, model, (0.0, 0.0, 0.0), None)
    goal = plan.poses[-1, :2]
    com0 = pl.com.copy()
    seen = []
    assert LL._play_plan(st, pl, goal, 0.15, cs, desc, gaits, lambda smp, i: seen.append(1), model) is None
    assert not seen and pl.t == 0.0 and np.allclose(pl.com, com0)
