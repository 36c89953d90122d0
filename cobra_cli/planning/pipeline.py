"""The first pipeline stages behind ``cobra plan``: map -> nominal CoM path -> safety corridor.

:func:`plan_path` and :func:`plan_corridor` each return a :class:`~cobra_cli.planning.planfile.PlanRecord`
(status "path" / "corridor" / "no_path"); the gait stage (control/stage.py) takes the record from there.
A map with a prescribed ``corridor`` skips both searches (see :func:`corridor.prescribed_corridor`).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from cobra_cli.planning.com_path import com_corridor, find_path
from cobra_cli.planning.corridor import prescribed_corridor
from cobra_cli.planning.planfile import PlanRecord, map_section
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.model import World

log = logging.getLogger("cobra.planning")

NO_PATH_MESSAGE = "no collision-free path exists from the start to the goal"


def plan_path(
    world: World,
    settings: PlanningSettings,
    planner: str = "astar",
    seed: int | None = None,
    time_limit: float | None = None,
    lattice=None,
    table=None,
    engine: str = "model",
    table_s: float = 0.0,
) -> PlanRecord:
    """Record with status "path" (nominal_path set) or "no_path"; a prescribed corridor gives its chain.
    planner "lattice": the body-aware lattice of gait primitives (planning/lattice/stage.py) with its
    ``lattice`` settings (LatticeSettings) and primitive ``table`` (planning/lattice/table.py
    load_primitive_table, measured on ``engine`` in ``table_s``), both required."""
    t0 = time.perf_counter()
    if world.corridor is not None:
        cor = prescribed_corridor(world.corridor, np.asarray(world.start[:2]), np.asarray(world.goal), world.file)
        return PlanRecord(
            "corridor",
            map_section(world),
            cor.path,
            cor.polygons,
            {"path_s": time.perf_counter() - t0, "corridor_s": 0.0},
            planner="prescribed",
        )
    if planner == "lattice":
        from cobra_cli.planning.lattice.stage import lattice_path_record

        if lattice is None or table is None:
            raise ValueError("plan_path: planner 'lattice' needs its lattice settings and primitive table")
        return lattice_path_record(world, settings, lattice, table, engine, table_s)
    path = find_path(world, settings, planner, seed, time_limit)
    dt = time.perf_counter() - t0
    if path is None:
        return PlanRecord("no_path", map_section(world), None, None, {"path_s": dt}, planner=planner, message=NO_PATH_MESSAGE)
    return PlanRecord("path", map_section(world), path, None, {"path_s": dt}, planner=planner)


def plan_corridor(world: World, record: PlanRecord, settings: PlanningSettings) -> PlanRecord:
    """Add the safety corridor to a record of status "path" (others are returned unchanged)."""
    if record.status != "path":
        return record
    if record.planner == "lattice" and "lattice" in record.sections:
        from cobra_cli.planning.lattice.stage import lattice_corridor_record

        return lattice_corridor_record(world, record, settings)
    return com_corridor(world, record, settings)
