"""The NMPC's smooth body model (robot/body_model.py) against the robot's exact motion model
(robot/motion.py, which agrees with MuJoCo): a travelling pitch wave must propel the body the same way.

With configs/nmpc.yaml ``model.ground_weight_m: 0.01`` the smooth ground plane hugged the lowest links
and the pitch wave went the wrong way in 20 of 24 random pitch-only gaits (6 s each; MuJoCo agreed with
the motion model in 22 of 23), so the corridor gaits the NMPC chose went backwards in MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import ModelPlant
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule, load_cpg_settings, start_state
from cobra_cli.robot.description import load_description


def _schedule(desc, cs, s, g):
    return CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), desc)[None]).then(
        0.0, gait_vectors(g, desc), cs)


def _displacement(desc, cs, s, g, seconds=6.0):
    """The CoM after ``seconds`` of gait g on the body model in its exact form (the model plant)."""
    pl = ModelPlant(desc, cs, BodyModel(desc, s.model), (0.0, 0.0, 0.0))
    sched = _schedule(desc, cs, s, g)
    pl.x = start_state(pl.cpg, sched)
    _, com, *_ = pl.advance(sched.step_inputs(int(round(seconds / pl.dt)), pl.dt))
    return com[-1, :2]


def _motion_displacement(desc, cs, s, g, seconds=6.0):
    """The same on robot/motion.py's motion model (one run from the straight body)."""
    from cobra_cli.robot.cpg import CPG
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import load_rom_settings

    mm = MotionModel(desc, load_rom_settings(), cs)
    cpg = CPG(desc.n_joints, cs)
    sched = _schedule(desc, cs, s, g)
    _, q, _ = cpg.rollout(start_state(cpg, sched), sched.step_inputs(int(round(seconds / cpg.dt)), cpg.dt))
    q[0] = 0.0
    pose = mm.pose_from_com(np.zeros(desc.n_joints), (0.0, 0.0), 0.0)
    run = mm.run_joints(q, cpg.dt, pose, heading0=0.0)
    return run.rom.P_com[-1, :2]


@pytest.mark.slow
def test_pitch_wave_direction_agrees_with_the_motion_model():
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    rng = np.random.default_rng(1)
    lb, ub = np.asarray(s.gait_lower, float), np.asarray(s.gait_upper, float)
    agree, counted = 0, 0
    for _ in range(12):
        g = np.asarray(s.hold, float).copy()
        g[0] = 0.3 + 0.3 * rng.random()  # pitch amplitude
        g[2] = lb[2] + (ub[2] - lb[2]) * rng.random()  # phase per joint: the wave's direction and length
        g[4] = lb[4] + (ub[4] - lb[4]) * rng.random()  # frequency
        d_exact = _motion_displacement(desc, cs, s, g)
        if abs(d_exact[0]) < 0.02:
            continue  # standing wave: no direction to compare
        d_smooth = _displacement(desc, cs, s, g)
        counted += 1
        agree += np.sign(d_smooth[0]) == np.sign(d_exact[0])
    assert counted >= 5
    assert agree >= 0.75 * counted, f"pitch-wave direction agrees in {agree} of {counted} gaits"
