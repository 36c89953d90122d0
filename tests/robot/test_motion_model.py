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


def test_the_body_models_exact_form_is_the_motion_models():
    """The default plant's and the ``body`` engine's exact numerics (BodyModel.hard_map) integrate the same
    trajectory as robot/motion.py's engine and plant: a 20 s replay, and chunked closed-loop plants."""
    from cobra_cli.control.closed_loop import KinematicPlant, RobotMotionPlant
    from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
    from cobra_cli.robot.body_model import BodyModel
    from cobra_cli.robot.cpg import CPG, CPGSchedule, JointTrajectory, load_cpg_settings, start_state
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.sim.body_engine import simulate_body
    from cobra_cli.sim.kinematic import simulate_kinematic

    cs, s = load_cpg_settings(), load_nmpc_settings()
    cpg = CPG(DESC.n_joints, cs)
    p = load_gaits(desc=DESC)["turn-left"].params
    n = int(round(20.0 / cpg.dt))
    _, q, qd = cpg.rollout(cpg.initial_state(p, settled=True), np.broadcast_to(p.as_vector(), (n, 3 * DESC.n_joints - 1)))
    jt = JointTrajectory(t=cpg.dt * np.arange(len(q)), q=q, qd=qd)
    a = simulate_body(DESC, jt, (0.2, -0.1, 0.4), settings=s)
    b = simulate_kinematic(DESC, jt, (0.2, -0.1, 0.4), progress=False)
    assert np.linalg.norm(b.com[-1, :2] - b.com[0, :2]) > 0.05  # it moves
    assert np.abs(a.com - b.com).max() < 1e-6
    assert np.abs(a.links - b.links).max() < 1e-6
    assert np.abs(a.heading - b.heading).max() < 1e-6
    np.testing.assert_array_equal(a.contacts, b.contacts)
    g = np.asarray(s.presets["sidewind-left"], float)
    coms = []
    for cls in (KinematicPlant, RobotMotionPlant):
        pl = cls(DESC, cs, BodyModel(DESC, s.model), (0.3, -0.2, 0.7))
        sched = CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), DESC)[None]).then(
            0.0, gait_vectors(g, DESC), cs)
        pl.x = start_state(pl.cpg, sched)
        U = sched.step_inputs(int(round(5.0 / pl.dt)), pl.dt)
        coms.append(np.concatenate([pl.advance(U[k : k + 37])[1] for k in range(0, len(U), 37)]))
    assert np.linalg.norm(coms[1][-1, :2] - coms[1][0, :2]) > 0.3
    assert np.abs(coms[0] - coms[1]).max() < 1e-6
