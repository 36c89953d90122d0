"""NMPC over CPG parameters: formulation pieces, single solves judged by the motion the
chosen parameters produce in the plant, and (slow) closed loops."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from cobra_cli.control.closed_loop import loop_time_limit, run_closed_loop
from cobra_cli.control.nmpc import N_GAIT, NMPC, gait_params, gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import ModelPlant
from cobra_cli.planning.corridor_queries import as_polygons
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, run_schedule
from cobra_cli.robot.description import load_description
from cobra_cli.robot.rom import box_corners
from cobra_cli.world.mapfile import load_world_settings

DESC = load_description()
CS = load_cpg_settings()
OPEN = [np.array([[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]])]
CORRIDOR = [np.array([[-1.5, -0.15], [2.0, -0.15], [2.0, 0.15], [-1.5, 0.15]])]  # narrow_corridor.yaml


@pytest.fixture(scope="module")
def fast_settings():
    s = load_nmpc_settings()
    return replace(s, formulation="condensed", solver="gauss-newton", max_iter=10)


@pytest.fixture(scope="module")
def gn(fast_settings):
    return NMPC(DESC, CS, fast_settings)


def test_gait_vectors_symbolic_matches_numeric():
    from cobra_cli.robot import gaits

    g = np.array([0.3, 0.6, -0.7, 1.2, 0.45, -2.0])
    gs = ca.SX.sym("g", N_GAIT)
    f = ca.Function("f", [gs], [gait_vectors(gs, DESC)])
    assert np.allclose(np.asarray(f(g)).ravel(), gait_vectors(g, DESC))
    # the 6th number is the gait library's offset_gradient (the turn-in-place presets use it)
    ref = gaits.gait_params(DESC, gaits.GaitNumbers(0.3, 0.6, -0.7, 1.2, 0.45, 0.0, -2.0))
    assert np.allclose(gait_params(g, DESC).phase, ref.phase)
    assert not np.allclose(gait_params(g, DESC).phase, gait_params(np.r_[g[:5], 0.0], DESC).phase)
    p = gait_params(g, DESC)
    assert p.amplitude.shape == (11,) and p.phase.shape == (10,)
    assert np.allclose(p.amplitude[DESC.yaw_joints], 0.6) and np.allclose(p.amplitude[DESC.pitch_joints], 0.3)


@pytest.mark.parametrize("rule", ["plane", "hull"])
def test_straight_body_model(rule):
    from cobra_cli.robot.body_model import BodyModelSettings

    bm = BodyModel(DESC, BodyModelSettings(ground_rule=rule))
    tw, th, half, C, z, bc = bm.evaluate(np.zeros(11), np.zeros(11))
    assert np.allclose(tw, 0, atol=1e-9)
    assert abs(th) < 1e-6
    # eq. (6): half extents of the link centres plus the capsule radius; the box centre sits behind the
    # CoM (the head module is heavier, so the CoM is nearer the head)
    s_link = np.concatenate([[0.0], np.cumsum(DESC.spacing)])
    d_head = float(np.dot(DESC.mass, s_link) / DESC.total_mass)
    assert np.allclose(half[:2], [DESC.length / 2 + DESC.radius, DESC.radius], atol=1e-6)
    assert np.allclose(bc, [d_head - DESC.length / 2, 0.0], atol=1e-6)
    assert C.sum() == DESC.n_links
    # smooth weights used inside the optimiser agree on a straight body
    _, _, hs, Cs, _, _ = bm.evaluate(np.zeros(11), np.zeros(11), smooth=True)
    # the smooth box over-approximates (rule hull: up to the barrier plane's tilt of a straight body, whose CoM
    # is not the links' mean: 3e-3 rad, 4e-6 m)
    assert np.all(hs[:2] >= half[:2] - (1e-5 if bm.settings.hull else 1e-9))
    assert np.all(Cs > 0.9)


def _settled_plant(g, start=(0.0, 0.0, 0.0)):
    pl = ModelPlant(DESC, CS, BodyModel(DESC), start)
    u = gait_vectors(np.asarray(g, float), DESC)
    pl.x = pl.cpg.initial_state(gait_params(g, DESC), settled=True)
    return pl, u


def _ramped(u_from, u_to, seconds):
    """The inputs the closed loop sends: a rate-limited ramp from u_from to u_to (CPGSchedule.then)."""
    sched = CPGSchedule(np.array([0.0]), np.asarray(u_from)[None, :]).then(0.0, u_to, CS)
    return sched.step_inputs(int(round(seconds / CS.dt)), CS.dt)


def _rot(h):
    return np.array([[np.cos(h), -np.sin(h)], [np.sin(h), np.cos(h)]])


def test_lateral_goal_chooses_sideways_motion(gn):
    """Open field, goal 1.5 m to the body's left: the chosen parameters, run in the plant from the same
    state, move the CoM mostly sideways and toward the goal."""
    pl, u = _settled_plant(gn.s.presets["forward"])  # start from a gait that does NOT go sideways
    pl_start = pl.com.copy()
    P = as_polygons(OPEN)[0]
    starts = [np.asarray(v) for v in gn.s.presets.values()]
    sol = gn.solve(pl.x, pl.com, pl.psi, np.array([0.0, 1.5]), P.A, P.b, np.asarray(gn.s.presets["forward"]), starts)
    assert sol.ok, sol.status
    assert sol.com_pred[-1, 1] > 0.05  # the model's own prediction: toward the goal (while ramping in)
    # the plant (exact contacts) from the same state under the chosen parameters, ramped in as the closed
    # loop sends them (the ramp from a pitch wave to a yaw wave takes ~1.5 s), over two horizons
    _, com, _, _, _, _ = pl.advance(_ramped(u, sol.u, 4.0))
    d = com[-1, :2] - pl_start
    assert d[1] > 0.1, d  # measured 0.19 m toward the goal in 4 s (1.5 s of it ramping in)
    assert abs(d[1]) > abs(d[0]), d
    assert sol.g[1] > 0.2  # a yaw wave is used (sidewinding / rolling), not a pure pitch wave


def test_corridor_goal_narrow_footprint(gn):
    """0.3 m corridor, goal ahead along the axis: yaw amplitude near zero, motion along the axis toward
    the goal, and the box stays inside in the plant."""
    pl, u = _settled_plant(gn.s.presets["forward"])
    P = as_polygons(CORRIDOR)[0]
    starts = [np.asarray(v) for v in gn.s.presets.values()]
    sol = gn.solve(pl.x, pl.com, pl.psi, np.array([0.6, 0.0]), P.A, P.b, np.asarray(gn.s.presets["forward"]), starts)
    assert sol.ok, sol.status
    assert sol.g[1] < 0.05, sol.g  # yaw amplitude (rad)
    _, com, hd, De, bcs, _ = pl.advance(_ramped(u, sol.u, 2.0))
    d = com[-1, :2] - com[0, :2]
    assert d[0] > 0.01 and abs(d[1]) < 0.01, d
    corners = np.stack([box_corners(c[:2] + _rot(h) @ b[:2], h, D[:2] + DESC.radius)
                        for c, h, D, b in zip(com, hd, De, bcs, strict=True)])
    assert np.max(np.abs(corners[..., 1])) <= 0.15 + 0.01


def test_margin_schedule_tightens_and_relaxes():
    """Constraint tightening: the margin grows from ~0 at the first step to corridor_margin_m at
    margin_ramp_s; a box already v0 outside is allowed about v0 at first and nothing from ramp_s on."""
    from cobra_cli.control.nmpc import margin_schedule

    m = margin_schedule(25, 0.12, 0.03, 1.0)
    assert m[0] == pytest.approx(0.03 * 0.06) and np.all(np.diff(m) >= 0) and np.all(m[9:] == 0.03)
    r = margin_schedule(25, 0.12, 0.03, 1.0, v0=0.2)
    assert r[0] == pytest.approx(0.03 * 0.06 - 0.2 * 0.94)  # negative: the corners may be 0.19 m out
    assert np.all(np.diff(r[:9]) > 0) and np.all(r[9:] == 0.03)
    assert np.all(margin_schedule(25, 0.12, 0.03, 0.0, v0=0.2) == 0.03)  # ramp 0: the constant margin


def test_holding_polygons_prefers_the_box_then_the_com():
    """Box in two polygons: both, furthest first. Box in none: the furthest polygon holding the CoM; CoM
    in none either: the one the CoM is least outside of."""
    from cobra_cli.planning.corridor_queries import holding_polygons

    A = as_polygons([np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]),
                     np.array([[1.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 1.0]])])
    inside = box_corners(np.array([1.5, 0.5]), 0.0, np.array([0.4, 0.2]))
    assert holding_polygons(A, inside, np.array([1.5, 0.5])) == [1, 0]
    out = box_corners(np.array([1.2, 0.5]), 0.0, np.array([1.0, 0.2]))  # x from 0.2 to 2.2: in neither
    assert holding_polygons(A, out, np.array([1.2, 0.5])) == [1]
    assert holding_polygons(A, out, np.array([0.5, 0.5])) == [0]
    assert holding_polygons(A, out + 2.0, np.array([3.2, 0.5])) == [1]  # CoM in none: least out of


def test_transition_heading_turns_a_wide_body_into_a_narrow_passage():
    """The box must fit the next polygon before the loop switches to it: a 1.7 m body lying across a
    0.6 m wide passage is pulled to the passage's direction; none while it fits or in the last polygon."""
    from cobra_cli.planning.corridor_queries import box_slack, transition_heading

    room = np.array([[-2.0, -1.5], [0.5, -1.5], [0.5, 1.5], [-2.0, 1.5]])
    passage = np.array([[0.0, -0.3], [3.0, -0.3], [3.0, 0.3], [0.0, 0.3]])  # along x
    polys = as_polygons([room, passage])
    path = np.array([[-1.0, 0.0], [2.5, 0.0]])
    half = np.array([0.85, 0.1])
    psi = transition_heading(polys, 0, path, half, np.pi / 2, 0.03)  # body across the passage
    assert psi is not None and abs(np.sin(psi)) < 0.05
    assert box_slack(polys[1:], np.array([1.5, 0.0]), np.array([psi]), half)[0] > 0.15
    assert transition_heading(polys, 0, path, half, 0.0, 0.03) is None  # already along it: no pull
    assert transition_heading(polys, 1, path, half, np.pi / 2, 0.03) is None  # last polygon


