"""Kinematic simulation engine: the no-slip motion model (eq. 9, robot/motion.py) integrated along a
joint reference, with the ROM (eqs. 2-7) evaluated on the resulting link positions.

The robot starts in the reference's first shape resting on flat ground, its CoM at start_pose (x, y)
and its CoM frame's heading at start_pose yaw. Obstacles (``world``) are not simulated: the engine
reports, if a world is given, how many samples have a link inside an obstacle (``collisions``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.motion import MotionModel
from cobra_cli.robot.rom import ROMSettings, load_rom_settings
from cobra_cli.sim.result import SimResult


@dataclass(frozen=True)
class SimSettings:
    """``configs/sim.yaml``."""

    chunk_steps: int = 2000
    progress_min_steps: int = 6000
    snapshots: int = 6
    gait_warmup_cycles: int = 3
    max_duration_s: float = 3600.0


def load_sim_settings(path=None) -> SimSettings:
    return load_settings(SimSettings, "sim", path)


def link_collisions(world, P: np.ndarray, radius: float) -> np.ndarray:
    """(T,) number of links whose capsule centre is within ``radius`` of an obstacle."""
    from shapely import points
    from shapely.prepared import prep

    geom = world.obstacle_union
    if geom.is_empty:
        return np.zeros(P.shape[0], int)
    g = prep(geom.buffer(radius))
    pts = points(P[:, 0, :].ravel(), P[:, 1, :].ravel())
    hit = np.array([g.contains(p) for p in pts], bool).reshape(P.shape[0], P.shape[2])
    return hit.sum(axis=1)


def simulate_kinematic(
    desc: RobotDescription,
    joints: JointTrajectory,
    start_pose,
    world=None,
    settings: SimSettings | None = None,
    rom_settings: ROMSettings | None = None,
    model: MotionModel | None = None,
    progress: bool | None = None,
    source: str = "",
) -> SimResult:
    """Integrate the kinematic motion model along ``joints`` (q at its rate) from ``start_pose``
    (CoM x, y, heading). ``progress``: None = a bar on stderr for long runs, False = never."""
    s = settings or load_sim_settings()
    model = model or MotionModel(desc, rom_settings or load_rom_settings())
    q = np.asarray(joints.q, float)
    T = q.shape[0]
    dt = float(joints.t[1] - joints.t[0]) if T > 1 else model.cpg.dt
    pose0 = model.pose_from_com(q[0], start_pose[:2], float(start_pose[2]))
    wall0 = time.perf_counter()
    show = (s.progress_min_steps < T) if progress is None else progress
    if show:
        from cobra_cli.io import stderr_progress

        with stderr_progress() as bar:
            task = bar.add_task("kinematic simulation", total=T - 1)
            run = model.run_joints(q, dt, pose0, t0=float(joints.t[0]), heading0=float(start_pose[2]),
                                   chunk=s.chunk_steps, progress=lambda k, n: bar.update(task, completed=k))
    else:
        run = model.run_joints(q, dt, pose0, t0=float(joints.t[0]), heading0=float(start_pose[2]), chunk=s.chunk_steps)
    wall = time.perf_counter() - wall0
    collisions = link_collisions(world, run.P, desc.radius) if world is not None else None
    duration = float(run.t[-1] - run.t[0]) if T > 1 else 0.0
    return SimResult(
        engine="kinematic",
        t=run.t,
        com=run.rom.P_com,
        heading=run.rom.heading,
        box_half_extents=run.rom.Delta,
        contacts=run.rom.C,
        realtime_factor=duration / max(wall, 1e-9),
        links=run.P,
        box_center=run.rom.box_center,
        joints_q=q,
        collisions=collisions,
        source=source,
        start_pose=(float(start_pose[0]), float(start_pose[1]), float(start_pose[2])),
        metrics={"wall_time_s": wall},
    )
