"""A plan's joint reference regenerated for a replay on a simulation engine (sim/engines.py).

    joints_from_plan(plan.json, desc, duration=None, *, cpg_settings, world_settings) -> PlanReplay

The replay is scored against the plan's task by planning/outcome.py ``replay_outcome``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription


@dataclass(frozen=True)
class PlanReplay:
    """What replaying a plan needs: joints (JointTrajectory at the CPG rate), start (x, y, yaw) from
    ``map.start``, world (from ``map.file`` when that file exists, else None) and task (goal, tolerance
    and corridor to score the replay by, planfile.PlanTask, or None)."""

    joints: JointTrajectory
    start: tuple[float, float, float]
    world: Any
    task: Any


def joints_from_plan(path, desc: RobotDescription, duration: float | None = None, *, cpg_settings,
                     world_settings) -> PlanReplay:
    """Regenerate a plan's joint reference from its ``cpg`` schedule (the planner's code path), checked
    against the plan's own ``joints`` record (planfile.plan_trajectory), for ``duration`` s if given.
    Bad plans raise InvalidInput. cpg_settings (CPGSettings), world_settings (WorldSettings, the map's
    validation): built by the caller."""
    from pathlib import Path

    from cobra_cli.planning.planfile import plan_trajectory, read_plan_gait
    from cobra_cli.robot.cpg import CPG, run_schedule

    pg = read_plan_gait(path, desc)
    if pg.start is None:
        raise InvalidInput(f"{pg.file}: map.start: expected [x, y, yaw]")
    cpg = CPG(desc.n_joints, cpg_settings)
    if duration is not None:
        if not (0 < duration < float("inf")):
            raise InvalidInput(f"--duration: must be > 0, got {duration:g}")
        joints, _ = run_schedule(cpg, pg.schedule, duration)
    else:
        joints = plan_trajectory(pg, cpg).traj
    world = None
    if pg.map_file is not None:
        p = Path(pg.file)
        mf = Path(pg.map_file)
        mp = mf if mf.is_absolute() else (p.parent / mf if (p.parent / mf).exists() else mf)
        if mp.exists():
            from cobra_cli.world.mapfile import load_map

            world = load_map(mp, settings=world_settings)
    return PlanReplay(joints, pg.start, world, pg.task)
