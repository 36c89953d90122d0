"""The one motion model (robot/motion_model.py): its smooth pieces reach the exact ones as s -> 0, the
numpy and CasADi forms are the same function, and the exact form the plants use is robot/motion.py's."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cobra_cli.robot import motion_model as mm
from cobra_cli.robot.description import load_description
from cobra_cli.robot.kinematics import Kinematics

DESC = load_description()


def _shapes(n: int, amp: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.zeros((n, 6 + DESC.n_joints))
    X[:, 6:] = rng.uniform(-amp, amp, (n, DESC.n_joints))
    return Kinematics(DESC).fk_batch(X)


def test_barrier_ground_plane_converges_to_the_exact_facet():
    S = _shapes(150, 0.3)
    a0, b0, c0 = mm.ground_plane_exact(S, DESC.mass)
    x, y, z = S[:, 0], S[:, 1], S[:, 2]
    assert (z - (a0[:, None] * x + b0[:, None] * y + c0[:, None])).min() >= -1e-9  # below every link
    med = []
    for s in (3e-3, 1e-3, 3e-4, 1e-4, 3e-5):
        a, b, c = mm.ground_plane(S, DESC.mass, s, steps=20)
        assert (z - (a[:, None] * x + b[:, None] * y + c[:, None])).min() > 0  # strictly feasible
        med.append(float(np.median(np.hypot(a - a0, b - b0))))
    assert all(m1 < m0 for m0, m1 in zip(med, med[1:], strict=False)), med
    assert med[-1] < 0.05 * med[0], med  # about linear in s


def test_numpy_and_casadi_are_one_definition():
    S = _shapes(3, 0.4, seed=3)
    P = ca.SX.sym("P", 3, DESC.n_links)
    f = ca.Function("plane", [P], [ca.vertcat(*mm.ground_plane(P, DESC.mass, 1e-3, steps=8))])
    R = ca.Function("R", [P], [mm.level_rotation(P, DESC.mass, 1e-3, steps=8, passes=2)])
    a, b, c = mm.ground_plane(S, DESC.mass, 1e-3, steps=8)
    Rn = mm.level_rotation(S, DESC.mass, 1e-3, steps=8, passes=2)
    for i in range(len(S)):
        np.testing.assert_allclose(np.asarray(f(S[i])).ravel(), [a[i], b[i], c[i]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(R(S[i])), Rn[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(Rn[i] @ Rn[i].T, np.eye(3), atol=1e-12)


def test_smooth_pieces_are_exact_at_zero_and_approach_it():
    rng = np.random.default_rng(2)
    z = rng.uniform(0, 0.15, (20, DESC.n_links))
    np.testing.assert_array_equal(mm.soft_min(z, 0.0), z.min(-1))
    exact = mm.contact_weights(z, 0.015, mm.Smoothing())
    np.testing.assert_array_equal(exact, (z <= z.min(-1, keepdims=True) + 0.015).astype(float))
    d_prev = np.inf
    for s in (3e-3, 1e-3, 1e-4):
        w = mm.contact_weights(z, 0.015, mm.Smoothing(contact_m=s, lowest_m=s))
        gap = np.abs(z - z.min(-1, keepdims=True) - 0.015)
        d = np.abs(w - exact)[gap > 0.02].max()  # away from the threshold the sigmoid is the step
        assert d < d_prev
        d_prev = d
    assert d_prev < 1e-6
    zs = ca.SX.sym("z", 1, DESC.n_links)
    g = ca.Function("w", [zs], [mm.contact_weights(zs, 0.015, mm.Smoothing(contact_m=1e-3, lowest_m=1e-3))])
    np.testing.assert_allclose(np.asarray(g(z[0][None, :])).ravel(),
                               mm.contact_weights(z[:1], 0.015, mm.Smoothing(contact_m=1e-3, lowest_m=1e-3))[0], atol=1e-14)


def test_exact_ground_plane_needs_numpy():
    with pytest.raises(ValueError, match="exact"):
        mm.ground_plane(ca.SX.sym("P", 3, DESC.n_links), DESC.mass, 0.0)


def _rule(rule: str):
    import dataclasses

    from cobra_cli.control.nmpc import load_nmpc_settings

    s = load_nmpc_settings()
    return dataclasses.replace(s, model=dataclasses.replace(s.model, ground_rule=rule))


def _turning_joints(seconds: float):
    from cobra_cli.robot.cpg import CPG, JointTrajectory, load_cpg_settings
    from cobra_cli.robot.gaits import load_gaits

    cpg = CPG(DESC.n_joints, load_cpg_settings())
    p = load_gaits(desc=DESC)["turn-left"].params
    n = int(round(seconds / cpg.dt))
    _, q, qd = cpg.rollout(cpg.initial_state(p, settled=True), np.broadcast_to(p.as_vector(), (n, 3 * DESC.n_joints - 1)))
    return JointTrajectory(t=cpg.dt * np.arange(len(q)), q=q, qd=qd), cpg.dt


def test_the_hull_rules_exact_form_is_the_motion_models():
    """Rule hull: the model engine's exact numerics (BodyModel.hard_map) integrate the same trajectory as
    robot/motion.py's MotionModel.run_joints (a 20 s replay of a turning gait)."""
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import load_rom_settings
    from cobra_cli.sim.body_engine import simulate_body

    jt, dt = _turning_joints(20.0)
    start = (0.2, -0.1, 0.4)
    a = simulate_body(DESC, jt, start, settings=_rule("hull"))
    mo = MotionModel(DESC, load_rom_settings())
    run = mo.run_joints(jt.q, dt, mo.pose_from_com(jt.q[0], start[:2], start[2]), heading0=start[2])
    com = run.rom.P_com[:, :2]
    assert np.linalg.norm(com[-1] - com[0]) > 0.05  # it moves
    assert np.abs(a.com[:, :2] - com).max() < 1e-6


