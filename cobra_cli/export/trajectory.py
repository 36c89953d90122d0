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

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import CPG, CPGSchedule, JointTrajectory, run_schedule
from cobra_cli.robot.description import RobotDescription

PLAN_FORMAT = "cobra-plan/1"


@dataclass(frozen=True)
class ExportSettings:
    """Tunables of the export (``configs/export.yaml``)."""

    match_tolerance_rad: float = 1.0e-5
    min_rate_hz: float = 1.0
    max_rate_hz: float = 10000.0
    max_duration_s: float = 3600.0


def load_export_settings(path: str | os.PathLike[str] | None = None) -> ExportSettings:
    return load_settings(ExportSettings, "export", path)


@dataclass(frozen=True)
class PlanGait:
    """The gait part of a plan file.

    schedule: CPGSchedule (t (M,), U (M, 3n-1)); joints_t (J,), joints_q (J, n) as recorded at
    ``rate_hz``; map_name and status for the export's metadata."""

    file: str
    map_name: str | None
    status: str | None
    schedule: CPGSchedule
    joint_names: list[str]
    rate_hz: float
    joints_t: np.ndarray | None
    joints_q: np.ndarray | None
    duration_s: float | None = None  # cpg.duration_s, used only when the plan has no joints record


def _matrix(f: str, data: dict, key: str, cols: int, where: str) -> np.ndarray:
    if key not in data:
        raise InvalidInput(f"{f}: {where}.{key}: missing")
    v = data[key]
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{f}: {where}.{key}: expected a list of {cols}-number rows") from None
    if isinstance(v, bool) or arr.ndim != 2 or arr.shape[1] != cols or arr.shape[0] == 0:
        raise InvalidInput(f"{f}: {where}.{key}: expected a non-empty list of rows of {cols} numbers")
    if _has_bool(v):
        raise InvalidInput(f"{f}: {where}.{key}: expected numbers, got true/false")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{f}: {where}.{key}: values must be finite numbers")
    return arr


def _vector(f: str, data: dict, key: str, where: str) -> np.ndarray:
    if key not in data:
        raise InvalidInput(f"{f}: {where}.{key}: missing")
    v = data[key]
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{f}: {where}.{key}: expected a list of numbers") from None
    if arr.ndim != 1 or arr.size == 0 or _has_bool(v):
        raise InvalidInput(f"{f}: {where}.{key}: expected a non-empty list of numbers")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{f}: {where}.{key}: values must be finite numbers")
    return arr


def _has_bool(v: Any) -> bool:
    if isinstance(v, bool):
        return True
    if isinstance(v, list):
        return any(_has_bool(x) for x in v)
    return False


def _section(f: str, plan: dict, key: str) -> dict:
    if key not in plan or plan[key] is None:
        status = plan.get("status")
        hint = (
            f" (plan status '{status}': make the plan with the gait stage)" if isinstance(status, str) else ""
        )
        raise InvalidInput(f"{f}: {key}: missing, the plan has no gait{hint}")
    if not isinstance(plan[key], dict):
        raise InvalidInput(f"{f}: {key}: expected an object")
    return plan[key]


def read_plan_gait(
    path: str | os.PathLike[str], desc: RobotDescription, max_duration_s: float = 3600.0
) -> PlanGait:
    """Read and validate the gait part of ``plan.json``. Missing, corrupt or other-format files raise
    InvalidInput (exit 2) with one line; so does a gait longer than ``max_duration_s``."""
    p = Path(path)
    f = str(p)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise InvalidInput(f"{f}: plan file not found") from None
    except IsADirectoryError:
        raise InvalidInput(f"{f}: is a directory, expected a plan.json file") from None
    except OSError as exc:
        raise InvalidInput(f"{f}: cannot read: {exc.strerror}") from None
    try:
        plan = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InvalidInput(f"{f}: not UTF-8 text, expected a plan.json file") from None
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{f}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise InvalidInput(f"{f}: not valid JSON: nested too deeply") from None
    if not isinstance(plan, dict):
        raise InvalidInput(f"{f}: expected a JSON object of format '{PLAN_FORMAT}'")
    fmt = plan.get("format")
    if fmt != PLAN_FORMAT:
        raise InvalidInput(f"{f}: format: expected '{PLAN_FORMAT}', got {json.dumps(fmt)}")
    n = desc.n_joints
    cpg = _section(f, plan, "cpg")
    if plan.get("joints") is None and "duration_s" in cpg:
        joints = None  # a schedule without the recorded joints: exported unverified (with a warning)
    else:
        joints = _section(f, plan, "joints")
    t = _vector(f, cpg, "t", "cpg")
    a = _matrix(f, cpg, "amplitude", n, "cpg")
    w = _matrix(f, cpg, "frequency", n, "cpg")
    ph = _matrix(f, cpg, "phase", n - 1, "cpg")
    if not (len(t) == len(a) == len(w) == len(ph)):
        raise InvalidInput(
            f"{f}: cpg: t, amplitude, frequency and phase must have the same number of rows, "
            f"got {len(t)}, {len(a)}, {len(w)}, {len(ph)}"
        )
    if t[0] != 0.0 or np.any(np.diff(t) < 0):
        raise InvalidInput(f"{f}: cpg.t: must start at 0 and never decrease")
    m = plan.get("map")
    map_name = m.get("name") if isinstance(m, dict) and isinstance(m.get("name"), str) else None
    status = plan.get("status") if isinstance(plan.get("status"), str) else None
    schedule = CPGSchedule(t=t, U=np.hstack([a, w, ph]))
    if joints is None:
        d = cpg["duration_s"]
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise InvalidInput(f"{f}: cpg.duration_s: expected a positive number, got {d!r}")
        if d > max_duration_s:
            raise InvalidInput(
                f"{f}: cpg.duration_s: {d:g} s is longer than the {max_duration_s:g} s accepted"
            )
        return PlanGait(f, map_name, status, schedule, desc.joint_names, 1.0, None, None, float(d))
    names = joints.get("names")
    if not isinstance(names, list) or names != desc.joint_names:
        raise InvalidInput(f"{f}: joints.names: expected {desc.joint_names} (the robot file), got {names!r}")
    rate = joints.get("rate_hz")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise InvalidInput(f"{f}: joints.rate_hz: expected a positive number, got {rate!r}")
    jt = _vector(f, joints, "t", "joints")
    jq = _matrix(f, joints, "q", n, "joints")
    if len(jt) != len(jq):
        raise InvalidInput(f"{f}: joints: t has {len(jt)} samples but q has {len(jq)}")
    if jt[0] < 0 or np.any(np.diff(jt) <= 0):
        raise InvalidInput(f"{f}: joints.t: must be >= 0 and increasing")
    if jt[-1] > max_duration_s:
        raise InvalidInput(f"{f}: joints.t: {jt[-1]:g} s is longer than the {max_duration_s:g} s accepted")
    return PlanGait(f, map_name, status, schedule, list(names), float(rate), jt, jq)


