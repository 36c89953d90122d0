"""Safety limits of an exported trajectory: every sample within the joint's position limits and the
servo's velocity limit (configs/cobra.yaml). A violation is an error naming the joint, the time, the
value and the limit; with clamping, the trajectory is made to respect them instead and a record of what
changed is returned."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobra_cli.errors import LimitViolation
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription


@dataclass(frozen=True)
class Violation:
    """The worst violation of one kind on one joint."""

    joint: str
    kind: str  # "position" | "velocity"
    t: float
    value: float
    limit: float
    samples: int  # how many samples violate this limit on this joint

    def message(self) -> str:
        unit = "rad" if self.kind == "position" else "rad/s"
        side = "velocity" if self.kind == "velocity" else ("upper" if self.value > self.limit else "lower")
        return (
            f"{self.joint} at t = {self.t:.3f} s: {self.kind} {self.value:.4f} {unit} exceeds the {side} limit "
            f"{self.limit:.4f} {unit} ({self.samples} sample{'s' if self.samples != 1 else ''} out of limits)"
        )


def find_violations(traj: JointTrajectory, desc: RobotDescription, tol: float = 1e-12) -> list[Violation]:
    """All joints' worst position and velocity violations, in joint order (empty if within limits)."""
    out = []
    q, qd = traj.q, traj.qd
    vlim = desc.velocity_limit
    for j, name in enumerate(desc.joint_names):
        over = q[:, j] - desc.q_max[j]
        under = desc.q_min[j] - q[:, j]
        excess = np.maximum(over, under)
        bad = excess > tol
        if bad.any():
            i = int(np.argmax(excess))
            limit = desc.q_max[j] if over[i] >= under[i] else desc.q_min[j]
            out.append(
                Violation(name, "position", float(traj.t[i]), float(q[i, j]), float(limit), int(bad.sum()))
            )
        vex = np.abs(qd[:, j]) - vlim[j]
        vbad = vex > tol
        if vbad.any():
            i = int(np.argmax(vex))
            out.append(
                Violation(
                    name, "velocity", float(traj.t[i]), float(qd[i, j]), float(vlim[j]), int(vbad.sum())
                )
            )
    return out


def check_limits(traj: JointTrajectory, desc: RobotDescription) -> None:
    """Raise LimitViolation (exit 1) for the earliest violation; the message counts the others."""
    v = find_violations(traj, desc)
    if v:
        first = min(v, key=lambda x: x.t)
        more = (
            f"; {len(v) - 1} more joint limit(s) violated (use --clamp to clamp)"
            if len(v) > 1
            else " (use --clamp to clamp)"
        )
        raise LimitViolation(first.message() + more)


def clamp(traj: JointTrajectory, desc: RobotDescription) -> tuple[JointTrajectory, list[Violation]]:
    """Make ``traj`` respect the limits, as a position-controlled servo with a velocity limit would:
    the target is clipped to the position limits and then followed at no more than the velocity limit
    (q_k = q_{k-1} + clip(target_k - q_{k-1}, +-v_max dt)); velocities are clipped to +-v_max and set to 0
    where the position sits clamped at a limit. Returns (clamped trajectory, what was violated)."""
    violations = find_violations(traj, desc)
    if not violations:
        return traj, []
    t, q, qd = traj.t, traj.q.copy(), traj.qd.copy()
    lo, hi, vlim = desc.q_min, desc.q_max, desc.velocity_limit
    target = np.clip(q, lo, hi)
    at_limit = target != q
    qd[at_limit] = 0.0
    qd = np.clip(qd, -vlim, vlim)
    out = target.copy()
    dts = np.diff(t)
    for k in range(1, len(t)):
        step = np.clip(target[k] - out[k - 1], -vlim * dts[k - 1], vlim * dts[k - 1])
        out[k] = out[k - 1] + step
    lagging = np.abs(out - target) > 1e-12
    # where the servo lags its target it moves at the velocity limit toward it
    qd = np.where(lagging, np.sign(target - out) * vlim, qd)
    return JointTrajectory(t=t, q=out, qd=qd), violations


__all__ = ["Violation", "check_limits", "clamp", "find_violations"]
