"""``cobra export-gait``: plan or preset -> CPG joint trajectory -> resample -> limits -> units -> text.

The caller writes the text atomically (cobra_cli.io); nothing here touches the output file, so a
failed export (bad plan, limit violation) leaves no file behind.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from cobra_cli.errors import InvalidInput, LimitViolation, check_duration
from cobra_cli.export.formats import FORMATS, UNITS, ServoTrajectory, render, to_units
from cobra_cli.export.limits import check_limits, clamp
from cobra_cli.export.trajectory import (
    ExportSettings,
    plan_trajectory,
    preset_trajectory,
    read_plan_gait,
    resample,
)
from cobra_cli.robot.cpg import CPG, CPGSettings
from cobra_cli.robot.description import RobotDescription

BAG_FORMAT = "rosbag"


@dataclass(frozen=True)
class ExportResult:
    text: str
    servo: ServoTrajectory
    warnings: list[str] = field(default_factory=list)


def infer_format(out: str | os.PathLike[str]) -> str:
    """Format from the output file's suffix: .csv -> csv, .json -> json, .yaml/.yml -> ros2."""
    suffix = os.path.splitext(str(out))[1].lower()
    fmt = {".csv": "csv", ".json": "json", ".yaml": "ros2", ".yml": "ros2"}.get(suffix)
    if fmt is None:
        raise InvalidInput(
            f"--format: not given and cannot be inferred from '{out}' (use .csv, .json or .yaml, or --format rosbag "
            "for a bag folder)"
        )
    return fmt


def export_gait(
    *,
    plan: str | os.PathLike[str] | None = None,
    gait: str | None = None,
    duration_s: float | None = None,
    fmt: str = "csv",
    rate_hz: float | None = None,
    units: str = "rad",
    clamp_limits: bool = False,
    desc: RobotDescription,
    cpg_settings: CPGSettings,
    settings: ExportSettings,
    gaits: dict | None = None,
) -> ExportResult:
    """Build the export text. Exactly one of ``plan`` (a plan.json) or ``gait`` (a preset name of ``gaits``,
    robot/gaits.py load_gaits, with ``duration_s``) is given; the robot ``desc`` and the settings are built by
    the caller. Raises InvalidInput (exit 2) or LimitViolation (exit 1)."""
    if fmt not in (*FORMATS, BAG_FORMAT):
        raise InvalidInput(f"--format: must be one of {', '.join((*FORMATS, BAG_FORMAT))}, got '{fmt}'")
    if units not in UNITS:
        raise InvalidInput(f"--units: must be one of {', '.join(UNITS)}, got '{units}'")
    if (plan is None) == (gait is None):
        raise InvalidInput("give either a PLAN.json or --gait NAME (with --duration), not both or neither")
    cpg = CPG(desc.n_joints, cpg_settings)
    cpg_rate = 1.0 / cpg.dt
    rate = cpg_rate if rate_hz is None else float(rate_hz)
    if not (math.isfinite(rate) and settings.min_rate_hz <= rate <= settings.max_rate_hz):
        raise InvalidInput(
            f"--rate: must be between {settings.min_rate_hz:g} and {settings.max_rate_hz:g} Hz, got {rate:g}"
        )
    warnings: list[str] = []
    if plan is not None:
        if duration_s is not None:
            raise InvalidInput("--duration: only with --gait (a plan's duration is its own)")
        pg = read_plan_gait(plan, desc, settings.max_duration_s)
        samples = plan_trajectory(pg, cpg, settings.match_tolerance_rad)
        source = {"kind": "plan", "file": str(plan), "map": pg.map_name, "plan_status": pg.status}
        if pg.joints_t is None:
            warnings.append(
                f"{plan}: no joints record: exported from the CPG schedule for cpg.duration_s = "
                f"{pg.duration_s:g} s without checking it against the simulation"
            )
        if pg.status not in (None, "reached"):
            warnings.append(f"plan status is '{pg.status}': the gait did not reach the goal in planning")
    else:
        if duration_s is None:
            raise InvalidInput("--duration: required with --gait")
        check_duration(duration_s, settings.max_duration_s)
        from cobra_cli.robot.gaits import get_gait

        if gaits is None:
            raise ValueError("export_gait: a --gait export needs the gait presets (gaits)")
        g = get_gait(gait, gaits)
        samples = preset_trajectory(g.params, duration_s, cpg)
        source = {"kind": "preset", "gait": g.name, "description": g.description, "duration_s": duration_s}
    traj = samples.traj
    if abs(rate - cpg_rate) <= 1e-9 * cpg_rate:
        resampling = f"none: the CPG's own {cpg_rate:g} Hz samples (q and q' of eq. 8)"
    else:
        traj = resample(samples, rate)
        resampling = (
            f"cubic Hermite through the {cpg_rate:g} Hz CPG samples' exact q and q' (eq. 8); "
            "q' on each CPG step with that step's input; velocities are the interpolant's derivative"
        )
    clamping = None
    if clamp_limits:
        traj, violations = clamp(traj, desc)
        if violations:
            clamping = [
                {
                    "joint": v.joint,
                    "kind": v.kind,
                    "t": v.t,
                    "value": v.value,
                    "limit": v.limit,
                    "samples": v.samples,
                }
                for v in violations
            ]
            warnings.append(
                f"clamped {len(violations)} joint limit violation(s): "
                + "; ".join(v.message() for v in violations[:3])
                + (" ..." if len(violations) > 3 else "")
            )
    else:
        check_limits(traj, desc)
    pos, vel = to_units(traj, desc, units)
    if units == "ticks":
        lo, hi = 0, desc.ticks_per_rev - 1
        bad = (pos < lo) | (pos > hi)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            msg = (
                f"{desc.joint_names[j]} at t = {traj.t[k]:.3f} s: position {int(pos[k, j])} ticks is outside the "
                f"servo range {lo}..{hi} (check servo.zero_offset_ticks)"
            )
            if not clamp_limits:
                raise LimitViolation(msg)
            pos = np.clip(pos, lo, hi)
            warnings.append("clamped to the servo range: " + msg)
            clamping = (clamping or []) + [
                {"joint": desc.joint_names[j], "kind": "ticks", "samples": int(bad.sum())}
            ]
    metadata = {
        "robot": desc.name,
        "source": source,
        "rate_hz": rate,
        "cpg": {"rate_hz": cpg_rate, "mu": cpg_settings.mu, "gamma": cpg_settings.gamma},
        "resampling": resampling,
        "duration_s": float(traj.t[-1]),
        "limits": {
            "lower_rad": desc.q_min.tolist(),
            "upper_rad": desc.q_max.tolist(),
            "velocity_rad_s": desc.velocity_limit.tolist(),
        },
        "clamped": clamping is not None,
        "clamping": clamping or [],
    }
    if units == "ticks":
        metadata["ticks"] = {
            "ticks_per_rev": desc.ticks_per_rev,
            "center_ticks": desc.center_ticks,
            "direction": desc.servo_direction.tolist(),
            "zero_offset_ticks": desc.servo_zero_offset.tolist(),
        }
    st = ServoTrajectory(
        t=traj.t,
        positions=pos,
        velocities=vel,
        units=units,
        joint_names=desc.joint_names,
        servo_ids=desc.servo_ids.tolist(),
        metadata=metadata,
    )
    return ExportResult(text="" if fmt == BAG_FORMAT else render(st, fmt), servo=st, warnings=warnings)


