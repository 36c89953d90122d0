"""A plan replayed on an engine, scored the way the closed loop scores itself (`cobra simulate PLAN.json`
reports the plan's metrics from that engine; `cobra batch --engine` reads them from sim.json).

    replay_outcome(result: SimResult, task: PlanTask, radius) -> dict

reached: the final CoM within the goal tolerance; final_distance_m: the final CoM's distance to the goal;
traverse_time_s: when the CoM first came within the tolerance (None: never); corridor_violation_max_m: how
far the robot's box (eq. 6 plus the link radius, robot.rom.body_box_corners) ever left the union of the
plan's corridor polygons (planning.containment.box_violation; None when the plan has no corridor).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cobra_cli.planning.planfile import PlanTask
from cobra_cli.sim.result import SimResult


def replay_outcome(result: SimResult, task: PlanTask, radius: float) -> dict[str, Any]:
    """The outcome of ``result`` (a replay of the plan whose task is ``task``) for a robot of link
    ``radius`` (m)."""
    from cobra_cli.planning.containment import box_violation
    from cobra_cli.robot.rom import body_box_corners

    com = np.asarray(result.com, float)[:, :2]
    d = np.linalg.norm(com - task.goal, axis=1)
    hit = np.flatnonzero(d <= task.goal_tolerance)
    viol = None
    if task.corridor:
        centre = None if result.box_center is None else np.asarray(result.box_center, float)[:, :2]
        corners = body_box_corners(com, result.heading, result.box_half_extents, centre, radius)
        viol = box_violation(corners, task.corridor)
    return {
        "reached": bool(d[-1] <= task.goal_tolerance),
        "final_distance_m": float(d[-1]),
        "traverse_time_s": float(result.t[hit[0]] - result.t[0]) if hit.size else None,
        "corridor_violation_max_m": viol,
        "goal": task.goal.tolist(),
        "goal_tolerance": task.goal_tolerance,
    }
