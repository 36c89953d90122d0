"""The CoM planners' stages: a nominal CoM path by A* or OMPL (:func:`find_path`) and the safety
corridor around it (:func:`com_corridor`, ellipse decomposition plus the goal polygon). planning/pipeline.py
dispatches to these or to the lattice planner (planning/lattice/stage.py, which uses them too).
"""

from __future__ import annotations

import time

import numpy as np

from cobra_cli.planning.astar import plan_astar
from cobra_cli.planning.corridor import decompose, start_body_segment
from cobra_cli.planning.geometry import FreeSpace, ObstacleSet
from cobra_cli.planning.goal_pose import add_goal_polygon, goal_room
from cobra_cli.planning.planfile import PlanRecord
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.model import World


def find_path(
    world: World,
    settings: PlanningSettings,
    planner: str = "astar",
    seed: int | None = None,
    time_limit: float | None = None,
    obstacles: ObstacleSet | None = None,
) -> np.ndarray | None:
    """Nominal CoM path (M, 2) from world.start[:2] to world.goal, or None when there is none."""
    free = FreeSpace.from_world(world, settings.clearance_m, obstacles)
    if planner == "astar":
        return plan_astar(
            free,
            world.start[:2],
            world.goal,
            settings.grid_resolution_m,
            settings.astar_coarse_factor,
            settings.astar_band_cells,
            settings.shortcut_passes,
            settings.max_grid_cells,
            preferred_clearance=settings.astar_preferred_clearance_m,
            clearance_weight=settings.astar_clearance_weight,
        )
    from cobra_cli.planning.ompl_planners import plan_ompl

    return plan_ompl(
        free,
        world.start[:2],
        world.goal,
        planner,
        settings.ompl_time_limit_s if time_limit is None else time_limit,
        seed,
        settings.ompl_check_resolution,
        settings.ompl_cost_threshold_factor,
        settings.ompl_max_iterations,
        settings.shortcut_passes,
    )


def com_corridor(world: World, record: PlanRecord, settings: PlanningSettings) -> PlanRecord:
    """Add the safety corridor around the nominal CoM path of a record of status "path"."""
    from cobra_cli.world.mapfile import body_extent

    t0 = time.perf_counter()
    ext = body_extent()
    body = start_body_segment(world.start, ext.front, ext.back)
    obs = ObstacleSet.from_world(world)
    cor = decompose(record.nominal_path, obs, world.bounds, settings, body)
    # how much room the straight body has at the goal (cobra check-map's "body room"; batch results.csv)
    room = goal_room(world, obs, settings, ext.front, ext.back)
    cor = add_goal_polygon(cor, np.asarray(world.goal[:2]), obs, world.bounds, settings, ext.front, ext.back,
                           world.goal_heading, room)
    dt = time.perf_counter() - t0
    return PlanRecord(
        "corridor",
        {**record.map, "goal_body_room_m": room[0]},
        cor.path,
        cor.polygons,
        {**record.timings, "corridor_s": dt},
        sections=record.sections,
        planner=record.planner,
    )
