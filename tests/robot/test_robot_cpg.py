"""CPG: relative phases lock to phi and amplitudes reach a (default gains, A = -Laplacian)."""

import numpy as np

from cobra_cli.robot.cpg import CPG, CPGParams, CPGSchedule, load_cpg_settings, run_schedule
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits


def test_phases_and_amplitudes_converge():
    desc = load_description()
    n = desc.n_joints
    cpg = CPG(n, load_cpg_settings())
    rng = np.random.default_rng(0)
    params = CPGParams(rng.uniform(0.1, 0.8, n), np.full(n, 2 * np.pi * 0.5), rng.uniform(-2, 2, n - 1))
    _, X = run_schedule(cpg, CPGSchedule.constant(params), 20.0)
    theta, r = X[-1, :n], X[-1, n : 2 * n]
    assert np.max(np.abs(np.diff(theta) - params.phase)) < 1e-3
    assert np.max(np.abs(r - params.amplitude)) < 1e-3


def test_presets_settle_and_q_stays_continuous_under_switching():
    desc = load_description()
    n = desc.n_joints
    cpg = CPG(n, load_cpg_settings())
    g = load_gaits(desc=desc)
    sched = CPGSchedule(np.array([0.0, 3.0]), np.vstack([g["forward"].params.as_vector(), g["sidewind-left"].params.as_vector()]))
    joints, X = run_schedule(cpg, sched, 15.0)
    # q continuous across the switch: no jump (a switch of r sin(theta) itself would jump by up to
    # 2 a ~ 1 rad); the re-phasing transient does move fast (measured up to 14 rad/s, i.e. 0.07 rad a step)
    assert np.max(np.abs(np.diff(joints.q, axis=0))) < 0.1
    assert np.max(np.abs(joints.q)) <= 0.7 * 1.2  # amplitude overshoot of a damping ratio of 0.5: 16 %
    p = g["sidewind-left"].params
    assert np.max(np.abs(np.diff(X[-1, :n]) - p.phase)) < 1e-3
