"""The motion plant (motion_plant.RobotMotionPlant) advanced in the loop's chunks integrates as one run of
the motion model would: its ground rule continues from the previous chunk's up direction, so a plan
planned on `--plant motion` replays on the kinematic engine as it was planned."""

from __future__ import annotations

import numpy as np

from cobra_cli.control.motion_plant import RobotMotionPlant
from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule, load_cpg_settings, run_schedule
from cobra_cli.robot.description import load_description


def test_chunked_motion_plant_equals_one_run():
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    g = np.asarray(s.presets["sidewind-left"], float)
    sched = CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), desc)[None]).then(
        0.0, gait_vectors(g, desc), cs)
    pl = RobotMotionPlant(desc, cs, BodyModel(desc, s.model), (0.0, 0.0, 0.0))
    joints, X = run_schedule(pl.cpg, sched, 3.0)
    pl.x = X[0]
    U = sched.step_inputs(len(joints.t) - 1, pl.dt)
    coms = [np.r_[pl.com, pl.height][None]]
    for k in range(0, len(U), 24):  # the loop's 0.12 s updates
        _, com, *_ = pl.advance(U[k : k + 24])
        coms.append(com)
    chunked = np.vstack(coms)
    one = pl.mm.run_joints(joints.q, pl.dt, pl.mm.pose_from_com(joints.q[0], (0.0, 0.0), 0.0), heading0=0.0)
    assert chunked.shape == one.rom.P_com.shape
    # the body tips onto new supports along the way: without the carried up direction the two part by cm
    assert np.abs(chunked - one.rom.P_com).max() < 1e-9
    assert np.linalg.norm(one.rom.P_com[-1, :2]) > 0.3  # the gait moved the body
