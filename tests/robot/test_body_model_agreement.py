"""The NMPC's smooth motion model (robot/body_model.py body_expr at configs/nmpc.yaml ``model``) against
the same model's exact form (robot/motion.py, which agrees with MuJoCo): a travelling pitch wave must
propel the body the same way.

With the former ground rule (a weighted least-squares plane, lowness scale 0.01 m) the smooth plane hugged
the lowest links and the pitch wave went the wrong way in 20 of 24 random pitch-only gaits (6 s each;
MuJoCo agreed with the motion model in 22 of 23), so the corridor gaits the NMPC chose went backwards in
MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.control.closed_loop import RobotMotionPlant
from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.robot.body_model import BodyModel, integrate_planar
from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, start_state
from cobra_cli.robot.description import load_description


def _schedule(desc, cs, s, g):
    return CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), desc)[None]).then(
        0.0, gait_vectors(g, desc), cs)


def _exact_displacement(desc, cs, s, g, seconds):
    pl = RobotMotionPlant(desc, cs, BodyModel(desc, s.model), (0.0, 0.0, 0.0))
    sched = _schedule(desc, cs, s, g)
    pl.x = start_state(pl.cpg, sched)
    _, com, *_ = pl.advance(sched.step_inputs(int(round(seconds / pl.dt)), pl.dt))
    return com[-1, :2]


def _smooth_displacement(model: BodyModel, desc, cs, s, g, seconds):
    """The smooth model's twist at each CPG step's (q, qd), integrated with the midpoint heading."""
    cpg = CPG(desc.n_joints, cs)
    sched = _schedule(desc, cs, s, g)
    n = int(round(seconds / cpg.dt))
    _, q, qd = cpg.rollout(start_state(cpg, sched), sched.step_inputs(n, cpg.dt))
    tw = np.asarray(model.smooth_map(n)(q[:n].T, qd[:n].T)[0]).T
    _, com, _ = integrate_planar(tw, np.zeros(2), 0.0, 0.0, cpg.dt)
    return com[-1]


@pytest.mark.slow
def test_pitch_wave_direction_agrees_with_the_exact_model():
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    model = BodyModel(desc, s.model)
    rng = np.random.default_rng(1)
    lb, ub = np.asarray(s.gait_lower, float), np.asarray(s.gait_upper, float)
    agree, counted = 0, 0
    for _ in range(12):
        g = np.asarray(s.hold, float).copy()
        g[0] = 0.3 + 0.3 * rng.random()  # pitch amplitude
        g[2] = lb[2] + (ub[2] - lb[2]) * rng.random()  # phase per joint: the wave's direction and length
        g[4] = lb[4] + (ub[4] - lb[4]) * rng.random()  # frequency
        d_exact = _exact_displacement(desc, cs, s, g, 6.0)
        if abs(d_exact[0]) < 0.02:
            continue  # standing wave: no direction to compare
        d_smooth = _smooth_displacement(model, desc, cs, s, g, 6.0)
        counted += 1
        agree += np.sign(d_smooth[0]) == np.sign(d_exact[0])
    assert counted >= 5
    assert agree >= 0.75 * counted, f"pitch-wave direction agrees in {agree} of {counted} gaits"
