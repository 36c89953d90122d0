"""Command shaping (control/command.py): idle yaw phases held, servo-speed saturation, and the schedule
sent within the servos' velocity limit."""

from __future__ import annotations

import numpy as np

from cobra_cli.control.command import Command, hold_idle_yaw_phases, send_within_limits, shape_command
from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import make_plant
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description

DESC, CS, S = load_description(), load_cpg_settings(), load_nmpc_settings()


def test_idle_yaw_phases_are_kept_only_while_the_yaw_wave_is_idle():
    g_prev = np.array([0.4, 0.0, 0.5, 1.0, 0.5, -2.0])
    g = np.array([0.5, 0.01, 0.6, -1.0, 0.5, 3.0])
    held = hold_idle_yaw_phases(g, g_prev, 0.02)
    assert held[3] == 1.0 and held[5] == -2.0 and held[0] == 0.5 and held[2] == 0.6
    assert np.array_equal(hold_idle_yaw_phases(g, g_prev, 0.0), g)  # 0: off
    assert g[3] == -1.0  # the input is not modified


def test_sent_command_stays_within_the_servo_velocity_limit():
    """A fast wide gait ramped in from the straight body at rest (its frequency and phases, no amplitude):
    the schedule sent keeps every joint speed over the check window within
    the limit, by scaling both amplitudes down (counted); a slow gait is sent as it is."""
    pl = make_plant("model", DESC, CS, BodyModel(DESC, S.model), (0.0, 0.0, 0.0))
    u0 = np.zeros(3 * DESC.n_joints - 1)
    fast = np.array([0.9, 1.0, 0.5, 0.0, 1.0, 0.0])  # steady joint speed 2 pi a f above the limit
    rest = gait_vectors(fast, DESC)
    rest[: DESC.n_joints] = 0.0
    cmd = send_within_limits(fast, pl, None, rest, CS, DESC, 6.0)
    assert isinstance(cmd, Command) and cmd.reductions > 0
    assert cmd.g[0] < fast[0] and cmd.g[1] < fast[1] and np.array_equal(cmd.g[2:], fast[2:])
    n = int(round(6.0 / pl.dt))
    _, _, qd = pl.cpg.rollout(cmd.x0, cmd.schedule.step_inputs(n, pl.dt))
    assert np.all(np.abs(qd) <= DESC.velocity_limit)
    slow = np.array([0.2, 0.0, 0.5, 0.0, 0.3, 0.0])
    c2 = shape_command(slow, pl, None, u0, CS, DESC, S)
    assert c2.reductions == 0 and np.array_equal(c2.g, slow)