@dataclass(frozen=True)
class BagResult:
    export: ExportResult
    path: os.PathLike[str]
    counts: dict[str, int]  # messages per topic
    storage: str
    warnings: list[str] = field(default_factory=list)


def export_rosbag(
    out: str | os.PathLike[str],
    *,
    plan: str | os.PathLike[str] | None = None,
    gait: str | None = None,
    duration_s: float | None = None,
    rate_hz: float | None = None,
    units: str = "rad",
    clamp_limits: bool = False,
    storage: str | None = None,
    start_stamp_s: float | None = None,
    desc: RobotDescription,
    cpg_settings: CPGSettings,
    settings: ExportSettings,
    mujoco_settings,
    world_settings,
    gaits: dict | None = None,
) -> BagResult:
    """``--format rosbag``: the same trajectory as the text formats (limits, --clamp, --rate), written
    with the plan's scene and the URDF as a rosbag2 folder (:mod:`cobra_cli.export.rosbag`). The output
    is checked first (a new or empty folder); nothing is left behind on failure. mujoco_settings
    (MujocoSettings: the URDF's links, the walls' height) and world_settings (WorldSettings: the plan's map)
    as the other settings are built by the caller."""
    from dataclasses import replace

    from cobra_cli.export import rosbag
    from cobra_cli.sim.urdf import urdf_xml

    s = settings.rosbag
    if start_stamp_s is not None:
        if not (math.isfinite(start_stamp_s) and 0.0 <= start_stamp_s < 2**31):
            raise InvalidInput(f"--start-stamp: must be >= 0 s (and below 2^31), got {start_stamp_s:g}")
        s = replace(s, start_stamp_s=float(start_stamp_s))
    storage = storage or s.storage
    if storage not in rosbag.BAG_STORAGES:
        raise InvalidInput(f"--storage: must be one of {', '.join(rosbag.BAG_STORAGES)}, got '{storage}'")
    if units != "rad":
        raise InvalidInput(f"--units: the rosbag holds ROS units (rad), got '{units}'")
    rosbag.check_bag_output(out)
    res = export_gait(plan=plan, gait=gait, duration_s=duration_s, fmt=BAG_FORMAT, rate_hz=rate_hz, units="rad",
                      clamp_limits=clamp_limits, desc=desc, cpg_settings=cpg_settings, settings=settings,
                      gaits=gaits)
    scene = (rosbag.read_plan_scene(plan, world_settings, mujoco_settings.walls.height_m)
             if plan is not None else None)
    ts = rosbag.typestore(s.distro)
    urdf = urdf_xml(desc, mujoco_settings, settings.ros2_control.hardware_plugin)
    channels = rosbag.joint_channels(ts, res.servo, urdf, s)
    if scene is not None:
        channels += rosbag.plan_channels(ts, scene, s)
    path = rosbag.write_bag(out, channels, ts, s, storage, metadata=res.servo.metadata)
    return BagResult(res, path, {c.topic: len(c.messages) for c in channels}, storage,
                     res.warnings + (scene.warnings if scene is not None else []))


__all__ = ["BAG_FORMAT", "BagResult", "ExportResult", "export_gait", "export_rosbag", "infer_format"]
