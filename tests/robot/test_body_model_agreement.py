"""The NMPC's motion model (robot/body_model.py at configs/nmpc.yaml ``model``) against robot/motion.py's
exact model (which agrees with MuJoCo): a travelling pitch wave must propel the body the same way. Ground
rule ``plane``: its exact form (the model plant); ``hull``: its smooth form (its exact form is motion.py's).

With the former ground rule (a weighted least-squares plane, lowness scale 0.01 m) the smooth plane hugged
the lowest links and the pitch wave went the wrong way in 20 of 24 random pitch-only gaits (6 s each;
MuJoCo agreed with the motion model in 22 of 23), so the corridor gaits the NMPC chose went backwards in
MuJoCo."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import ModelPlant
from cobra_cli.robot.body_model import BodyModel, integrate_planar
from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, start_state
from cobra_cli.robot.description import load_description


def _schedule(desc, cs, s, g):
    return CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), desc)[None]).then(
        0.0, gait_vectors(g, desc), cs)


def _plant_displacement(model: BodyModel, desc, cs, s, g, seconds):
    """The CoM after ``seconds`` of gait g on the model's exact form (the model plant)."""
    pl = ModelPlant(desc, cs, model, (0.0, 0.0, 0.0))
    sched = _schedule(desc, cs, s, g)
    pl.x = start_state(pl.cpg, sched)
    _, com, *_ = pl.advance(sched.step_inputs(int(round(seconds / pl.dt)), pl.dt))
    return com[-1, :2]


def _motion_displacement(desc, cs, s, g, seconds):
    """The same on robot/motion.py's motion model (one run from the straight body)."""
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
@pytest.mark.parametrize("rule", ["plane", "hull"])
def test_pitch_wave_direction_agrees_with_the_exact_model(rule):
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    model = BodyModel(desc, dataclasses.replace(s.model, ground_rule=rule))
    rng = np.random.default_rng(1)
    lb, ub = np.asarray(s.gait_lower, float), np.asarray(s.gait_upper, float)
    agree, counted = 0, 0
    for _ in range(12):
        g = np.asarray(s.hold, float).copy()
        g[0] = 0.3 + 0.3 * rng.random()  # pitch amplitude
        g[2] = lb[2] + (ub[2] - lb[2]) * rng.random()  # phase per joint: the wave's direction and length
        g[4] = lb[4] + (ub[4] - lb[4]) * rng.random()  # frequency
        d_exact = _motion_displacement(desc, cs, s, g, 6.0)
        if abs(d_exact[0]) < 0.02:
            continue  # standing wave: no direction to compare
        if rule == "plane":
            d_model = _plant_displacement(model, desc, cs, s, g, 6.0)
        else:
            d_model = _smooth_displacement(model, desc, cs, s, g, 6.0)
        counted += 1
        agree += np.sign(d_model[0]) == np.sign(d_exact[0])
    assert counted >= 5
    assert agree >= 0.75 * counted, f"pitch-wave direction agrees in {agree} of {counted} gaits"