def test_reference_heading_is_the_fit_at_the_goal():
    """The heading reference: none while the box at its present heading fits at the goal (anywhere within
    its tolerance); else the heading at which it fits best there (a vertical strip wants a vertical box);
    the map's goal heading wins."""
    from cobra_cli.planning.corridor_queries import box_slack, reference_heading

    room = as_polygons([np.array([[0.0, -1.3], [2.6, -1.3], [2.6, 1.3], [0.0, 1.3]])])[0]
    strip = as_polygons([np.array([[1.55, -1.3], [2.05, -1.3], [2.05, 3.0], [1.55, 3.0]])])[0]
    half = np.array([0.85, 0.1])
    goal = np.array([1.8, 1.45])  # in the strip only, 0.15 m above the room (maps/corridor_room_turn.yaml)
    assert box_slack([room, strip], goal, np.array([0.0]), half)[0] < 0  # a horizontal body does not fit
    psi = reference_heading([room, strip], goal, half, 0.0, 0.03)
    assert psi is not None and abs(np.cos(psi)) < 0.05  # vertical
    assert box_slack([room, strip], goal, np.array([psi]), half)[0] == pytest.approx(0.15, abs=0.01)
    assert reference_heading([room, strip], np.array([1.3, 0.0]), half, 0.0, 0.03) is None  # fits: no pull
    assert reference_heading([room], np.array([1.3, 0.0]), half, 0.0, 0.03, goal_heading=0.7) == 0.7
    # within the goal tolerance: a horizontal box fits 0.1 m left of the goal (slack 0.03), not at it
    sq = as_polygons([np.array([[0.0, 0.0], [1.9, 0.0], [1.9, 1.9], [0.0, 1.9]])])[0]
    g = np.array([1.05, 0.95])
    h2 = np.array([0.885, 0.1])
    assert box_slack([sq], g, np.array([0.0]), h2)[0] < 0.03
    assert reference_heading([sq], g, h2, 0.0, 0.03, tol=0.15) is None
    assert reference_heading([sq], g, h2, 0.0, 0.03) is not None