@dataclass(frozen=True)
class CPGSamples:
    """CPG output at its own rate: traj (t (T,), q (T, n), qd (T, n), qd[k] with the input of step k, as
    the plant and run_schedule use it) and qd_left (T, n): q' at sample k with the input of step k-1 (the
    left limit; row 0 equals qd[0])."""

    traj: JointTrajectory
    qd_left: np.ndarray


def _cpg_samples(cpg: CPG, schedule: CPGSchedule, duration_s: float) -> CPGSamples:
    traj, X = run_schedule(cpg, schedule, duration_s)
    n, T = cpg.n, len(traj.t)
    U = schedule.step_inputs(max(T - 1, 1), cpg.dt)  # (T-1, 3n-1), input of each step
    qd_left = traj.qd.copy()
    if T > 1:
        Xk = X[1:]
        thd = (Xk @ cpg.Ac.T + U[: T - 1] @ cpg.Bc.T)[:, :n]  # theta' with the previous step's input
        theta, r, rd = Xk[:, :n], Xk[:, n : 2 * n], Xk[:, 2 * n :]
        qd_left[1:] = rd * np.sin(theta) + r * thd * np.cos(theta)  # eq. (8)
    return CPGSamples(traj, qd_left)


def plan_trajectory(plan: PlanGait, cpg: CPG, settings: ExportSettings) -> CPGSamples:
    """Re-run the plan's CPG schedule (the planner's code path) and check it against the recorded joints.

    Returns the samples at the CPG rate, T = round(t_end rate) + 1."""
    rate = 1.0 / cpg.dt
    if plan.joints_t is None or plan.joints_q is None:
        return _cpg_samples(cpg, plan.schedule, float(plan.duration_s))
    if abs(plan.rate_hz - rate) > 1e-9 * rate:
        raise InvalidInput(
            f"{plan.file}: joints.rate_hz: the plan was made at {plan.rate_hz:g} Hz, the CPG runs at {rate:g} Hz "
            "(configs/cpg.yaml rate_hz)"
        )
    k = np.round(plan.joints_t * rate).astype(int)
    if np.any(np.abs(k / rate - plan.joints_t) > 1e-6):
        raise InvalidInput(f"{plan.file}: joints.t: samples are not on the {rate:g} Hz CPG grid")
    samples = _cpg_samples(cpg, plan.schedule, float(k[-1]) / rate)
    q = samples.traj.q
    err = np.abs(q[k] - plan.joints_q)
    i, j = np.unravel_index(int(np.argmax(err)), err.shape)
    if err[i, j] > settings.match_tolerance_rad:
        raise InvalidInput(
            f"{plan.file}: joints.q: the plan's CPG schedule regenerates {plan.joint_names[j]} = "
            f"{q[k[i], j]:.6f} rad at t = {plan.joints_t[i]:.3f} s but the plan recorded "
            f"{plan.joints_q[i, j]:.6f} rad (CPG settings differ from the planner's?)"
        )
    return samples


def preset_trajectory(params, duration_s: float, cpg: CPG) -> CPGSamples:
    """A preset gait (CPGParams) held for ``duration_s`` from the straight body at rest, at the CPG rate:
    the amplitudes ramp in within the rate limits (:meth:`CPGSchedule.ramped_start`), exactly as
    ``cobra simulate --gait`` runs it."""
    return _cpg_samples(cpg, CPGSchedule.ramped_start(params, cpg.settings), duration_s)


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
