"""Command shaping: the NMPC's gait numbers as they are sent to the CPG -- idle yaw phases held, the wave
amplitudes saturated to the servos' speed, the new numbers scheduled as the rate-limited ramp of
:meth:`CPGSchedule.then` (configs/cpg.yaml ``ramp``) within the servos' velocity limit."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cobra_cli.control.nmpc import NMPCSettings, gait_vectors
from cobra_cli.robot.cpg import CPGSchedule, CPGSettings, start_state
from cobra_cli.robot.description import RobotDescription


class Command(NamedTuple):
    """A command ready to send: the gait numbers as sent, the schedule that sends them, the CPG state to
    continue from, and how many times the amplitudes were reduced to stay within the servo limits."""

    g: np.ndarray
    schedule: CPGSchedule
    x0: np.ndarray
    reductions: int


def hold_idle_yaw_phases(g: np.ndarray, g_prev: np.ndarray, yaw_idle_rad: float) -> np.ndarray:
    """With the yaw wave idle (amplitude g[1] below ``yaw_idle_rad``), its phase numbers (yaw offset g[3],
    offset gradient g[5]) do not move any joint, so keep the values in force (g_prev) instead of sending
    the optimiser's arbitrary ones: a change of them still changes the CPG's phase inputs phi, and the
    phase-locking transient (slowest mode ~2.5 s) then disturbs the pitch wave's relative phases, and the
    shared ramp (CPGSchedule.then) lengthens every other change of the command."""
    g = np.array(g, float)
    if g[1] < yaw_idle_rad and g_prev is not None:
        g[3], g[5] = g_prev[3], g_prev[5]
    return g


def limit_servo_speed(g: np.ndarray, desc: RobotDescription, fraction: float) -> np.ndarray:
    """Saturate the command before it is sent: scale the pitch (g[0]) and yaw (g[1]) wave amplitudes so
    that their steady joint speed a * 2 pi f (g[4] in Hz) stays below ``fraction`` of the servos'
    velocity limit; the remaining headroom absorbs the CPG's ramp transients. (As an NMPC constraint
    the same bound made the narrow-corridor run fail, so it acts on the output, like any actuator
    saturation; the optimiser sees the saturated gait as its warm start and current input.)"""
    g = np.array(g, float)
    w = 2 * np.pi * g[4]
    for i, joints in ((0, desc.pitch_joints), (1, desc.yaw_joints)):
        if len(joints) and w > 0:
            a_max = fraction * float(np.min(desc.velocity_limit[joints])) / w
            g[i] = min(g[i], a_max)
    return g


def send_within_limits(g, pl, sched, u_cur, cpg_settings: CPGSettings, desc: RobotDescription, check_s: float,
                       shrink: float = 0.9, tries: int = 12) -> Command:
    """Schedule the gait numbers g after ``sched`` (None: from rest, phase-locked, :func:`start_state`) so
    that the CPG's joint speeds over the next ``check_s`` (the ramp transients included) stay within the
    servos' velocity limit: both wave amplitudes are scaled by ``shrink`` until they do (a steady-speed
    bound alone, :func:`limit_servo_speed`, let a ramp overshoot to 3.106 rad/s against 3.1).

    Returns (g as sent, the new schedule, the CPG state to continue from, number of reductions)."""
    dt = pl.cpg.dt
    k0 = int(round(pl.t / dt))
    n = max(1, int(round(check_s / dt)))
    g = np.array(g, float)
    for i in range(tries + 1):
        u_new = gait_vectors(g, desc)
        if sched is None:
            trial = CPGSchedule(np.array([0.0]), np.asarray(u_cur, float)[None, :]).then(0.0, u_new, cpg_settings)
            x0 = start_state(pl.cpg, trial)
        else:
            trial, x0 = sched.then(pl.t, u_new, cpg_settings), pl.x
        _, _, qd = pl.cpg.rollout(x0, trial.step_inputs(k0 + n, dt)[k0:])
        if i == tries or np.all(np.abs(qd) <= 0.995 * desc.velocity_limit):
            return Command(g, trial, x0, i)
        g[0] *= shrink
        g[1] *= shrink
    raise AssertionError("unreachable")


def shape_command(g, pl, sched, u, cpg_settings: CPGSettings, desc: RobotDescription, s: NMPCSettings) -> Command:
    """Gait numbers g as they will be sent: saturated (:func:`limit_servo_speed`) and scheduled within the
    servo limits over the horizon (:func:`send_within_limits`)."""
    return send_within_limits(limit_servo_speed(g, desc, s.servo_velocity_fraction), pl, sched, u, cpg_settings,
                              desc, s.horizon_steps * s.step_s)