def test_heading_term_turns_the_body(fast_settings):
    """Open field, goal where the body already is, reference heading 90 degrees off: with the heading term
    the chosen parameters turn the body in the plant; without it they do not."""
    s = replace(fast_settings, w_heading=1.0, multistart_keep=0,
                gait_lower=[*fast_settings.gait_lower[:5], -np.pi], gait_upper=[*fast_settings.gait_upper[:5], np.pi])
    mpc = NMPC(DESC, CS, s)
    turns = []
    for psi_des in (np.pi / 2, None):
        pl, u = _settled_plant(s.hold)
        P = as_polygons(OPEN)[0]
        starts = [np.asarray(v) for v in s.presets.values()] + [np.array([0.35, 0.7, 0.6, 1.5708, 0.5, -np.pi])]
        sol = mpc.solve(pl.x, pl.com, pl.psi, pl.com.copy(), P.A, P.b, np.asarray(s.hold), starts, psi_des=psi_des)
        assert sol.ok, sol.status
        _, _, hd, _, _, _ = pl.advance(_ramped(u, sol.u, 4.0))
        turns.append(abs(np.sin(hd[-1] - hd[0])))
    # |sin| of the heading change in 4 s (1.5 s of it ramping in): measured 0.40 (23 degrees) with the term,
    # 0.0 without
    assert turns[0] > 0.25, turns
    assert turns[1] < turns[0] / 2, turns


