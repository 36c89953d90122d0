"""Servo trajectory file formats and units.

Units: ``rad`` (rad, rad/s), ``deg`` (degrees, degrees/s) or ``ticks``: servo position units,
``round(center + direction * q * ticks_per_rev / (2 pi) + zero_offset)`` as integers (configs/cobra.yaml;
Dynamixel X series: 4096 per revolution, 2048 at zero), velocities in ticks/s
(``direction * qd * ticks_per_rev / (2 pi)``, not rounded).

Formats:
* ``csv``: header ``t,J1,...,J11``, one row per sample, positions only;
* ``json``: ``{"format": "cobra-gait/1", robot, source, rate_hz, units, joint_names, servo_ids, t,
  positions, velocities, ...metadata}``;
* ``ros2``: a YAML document shaped as trajectory_msgs/msg/JointTrajectory (header, joint_names, points
  with positions, velocities, accelerations, effort, time_from_start {sec, nanosec}).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription

GAIT_FORMAT = "cobra-gait/1"
FORMATS = ("csv", "json", "ros2")
UNITS = ("rad", "deg", "ticks")


@dataclass(frozen=True)
class ServoTrajectory:
    """A trajectory in export units: t (T,) s; positions (T, n) (int64 for ticks, else float);
    velocities (T, n) float in units/s."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    units: str
    joint_names: list[str]
    servo_ids: list[int]
    metadata: dict = field(default_factory=dict)


def to_units(traj: JointTrajectory, desc: RobotDescription, units: str) -> tuple[np.ndarray, np.ndarray]:
    """(positions, velocities) of ``traj`` in ``units`` (module docstring)."""
    if units == "rad":
        return traj.q.copy(), traj.qd.copy()
    if units == "deg":
        return np.degrees(traj.q), np.degrees(traj.qd)
    if units == "ticks":
        scale = desc.servo_direction * desc.ticks_per_rev / (2 * math.pi)
        pos = np.rint(desc.center_ticks + traj.q * scale + desc.servo_zero_offset).astype(np.int64)
        return pos, traj.qd * scale
    raise ValueError(f"unknown units {units!r}")


def from_ticks(pos: np.ndarray, desc: RobotDescription) -> np.ndarray:
    """Inverse of the tick conversion (rad), exact up to the rounding (pi / ticks_per_rev)."""
    scale = desc.servo_direction * desc.ticks_per_rev / (2 * math.pi)
    return (np.asarray(pos, float) - desc.center_ticks - desc.servo_zero_offset) / scale


def _num(v: Any) -> str:
    """Shortest round-trip text of a number; floats always carry a '.' so that YAML 1.1 readers
    (PyYAML) read '1.0e-05' as a float too (they read '1e-05' as a string)."""
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    s = repr(float(v))
    if "e" in s and "." not in s:
        m, e = s.split("e")
        s = f"{m}.0e{e}"
    return s


def _row(values: Iterable[Any]) -> str:
    return ", ".join(_num(v) for v in values)


def to_csv(st: ServoTrajectory) -> str:
    lines = ["t," + ",".join(st.joint_names)]
    for k in range(len(st.t)):
        lines.append(f"{st.t[k]:.6f}," + ",".join(_num(v) for v in st.positions[k]))
    return "\n".join(lines) + "\n"


def to_json(st: ServoTrajectory) -> str:
    """JSON text; the large arrays go one sample per line so the file stays readable."""
    ints = st.positions.dtype.kind == "i"
    head = {
        "format": GAIT_FORMAT,
        **{k: v for k, v in st.metadata.items()},
        "units": st.units,
        "position_units": {"rad": "rad", "deg": "deg", "ticks": "ticks"}[st.units],
        "velocity_units": {"rad": "rad/s", "deg": "deg/s", "ticks": "ticks/s"}[st.units],
        "joint_names": st.joint_names,
        "servo_ids": [int(i) for i in st.servo_ids],
        "n_samples": len(st.t),
    }
    parts = [json.dumps(head, indent=1)[:-2]]  # drop the closing "\n}"
    t_txt = ", ".join(f"{v:.6f}" for v in st.t)
    pos_rows = ",\n  ".join(
        "[" + ", ".join(str(int(v)) if ints else _num(v) for v in r) + "]" for r in st.positions
    )
    vel_rows = ",\n  ".join("[" + _row(r) + "]" for r in st.velocities)
    parts.append(
        f',\n "t": [{t_txt}],\n "positions": [\n  {pos_rows}\n ],\n "velocities": [\n  {vel_rows}\n ]\n}}\n'
    )
    return "".join(parts)


def _time_from_start(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def to_ros2(st: ServoTrajectory) -> str:
    """trajectory_msgs/msg/JointTrajectory as YAML (flow lists, one point per item)."""
    meta = json.dumps({k: v for k, v in st.metadata.items()}, separators=(", ", ": "))
    lines = [
        "# trajectory_msgs/msg/JointTrajectory",
        f"# units: positions in {st.units}, velocities in {st.units}/s"
        + (" (ROS expects rad: export with --units rad for ros2_control)" if st.units != "rad" else ""),
        f"# cobra: {meta}",
        "header:",
        "  stamp: {sec: 0, nanosec: 0}",
        "  frame_id: ''",
        "joint_names: [" + ", ".join(st.joint_names) + "]",
        "points:",
    ]
    for k in range(len(st.t)):
        sec, ns = _time_from_start(float(st.t[k]))
        lines.append(f"  - positions: [{_row(st.positions[k])}]")
        lines.append(f"    velocities: [{_row(st.velocities[k])}]")
        lines.append("    accelerations: []")
        lines.append("    effort: []")
        lines.append(f"    time_from_start: {{sec: {sec}, nanosec: {ns}}}")
    return "\n".join(lines) + "\n"


def render(st: ServoTrajectory, fmt: str) -> str:
    if fmt == "csv":
        return to_csv(st)
    if fmt == "json":
        return to_json(st)
    if fmt == "ros2":
        return to_ros2(st)
    raise ValueError(f"unknown format {fmt!r}")


__all__ = ["FORMATS", "GAIT_FORMAT", "UNITS", "ServoTrajectory", "from_ticks", "render", "to_units"]