@pytest.mark.parametrize("rule", ["plane", "hull"])
def test_model_plant_and_model_engine_are_one_trajectory(rule):
    """The plant the NMPC steers (chunked) and the replay engine integrate the same trajectory, per rule."""
    from cobra_cli.control.nmpc import gait_vectors
    from cobra_cli.control.plant import ModelPlant
    from cobra_cli.robot.body_model import BodyModel
    from cobra_cli.robot.cpg import CPGSchedule, JointTrajectory, load_cpg_settings, start_state
    from cobra_cli.sim.body_engine import simulate_body

    cs, s = load_cpg_settings(), _rule(rule)
    pl = ModelPlant(DESC, cs, BodyModel(DESC, s.model), (0.0, 0.0, 0.0))
    sched = CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), DESC)[None]).then(
        0.0, gait_vectors(np.asarray(s.presets["sidewind-left"], float), DESC), cs)
    pl.x = start_state(pl.cpg, sched)
    U = sched.step_inputs(int(round(5.0 / pl.dt)), pl.dt)
    com = np.concatenate([pl.advance(U[k : k + 37])[1] for k in range(0, len(U), 37)])
    x = start_state(pl.cpg, sched)
    _, q, qd = pl.cpg.rollout(x, U)
    q[0] = 0.0  # the plant starts from the straight body
    e = simulate_body(DESC, JointTrajectory(t=pl.dt * np.arange(len(q)), q=q, qd=qd), (0.0, 0.0, 0.0), settings=s)
    assert np.linalg.norm(com[-1, :2]) > 0.3  # it moves
    np.testing.assert_allclose(e.com[1:, :2], com[:, :2], rtol=0, atol=1e-9)


def test_plane_rule_numpy_and_casadi_are_one_definition():
    S = _shapes(4, 0.4, seed=5)
    P = ca.SX.sym("P", 3, DESC.n_links)
    a, b = mm.ground_plane_ls(P, 0.05)
    f = ca.Function("plane", [P], [ca.vertcat(a, b), mm.rodrigues_to_up(a, b)])
    an, bn = mm.ground_plane_ls(S, 0.05)
    Rn = mm.rodrigues_to_up(an, bn)
    for i in range(len(S)):
        ab, R = f(S[i])
        np.testing.assert_allclose(np.asarray(ab).ravel(), [an[i], bn[i]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(R), Rn[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(Rn[i] @ Rn[i].T, np.eye(3), atol=1e-12)
        n = np.array([-an[i], -bn[i], 1.0]) / np.sqrt(an[i] ** 2 + bn[i] ** 2 + 1)
        np.testing.assert_allclose(Rn[i] @ n, [0, 0, 1], atol=1e-12)  # the plane's normal goes up


def test_plane_rule_rests_on_the_lowest_links():
    """The refit with lowness weights lies closer to the lowest links than the plain least-squares plane."""
    S = _shapes(40, 0.4, seed=6)
    x, y, z = S[:, 0], S[:, 1], S[:, 2]
    a1, b1 = mm.ground_plane_ls(S, 1e6)  # lowness scale >> heights: uniform weights, the plain fit
    a2, b2 = mm.ground_plane_ls(S, 0.05)
    h1 = np.sort(z - a1[:, None] * x - b1[:, None] * y, -1)
    h2 = np.sort(z - a2[:, None] * x - b2[:, None] * y, -1)
    # spread of the three lowest links about their plane: smaller with the lowness weights
    assert np.median(h2[:, 2] - h2[:, 0]) < np.median(h1[:, 2] - h1[:, 0])


def test_plane_rules_smooth_form_reaches_its_exact_form():
    """Rule plane: body_expr smooth -> exact as the contact, lowest-link and box smoothness -> 0 (the plane
    itself is the same in both forms), away from the contact threshold."""
    import dataclasses

    from cobra_cli.robot.body_model import BodyModel

    s = _rule("plane").model
    rng = np.random.default_rng(4)
    Q, Qd = rng.uniform(-0.4, 0.4, (DESC.n_joints, 30)), rng.uniform(-1, 1, (DESC.n_joints, 30))
    exact = BodyModel(DESC, s).hard_fun.map(30)(Q, Qd)
    L = BodyModel(DESC, s).level_shapes(Q.T)
    z = L[:, 2, :]
    far = (np.abs(z - z.min(-1, keepdims=True) - s.contact_epsilon_m) > 2e-3).all(-1)  # no link near the threshold
    assert far.sum() >= 5
    errs = []
    for sm in (3e-3, 1e-4, 1e-5):
        t = dataclasses.replace(s, contact_smoothing_m=sm, softmin_m=sm, box_smoothing_m=sm)
        out = BodyModel(DESC, t).smooth_fun.map(30)(Q, Qd)
        errs.append(max(float(np.abs(np.asarray(o)[:, far] - np.asarray(e)[:, far]).max()) for o, e in zip(out, exact,
                                                                                                        strict=True)))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-3, errs