def test_impossible_corridor_is_reported_not_hidden(fast_settings):
    """A corridor smaller than the body: never reached, the violation is reported, and with no preset to
    fall back on the solver failures are counted and the loop stops with status failed after
    max_failures (the hold gait is kept meanwhile)."""
    from types import SimpleNamespace

    tiny = [np.array([[-0.2, -0.05], [0.2, -0.05], [0.2, 0.05], [-0.2, 0.05]])]
    world = SimpleNamespace(start=(0.0, 0.0, 0.0), goal=(0.6, 0.0), goal_tolerance=0.15)
    path = np.array([[0, 0], [0.6, 0]])
    res = run_closed_loop(world, path, tiny, fast_settings, DESC, CS, progress=False, time_limit_s=2.0)
    assert res.status == "failed"
    assert res.metrics["solver_failures"] + res.metrics["nmpc_recoveries"] >= 1
    assert res.metrics["corridor_violation_max_m"] > 0.5
    # no presets, and bounds that admit the hold gait (pitch amplitude 0; the default lower bound is 0.2)
    s = replace(fast_settings, max_failures=2, presets={}, gait_lower=[0.0, *fast_settings.gait_lower[1:]])
    res = run_closed_loop(world, path, tiny, s, DESC, CS, progress=False, time_limit_s=5.0)
    assert res.status == "failed" and "2 consecutive NMPC failures" in res.reason
    assert res.metrics["solver_failures"] == 2
    assert np.allclose(res.gait_numbers, np.asarray(s.hold))  # the hold gait was kept


@pytest.mark.slow
def test_closed_loop_open_field_lateral(fast_settings):
    """Reached, inside the corridor, exactly regenerable, and within the servo limits (the command is
    saturated to servo_velocity_fraction of the velocity limit before it is sent)."""
    from cobra_cli.world.mapfile import load_map

    w = load_map("maps/open_field.yaml", settings=load_world_settings())
    res = run_closed_loop(w, np.array([w.start[:2], w.goal]), OPEN, fast_settings, DESC, CS, progress=False,
                          time_limit_s=20.0)
    assert res.status == "reached", res.reason
    assert res.metrics["corridor_violation_max_m"] <= 0.01
    # the CPG schedule recorded (rate-limited ramps) regenerates the joint trajectory exactly, and the
    # commanded joint speeds stay within the servo limit
    jt, _ = run_schedule(CPG(DESC.n_joints, CS), res.schedule, float(res.joints_t[-1]))
    assert np.allclose(jt.q, res.joints_q, atol=1e-9)
    assert np.all(np.abs(jt.qd) <= DESC.velocity_limit)
    assert np.all(jt.q <= DESC.q_max) and np.all(jt.q >= DESC.q_min)
    assert len(res.schedule.t) > len(res.solve_ms)  # updates were sent as ramps of several rows


@pytest.mark.slow
def test_closed_loop_narrow_corridor(fast_settings):
    from cobra_cli.world.mapfile import load_map

    w = load_map("maps/narrow_corridor.yaml", settings=load_world_settings())
    res = run_closed_loop(w, np.array([w.start[:2], w.goal]), CORRIDOR, fast_settings, DESC, CS, progress=False)
    assert res.status == "reached", res.reason
    assert res.metrics["corridor_violation_max_m"] <= 0.01
    assert np.max(res.gait_numbers[:, 1]) < 0.05  # yaw amplitude stays near zero
    # it translated along the axis, not across: within 3 cm of its start's line (the exact start stays within
    # 2 cm of y = 0; starts jittered by 1 cm / 1 degree reached 2.2 cm from y = 0)
    assert np.max(np.abs(res.com[:, 1] - res.com[0, 1])) < 0.03
    assert res.com[-1, 0] - res.com[0, 0] > 0.4


