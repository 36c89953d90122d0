"""The robot description (``configs/cobra.yaml``): one file that the reduced-order model, the MuJoCo
model and the servo export all read. A different robot is a different file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from cobra_cli.config import from_mapping, load_settings
from cobra_cli.errors import InvalidInput

Axis = Literal["pitch", "yaw"]


@dataclass(frozen=True)
class LinksSpec:
    count: int
    spacing_m: list[float]
    mass_kg: list[float]
    radius_m: float = 0.035


@dataclass(frozen=True)
class JointsSpec:
    axes: list[Axis]
    lower_rad: float | list[float] = -1.5708
    upper_rad: float | list[float] = 1.5708


@dataclass(frozen=True)
class ServoSpec:
    model: str = "generic"
    velocity_limit_rad_s: float | list[float] = 3.1
    torque_limit_nm: float | list[float] = 10.0
    ticks_per_rev: int = 4096
    center_ticks: int = 2048
    ids: list[int] = field(default_factory=list)
    direction: list[int] = field(default_factory=list)
    zero_offset_ticks: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class _RobotFile:
    name: str
    links: LinksSpec
    joints: JointsSpec
    servo: ServoSpec


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """A serial chain of ``n_links`` point-mass links joined by ``n_joints = n_links - 1`` hinges.

    Arrays (all numpy, read-only by convention):
      spacing (n_joints,)   distance between link origins i and i+1, m (joint i midway)
      mass (n_links,)       kg
      axes (n_joints,)      'pitch' (about the link's y axis) or 'yaw' (about its z axis)
      q_min, q_max (n_joints,), velocity_limit (n_joints,), torque_limit (n_joints,)
      servo_ids, servo_direction, servo_zero_offset (n_joints,) int
    """

    name: str
    spacing: np.ndarray
    mass: np.ndarray
    radius: float
    axes: tuple[Axis, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    velocity_limit: np.ndarray
    torque_limit: np.ndarray
    servo_model: str
    ticks_per_rev: int
    center_ticks: int
    servo_ids: np.ndarray
    servo_direction: np.ndarray
    servo_zero_offset: np.ndarray
    source: str = ""

    @property
    def n_links(self) -> int:
        return int(self.mass.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.spacing.shape[0])

    @property
    def joint_names(self) -> list[str]:
        return [f"J{i + 1}" for i in range(self.n_joints)]

    @property
    def length(self) -> float:
        """Head-to-tail distance between the first and last link origins of the straight body, m."""
        return float(self.spacing.sum())

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    @property
    def pitch_joints(self) -> np.ndarray:
        """Indices (0-based) of the pitch joints."""
        return np.array([i for i, a in enumerate(self.axes) if a == "pitch"], dtype=int)

    @property
    def yaw_joints(self) -> np.ndarray:
        """Indices (0-based) of the yaw joints."""
        return np.array([i for i, a in enumerate(self.axes) if a == "yaw"], dtype=int)


def _per_joint(value: float | list[float], n: int, where: str, dtype: type = float) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim == 0:
        arr = np.full(n, arr, dtype=dtype)
    if arr.shape != (n,):
        raise InvalidInput(f"{where}: expected a scalar or {n} values, got {arr.size}")
    return arr


def description_from_mapping(data: object, source: str = "<robot>") -> RobotDescription:
    """Validate a robot mapping (the YAML structure of ``configs/cobra.yaml``) into a description."""
    raw = from_mapping(_RobotFile, data, source)
    n = raw.links.count
    if n < 2:
        raise InvalidInput(f"{source}: links.count: need at least 2 links, got {n}")
    nj = n - 1
    spacing = _per_joint(raw.links.spacing_m, nj, f"{source}: links.spacing_m")
    mass = _per_joint(raw.links.mass_kg, n, f"{source}: links.mass_kg")
    if np.any(spacing <= 0) or np.any(mass <= 0) or raw.links.radius_m <= 0:
        raise InvalidInput(f"{source}: links: spacing, masses and radius must be > 0")
    if len(raw.joints.axes) != nj:
        raise InvalidInput(f"{source}: joints.axes: expected {nj} axes for {n} links, got {len(raw.joints.axes)}")
    q_min = _per_joint(raw.joints.lower_rad, nj, f"{source}: joints.lower_rad")
    q_max = _per_joint(raw.joints.upper_rad, nj, f"{source}: joints.upper_rad")
    if np.any(q_min >= q_max):
        raise InvalidInput(f"{source}: joints: lower_rad must be below upper_rad")
    s = raw.servo
    ids = _per_joint(s.ids or list(range(1, nj + 1)), nj, f"{source}: servo.ids", int)
    direction = _per_joint(s.direction or [1] * nj, nj, f"{source}: servo.direction", int)
    if not np.all(np.abs(direction) == 1):
        raise InvalidInput(f"{source}: servo.direction: each value must be +1 or -1")
    offset = _per_joint(s.zero_offset_ticks or [0] * nj, nj, f"{source}: servo.zero_offset_ticks", int)
    vel = _per_joint(s.velocity_limit_rad_s, nj, f"{source}: servo.velocity_limit_rad_s")
    torque = _per_joint(s.torque_limit_nm, nj, f"{source}: servo.torque_limit_nm")
    if np.any(vel <= 0) or np.any(torque <= 0) or s.ticks_per_rev <= 0:
        raise InvalidInput(f"{source}: servo: limits and ticks_per_rev must be > 0")
    return RobotDescription(
        name=raw.name,
        spacing=spacing,
        mass=mass,
        radius=float(raw.links.radius_m),
        axes=tuple(raw.joints.axes),
        q_min=q_min,
        q_max=q_max,
        velocity_limit=vel,
        torque_limit=torque,
        servo_model=s.model,
        ticks_per_rev=s.ticks_per_rev,
        center_ticks=s.center_ticks,
        servo_ids=ids,
        servo_direction=direction,
        servo_zero_offset=offset,
        source=source,
    )


def load_description(path: str | Path | None = None) -> RobotDescription:
    """Load ``configs/cobra.yaml`` (or another robot file)."""
    from cobra_cli.config import config_path, read_yaml

    p = Path(path) if path is not None else config_path("cobra")
    return description_from_mapping(read_yaml(p, what="robot file"), str(p))


__all__ = ["RobotDescription", "description_from_mapping", "load_description", "load_settings"]
