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


def test_ramped_schedules_respect_rate_limits_and_servo_velocity():
    """Every preset started from the straight body, and a switch between presets, stays within the
    servo's velocity limit; the unramped step start does not (why the ramp exists)."""
    import itertools

    from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, ramp_rows, run_schedule
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits

    desc = load_description()
    settings = load_cpg_settings()
    cpg = CPG(desc.n_joints, settings)
    gaits = load_gaits(desc=desc)
    vmax = desc.velocity_limit
    for g in gaits.values():
        jt, _ = run_schedule(cpg, CPGSchedule.ramped_start(g.params, settings), 8.0)
        assert np.all(np.abs(jt.qd) <= vmax), g.name
        assert np.all(jt.q <= desc.q_max) and np.all(jt.q >= desc.q_min), g.name
    sw = gaits["sidewind-left"].params
    step_start, _ = run_schedule(cpg, CPGSchedule.constant(sw), 8.0)
    assert np.abs(step_start.qd).max() > vmax.max()
    for a, b in itertools.permutations(["sidewind-left", "sidewind-right", "forward", "turn-left"], 2):
        sched = CPGSchedule.ramped_start(gaits[a].params, settings).then(4.0, gaits[b].params.as_vector(), settings)
        jt, _ = run_schedule(cpg, sched, 12.0)
        assert np.all(np.abs(jt.qd) <= vmax), (a, b)
        # the switch is recorded as rows from t = 4.0 on, ending exactly at the new inputs
        assert np.all(np.diff(sched.t) > 0) and sched.t[np.searchsorted(sched.t, 4.0)] == 4.0
        np.testing.assert_array_equal(sched.U[-1], gaits[b].params.as_vector())
    n = desc.n_joints
    u0, u1 = np.zeros(3 * n - 1), np.concatenate([np.full(n, 1.0), np.full(n, 3.0), np.full(n - 1, -1.0)])
    t, U = ramp_rows(u0, u1, 1.0, settings)
    period = t[1] - t[0]
    steps = np.abs(np.diff(np.vstack([u0, U]), axis=0))
    r = settings.ramp
    assert np.all(steps[:, :n] <= r.amplitude_rate * period + 1e-12)
    assert np.all(steps[:, n : 2 * n] <= r.frequency_rate * period + 1e-12)
    assert np.all(steps[:, 2 * n :] <= r.phase_rate * period + 1e-12)
    assert t[0] == 1.0