def test_safety_check_resolves_then_keeps_the_schedule(fast_settings, monkeypatch):
    """A command the exact-model check predicts to take the box out is re-solved with the margin raised by
    the predicted excess (+ corridor_margin_m); when no re-solve is predicted to do better, the schedule
    in force is kept (the predictor is stubbed: it says every new command leaves by 0.05 m and the
    schedule in force by 0.01 m)."""
    from types import SimpleNamespace

    from cobra_cli.control import command as cmd_mod
    from cobra_cli.control import safety as cl

    world = SimpleNamespace(start=(0.0, 0.0, 0.0), goal=(0.6, 0.0), goal_tolerance=0.15)
    s = replace(fast_settings, safety_check_s=1.0, safety_resolves=2)
    mpc = NMPC(DESC, CS, s)
    extras = []
    real_solve = mpc.solve

    def solve(*a, **k):
        extras.append(k.get("margin_extra", 0.0))
        return real_solve(*a, **k)

    monkeypatch.setattr(mpc, "solve", solve)
    kept = {"sched": None}

    def fake_excess(pl, model, sched, x0, psi, seconds, polys):
        return 0.01 if sched is kept["sched"] else 0.05

    real_send = cmd_mod.send_within_limits

    def send(*a, **k):
        out = real_send(*a, **k)
        kept["sched"] = a[2]  # the schedule in force when this command was built
        return out

    monkeypatch.setattr(cl, "predicted_excess", fake_excess)
    monkeypatch.setattr(cmd_mod, "send_within_limits", send)
    res = run_closed_loop(world, np.array([[0, 0], [0.6, 0]]), CORRIDOR, s, DESC, CS, progress=False,
                          time_limit_s=1.0, nmpc=mpc)
    m = s.corridor_margin_m
    # each update: the solve (extra 0), then two re-solves with extra 0.05 + m and 2 (0.05 + m)
    assert extras[:3] == [0.0, pytest.approx(0.05 + m), pytest.approx(2 * (0.05 + m))]
    sc = res.metrics["safety_check"]
    assert sc["flagged"] == res.metrics["nmpc_solves"] == 2
    assert sc["resolved"] == 0  # no re-solve predicted better (0.05 each time)
    assert sc["kept"] == 1  # the first update has no schedule in force yet; the second keeps it
    assert np.allclose(res.gait_numbers[1], res.gait_numbers[0])
    # safety_check_s 0: no check
    res = run_closed_loop(world, np.array([[0, 0], [0.6, 0]]), CORRIDOR, replace(s, safety_check_s=0.0),
                          DESC, CS, progress=False, time_limit_s=1.0, nmpc=mpc)
    assert res.metrics["safety_check"] == {"flagged": 0, "resolved": 0, "kept": 0}


