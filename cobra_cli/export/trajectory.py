"""Joint trajectories for export: regenerated from a plan's CPG schedule or from a preset gait, with the
CPG code the planner uses (:func:`cobra_cli.robot.cpg.run_schedule`), then optionally resampled.

A plan file (``cobra-plan/1``) holds

* ``cpg``: ``t`` (M,), ``amplitude`` (M, n), ``frequency`` (M, n), ``phase`` (M, n-1): the piecewise-constant
  CPG inputs actually sent, row j in force from time t[j] on;
* ``joints``: ``rate_hz`` (the CPG rate), ``names`` (n,), ``t`` (J,), ``q`` (J, n): the joint trajectory
  of the simulation.

The schedule is re-run from the CPG's rest state (straight body, as the planner's plant starts) for
``joints.t[-1]`` seconds; the result must reproduce ``joints.q`` within ``match_tolerance_rad``
(configs/export.yaml), otherwise the CPG settings differ from the planner's and the export is refused.

Resampling (``--rate`` other than the CPG rate): piecewise cubic Hermite interpolation through the CPG
samples using their exact positions and velocities (paper eq. 8): on the step from sample k to k+1 the
input row k is in force, so the cubic uses q' at k with that input and q' at k+1 with the same input
(the left limit; q' jumps where the schedule switches, because theta' depends on omega and phi). The
samples at the CPG's own instants are exact; velocities are the interpolant's derivative.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.export.rosbag import RosbagSettings, check_rosbag_settings
from cobra_cli.planning.planfile import (  # noqa: F401 - the plan-reading half lives with the plan file
    PLAN_FORMAT,
    CPGSamples,
    PlanGait,
    cpg_samples,
    plan_trajectory,
    read_plan_gait,
)
from cobra_cli.robot.cpg import CPG, CPGSchedule, JointTrajectory


@dataclass(frozen=True)
class Ros2ControlSettings:
    hardware_plugin: str = "mock_components/GenericSystem"


@dataclass(frozen=True)
class ExportSettings:
    """Tunables of the export (``configs/export.yaml``)."""

    match_tolerance_rad: float = 1.0e-5
    min_rate_hz: float = 1.0
    max_rate_hz: float = 10000.0
    max_duration_s: float = 3600.0
    rosbag: RosbagSettings = field(default_factory=RosbagSettings)
    ros2_control: Ros2ControlSettings = field(default_factory=Ros2ControlSettings)


def load_export_settings(path: str | os.PathLike[str] | None = None) -> ExportSettings:
    s = load_settings(ExportSettings, "export", path)
    where = str(path) if path is not None else "configs/export.yaml"
    check_rosbag_settings(s.rosbag, where)
    return s


def preset_trajectory(params, duration_s: float, cpg: CPG) -> CPGSamples:
    """A preset gait (CPGParams) held for ``duration_s`` from the straight body at rest, at the CPG rate:
    the amplitudes ramp in within the rate limits (:meth:`CPGSchedule.ramped_start`), exactly as
    ``cobra simulate --gait`` runs it."""
    return cpg_samples(cpg, CPGSchedule.ramped_start(params, cpg.settings), duration_s)


def resample(samples: CPGSamples | JointTrajectory, rate_hz: float) -> JointTrajectory:
    """Resample at ``rate_hz`` over [0, t_end] by piecewise cubic Hermite interpolation (module docstring).

    Returns t (T',) = k / rate_hz for k = 0..floor(t_end rate_hz), q and qd (T', n). A plain
    JointTrajectory is taken as continuous in q' (qd_left = qd)."""
    if isinstance(samples, JointTrajectory):
        samples = CPGSamples(samples, samples.qd)
    tr = samples.traj
    t_end = float(tr.t[-1])
    n_out = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    t_new = np.minimum(np.arange(n_out) / rate_hz, t_end)
    if len(tr.t) < 2:
        return JointTrajectory(t=t_new, q=np.repeat(tr.q[:1], n_out, 0), qd=np.repeat(tr.qd[:1], n_out, 0))
    i = np.clip(np.searchsorted(tr.t, t_new, side="right") - 1, 0, len(tr.t) - 2)
    h = (tr.t[i + 1] - tr.t[i])[:, None]
    s = (t_new - tr.t[i])[:, None] / h
    p0, p1 = tr.q[i], tr.q[i + 1]
    m0, m1 = tr.qd[i] * h, samples.qd_left[i + 1] * h  # the input of step i at both ends
    s2, s3 = s * s, s * s * s
    q = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
    dq = (
        (6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1
    ) / h
    # the last sample sits at t_end exactly: keep the CPG's own (right) velocity there
    end = np.isclose(t_new, t_end, rtol=0, atol=1e-12)
    q[end], dq[end] = tr.q[-1], tr.qd[-1]
    return JointTrajectory(t=t_new, q=q, qd=dq)


__all__ = [
    "PLAN_FORMAT",
    "ExportSettings",
    "CPGSamples",
    "PlanGait",
    "load_export_settings",
    "plan_trajectory",
    "preset_trajectory",
    "read_plan_gait",
    "resample",
]