@pytest.mark.slow
def test_cobra_plan_gait_stage(tmp_path):
    """`cobra plan` runs the gait stage by default and writes the issue's plan.json sections."""
    import json

    from typer.testing import CliRunner

    from cobra_cli.cli import app

    cfg = tmp_path / "gn.yaml"
    # a multi-section --config file: the planning section (its defaults) and the fast NMPC solver
    cfg.write_text("planning:\n  corridor_box_margin_m: 2.0\n"
                   "nmpc:\n  formulation: condensed\n  solver: gauss-newton\n  max_iter: 10\n")
    r = CliRunner().invoke(app, ["plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path / "o"), "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert d["status"] == "reached"
    m = d["metrics"]
    assert m["reached"] and m["corridor_violation_max_m"] <= 0.01 and m["final_distance_m"] <= 0.15
    assert set(m["nmpc_solve_ms"]) == {"median", "p95", "max"}
    n_t = len(d["trajectory"]["t"])
    assert np.asarray(d["trajectory"]["com"]).shape == (n_t, 3)
    # the trajectory ends at the scored state: an independent check of plan.json agrees with the metrics
    last = np.asarray(d["trajectory"]["com"][-1][:2])
    assert np.linalg.norm(last - np.asarray(d["map"]["goal"])) == pytest.approx(m["final_distance_m"], abs=1e-12)
    assert d["trajectory"]["t"][-1] == pytest.approx(m["traverse_time_s"], abs=1e-12)
    assert np.asarray(d["cpg"]["amplitude"]).shape[1] == 11 and np.asarray(d["cpg"]["phase"]).shape[1] == 10
    assert d["joints"]["rate_hz"] == 200 and d["joints"]["names"][0] == "J1"
    assert np.asarray(d["joints"]["q"]).shape == (len(d["joints"]["t"]), 11)
    # the plan records its ground rule; the model engine replays on it whatever the configured rule
    assert d["gait_plan"]["ground_rule"] == "plane"
    hull = tmp_path / "hull.yaml"
    hull.write_text("nmpc:\n  model:\n    ground_rule: hull\n")
    r = CliRunner().invoke(app, ["simulate", str(tmp_path / "o" / "plan.json"), "--out", str(tmp_path / "s"),
                                 "--config", str(hull)])
    assert r.exit_code == 0, r.output
    assert "ground rule plane; replaying with it (configured: hull)" in r.output
    sim = json.loads((tmp_path / "s" / "sim.json").read_text())
    assert sim["outcome"]["final_distance_m"] == pytest.approx(m["final_distance_m"], abs=1e-9)


def test_limit_servo_speed_scales_only_too_fast_waves():
    from cobra_cli.control.command import limit_servo_speed

    v = float(DESC.velocity_limit.min())
    g = np.array([0.3, 0.8, 0.5, 1.57, 0.6, 0.0])  # yaw wave 0.8 * 2 pi 0.6 = 3.02 rad/s
    out = limit_servo_speed(g, DESC, 0.8)
    assert out[0] == g[0] and np.all(out[2:] == g[2:])
    assert out[1] < g[1] and np.isclose(out[1] * 2 * np.pi * g[4], 0.8 * v)



def _room_turn(config=None):
    from cobra_cli.control.stage import gait_stage
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import load_map

    w = load_map("maps/corridor_room_turn.yaml", settings=load_world_settings())
    st = load_planning_settings()
    rec = plan_corridor(w, plan_path(w, st, "astar"), st)
    from cobra_cli.control.stage import GaitSettings

    return gait_stage(w, rec, config if isinstance(config, GaitSettings) else GaitSettings.load(config),
                      progress=False)[1]


@pytest.mark.slow
def test_closed_loop_corridor_room_turn():
    """maps/corridor_room_turn.yaml through `cobra plan`'s stages with the default settings: out of the
    first corridor, a 90 degree turn in the room and into the second corridor, the box (nearly) inside the
    corridor. The run is chaotic (configs/nmpc.yaml multistart_every): the nominal start and three starts
    jittered by 1 cm / 1 degree gave reached 3 times (81-92 s), once 0.51 m short at the 150 s limit; box
    out of the corridor by at most 0.015 m; every run ended turned into the second corridor. Whether it
    reaches is a rate (cobra batch --repeats); this asserts what every one of those runs did."""
    res = _room_turn()
    assert res.metrics["corridor_violation_max_m"] <= 0.02
    assert abs(np.cos(res.heading[-1])) < 0.3  # the body ends turned into the second (vertical) corridor
    assert res.status == "reached" or res.metrics["final_distance_m"] < 0.6, res.reason


def test_polygon_switch_constrains_the_later_steps_by_the_next_polygon(gn):
    """Per-step polygons: a sidewinding body moving +y out of a polygon whose top edge it reaches within
    the horizon violates it; switched from the first step at which its predicted box fits the next
    polygon (above) it does not, and switched from step 0 the constraints are the next polygon's."""
    g = np.asarray(gn.s.presets["sidewind-left"], float)
    pl, u = _settled_plant(g)
    lo = as_polygons([np.array([[-2.0, -1.0], [2.0, -1.0], [2.0, 0.3], [-2.0, 0.3]])])[0]
    hi = as_polygons([np.array([[-2.0, 0.0], [2.0, 0.0], [2.0, 3.0], [-2.0, 3.0]])])[0]
    args = (pl.x, pl.com, pl.psi, np.array([0.0, 1.5]))
    p0 = gn._pack_params(*args, lo.A, lo.b, g, u, hi.A, hi.b)
    _, _, bx = gn.rollout(g, p0)
    assert float(np.asarray(bx)[1, -1]) > 0.4  # the box centre ends above the lower polygon's edge
    assert float(gn.violation_fun(g, p0)) > 0.05
    ks = gn.switch_step(g, p0, hi.A, hi.b, gn._margins())
    assert ks is not None and 0 < ks < gn.N
    p1 = gn._pack_params(*args, lo.A, lo.b, g, u, hi.A, hi.b, switch_step=ks)
    assert float(gn.violation_fun(g, p1)) < float(gn.violation_fun(g, p0))
    pa = gn._pack_params(*args, lo.A, lo.b, g, u, hi.A, hi.b, switch_step=0)
    pb = gn._pack_params(*args, hi.A, hi.b, g, u, hi.A, hi.b)
    assert float(gn.violation_fun(g, pa)) == pytest.approx(float(gn.violation_fun(g, pb)), abs=1e-12)


def test_lifted_formulation_with_ipopt():
    """The paper's lifted form (gait numbers + P_com,1..N and heading as decision variables, the motion
    model as equality constraints) builds for IPOPT, the condensed rollout lifted into it has zero gaps,
    and IPOPT returns finite gait numbers within the bounds. (Whether IPOPT converges is the benchmark's
    business: with max_iter 60 it stopped at the limit on 5 of its 6 problems; """
    s = replace(load_nmpc_settings(), formulation="lifted", solver="ipopt", max_iter=20, max_polygon_sides=4)
    mpc = NMPC(DESC, CS, s)
    g = np.asarray(s.presets["sidewind-left"], float)
    pl, _ = _settled_plant(g)
    P = as_polygons(OPEN)[0]
    p = mpc._pack_params(pl.x, pl.com, pl.psi, np.array([0.0, 1.5]), P.A, P.b, g, gait_vectors(g, DESC))
    w = mpc._initial_w(g, p)
    assert w.shape == (N_GAIT + 3 * s.horizon_steps,)
    gv = np.asarray(mpc.constraint_fun(w, p)).ravel()
    assert mpc.n_eq == 3 * s.horizon_steps and np.max(np.abs(gv[: mpc.n_eq])) < 1e-9
    assert np.max(gv[mpc.n_eq :]) < 0  # the settled sidewinding body fits the open field
    sol = mpc.solve(pl.x, pl.com, pl.psi, np.array([0.0, 1.5]), P.A, P.b, g, [g])
    assert np.all(np.isfinite(sol.g)) and np.all(sol.g >= mpc.lb - 1e-9) and np.all(sol.g <= mpc.ub + 1e-9)


def test_settings_defaults_are_the_config_file():
    """NMPCSettings' defaults mirror configs/nmpc.yaml (the presets are only in the file)."""
    from dataclasses import fields

    from cobra_cli.control.nmpc import NMPCSettings

    d, c = NMPCSettings(), load_nmpc_settings()
    differ = [f.name for f in fields(NMPCSettings) if f.name != "presets" and getattr(d, f.name) != getattr(c, f.name)]
    assert differ == []
    assert c.presets and set(c.presets) >= {"sidewind-left", "forward", "turn-left"}


def test_bridge_polygon_constrains_a_box_across_two_polygons(fast_settings, monkeypatch):
    """A body lying across a 20 degree bend of two strips, held by neither: with bridge_polygon each solve
    is constrained by a convex polygon inside the strips' union that holds the box (the box's corners
    satisfy the rows sent to the solver), not by a strip the box is 0.6 m out of."""
    from types import SimpleNamespace

    from cobra_cli.planning.containment import union_of

    bend = np.radians(20)
    c, s_ = np.cos(bend), np.sin(bend)
    P0 = np.array([[-2.0, -0.3], [0.3, -0.3], [0.3, 0.3], [-2.0, 0.3]])
    P1 = np.array([[-0.3, -0.3], [2.5, -0.3], [2.5, 0.3], [-0.3, 0.3]]) @ np.array([[c, s_], [-s_, c]])
    world = SimpleNamespace(start=(0.0, 0.0, 0.5 * bend), goal=(2.0 * c, 2.0 * s_), goal_tolerance=0.15,
                            bounds=(-3.0, -3.0, 3.0, 3.0))
    path = np.array([[-1.0, 0.0], [0.0, 0.0], [2.0 * c, 2.0 * s_]])
    s = replace(fast_settings, bridge_polygon=True)
    mpc = NMPC(DESC, CS, s)
    seen = []
    real_solve = mpc.solve

    def solve(x, com, psi, p_des, A, b, *a, **k):
        seen.append((np.asarray(A), np.asarray(b), k["v0"]))
        return real_solve(x, com, psi, p_des, A, b, *a, **k)

    monkeypatch.setattr(mpc, "solve", solve)
    from cobra_cli.planning.settings import load_planning_settings

    planning = load_planning_settings()
    res = run_closed_loop(world, path, [P0, P1], s, DESC, CS, progress=False, time_limit_s=1.0, nmpc=mpc,
                          planning=planning)
    assert res.metrics["bridge_polygon_solves"] == res.metrics["nmpc_solves"] == 2
    assert 0 < res.metrics["bridge_polygon_ms"]["median"] <= res.metrics["bridge_polygon_ms"]["max"]
    polys = as_polygons([P0, P1])
    half = np.asarray(res.box_half_extents[0][:2]) + DESC.radius
    corners = box_corners(res.com[0], res.heading[0], half, res.box_center[0])
    assert all(np.max(corners @ P.A.T - P.b) > 0.3 for P in polys)  # neither strip holds the start box
    A, b, v0 = seen[0]
    assert v0 <= 1e-6 and np.max(corners @ A.T - b) <= 1e-6  # the first solve's polygon holds it
    union = union_of([P0, P1]).buffer(1e-6)
    from shapely.geometry import Polygon as SP
    for A, b, _ in seen:
        assert union.covers(SP(as_polygons([(A, b)])[0].vertices))  # and lies inside the corridor
    # off: the same start is constrained by a strip it is far out of (v0 > 0.3)
    s_off = replace(fast_settings, bridge_polygon=False)
    seen.clear()
    run_closed_loop(world, path, [P0, P1], s_off, DESC, CS, progress=False, time_limit_s=0.5, nmpc=mpc)
    assert seen[0][2] > 0.3


def test_loop_time_limit_grows_with_the_path_length():
    """The run's budget is time_limit_s, or time_limit_per_m_s per metre of nominal path if that is more."""
    s = replace(load_nmpc_settings(), time_limit_s=150.0, time_limit_per_m_s=10.0)
    short = np.array([[0.0, 0.0], [3.0, 4.0]])  # 5 m
    long = np.array([[0.0, 0.0], [12.0, 0.0], [12.0, 9.0]])  # 21 m
    assert loop_time_limit(s, short) == 150.0
    assert loop_time_limit(s, long) == pytest.approx(210.0)
    assert loop_time_limit(s, np.array([[1.0, 1.0]])) == 150.0
    assert loop_time_limit(replace(s, time_limit_per_m_s=0.0), long) == 150.0


@pytest.mark.slow
def test_goal_heading_is_reached_as_an_axis(tmp_path):
    """A map's goal heading pulls the box toward it all the way (w_heading sin^2: the box is symmetric, so
    the axis, not the head's direction): a body starting along +y arrives lying along x."""
    import json

    from typer.testing import CliRunner

    from cobra_cli.cli import app

    f = tmp_path / "heading.yaml"
    f.write_text("bounds: [-3, -3, 3, 3]\nstart: [-1.0, 0.0, 1.5708]\ngoal: [1.0, 0.5, 0.0]\ngoal_tolerance: 0.2\n"
                 "obstacles:\n  - circle: {center: [0.0, 2.2], radius: 0.4}\n")
    r = CliRunner().invoke(app, ["plan", str(f), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert d["metrics"]["reached"] and d["metrics"]["corridor_violation_max_m"] <= 0.01
    psi = d["trajectory"]["heading"][-1]
    # measured -0.05 rad; without the goal heading the same map ends at -0.37 rad
    assert abs(np.sin(psi - 0.0)) < np.sin(0.15), f"arrived at heading {psi:.2f} rad, goal axis 0"


@pytest.mark.parametrize("decimation", [7, 10])
def test_trajectory_ends_at_the_scored_state(gn, fast_settings, decimation):
    """The decimated trajectory (plan.json `trajectory`) ends at the state the metrics score: its last CoM
    is metrics.final_distance_m from the goal and its last time is traverse_time_s, whatever the number of
    plant samples (1.025 s at 200 Hz: 206 samples, not a multiple of the decimation plus one)."""
    from types import SimpleNamespace

    world = SimpleNamespace(start=(0.0, 0.0, 0.0), goal=(0.6, 0.0), goal_tolerance=0.15)
    res = run_closed_loop(world, np.array([[0, 0], [0.6, 0]]), CORRIDOR, fast_settings, DESC, CS, progress=False,
                          time_limit_s=1.025, nmpc=gn, traj_decimation=decimation)
    assert len(res.joints_t) == 206
    d = float(np.linalg.norm(res.com[-1, :2] - np.asarray(world.goal)))
    assert d == res.metrics["final_distance_m"]
    assert res.t[-1] == res.metrics["traverse_time_s"] == res.joints_t[-1]
    assert np.all(np.diff(res.t) > 0) and res.t[0] == 0.0
    assert len(res.t) == len(res.com) == len(res.heading) == len(res.box_center) == len(res.corridor_index)
    assert np.diff(res.t)[:-1] == pytest.approx(decimation / 200.0)  # every k-th sample, then the last
