"""The lattice planner as a pipeline stage (``cobra plan --planner lattice``): map -> body-aware path record,
and the corridor grown around its footprints.

:func:`lattice_path_record` returns a PlanRecord of status "path" whose nominal path is the CoM at each
primitive boundary, with ``nominal_heading`` and ``nominal_gait`` per waypoint and a ``lattice`` section
(primitives, durations, times, footprints as vertex lists, predicted time, search effort); or status
"no_path" with a message that says whether a CoM path exists (A*), so that a map where only the CoM
fits is refused quickly.

:func:`lattice_corridor_record` grows the corridor (planning/corridor.py, Liu et al.) along the CoM path
(consecutive equal waypoints, the gait changes in place, merged) and then makes sure every planned
footprint lies inside at least one polygon: a footprint that no polygon covers gets one more polygon, its
convex hull, when that hull is clear of the obstacles and inside the bounds (it is inserted after the
polygons of the path segment the footprint starts on). Footprints whose hull is not clear stay uncovered
and are listed in the ``lattice_corridor`` section.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import shapely
from shapely.geometry import Polygon

from cobra_cli.planning.com_path import com_corridor, find_path
from cobra_cli.planning.lattice.primitives import PrimitiveTable
from cobra_cli.planning.lattice.search import LatticePlan, search_lattice
from cobra_cli.planning.lattice.settings import LatticeSettings
from cobra_cli.planning.planfile import PlanRecord, map_section
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.model import World


def plan_section(plan: LatticePlan, engine: str) -> dict:
    """The plan.json ``lattice`` section of a plan (JSON-ready)."""
    from cobra_cli.io import to_jsonable

    return to_jsonable({
        "engine": engine,
        "poses": plan.poses,
        "gaits": list(plan.gaits),
        "primitives": list(plan.primitives),
        "kinds": list(plan.kinds),
        "durations": plan.durations,
        "t": plan.t,
        "footprints": [np.asarray(fp.exterior.coords)[:-1] for fp in plan.footprints],
        "predicted_time_s": plan.predicted_time_s,
        "expansions": plan.expansions,
        "search_s": plan.search_s,
        # the CPG parameters of the gaits used (a reduced-amplitude gait such as turn-left@0.5 is no preset)
        "gait_params": {g: {"amplitude": c.amplitude, "frequency": c.frequency, "phase": c.phase}
                        for g, c in zip(plan.gaits, plan.params, strict=True)},
    })


def lattice_path_record(world: World, settings: PlanningSettings, lattice: LatticeSettings, table: PrimitiveTable,
                        engine: str = "model", table_s: float = 0.0) -> PlanRecord:
    """Record of status "path" (module docstring) or "no_path" with the reason; ``table``: the primitive
    table (table.py load_primitive_table) measured on ``engine``, which the caller took ``table_s`` to build
    (counted in the timings' path_s)."""
    t_table = table_s
    t0 = time.perf_counter() - t_table
    out = search_lattice(world, table, lattice)
    timings = {"lattice_table_s": t_table, "lattice_search_s": out.search_s}
    if out.plan is None:
        t1 = time.perf_counter()
        com = find_path(world, settings, "astar")
        timings["com_path_s"] = time.perf_counter() - t1
        timings["path_s"] = time.perf_counter() - t0
        if com is not None and "budget" in out.reason:
            msg = f"the lattice search found no path for the body's footprint within its budget, though a CoM path " \
                  f"exists ({out.reason})"
        elif com is not None:
            msg = f"no collision-free path for the body's footprint, though a CoM path exists ({out.reason})"
        else:
            msg = f"no collision-free path exists from the start to the goal, not even for the CoM ({out.reason})"
        return PlanRecord("no_path", map_section(world), None, None, timings, planner="lattice", message=msg,
                          sections={"lattice": {"engine": engine, "reason": out.reason, "expansions": out.expansions,
                                                "search_s": out.search_s, "com_path_exists": com is not None}})
    p = out.plan
    timings["path_s"] = time.perf_counter() - t0
    return PlanRecord("path", map_section(world), p.poses[:, :2].copy(), None, timings, planner="lattice",
                      sections={"lattice": plan_section(p, engine)}, nominal_heading=p.poses[:, 2].copy(),
                      nominal_gait=(*p.gaits, None))


def _dedupe(path: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > tol])
    out = path[keep]
    return out if len(out) >= 2 else np.vstack([path[0], path[-1] + [tol * 10, 0.0]])


def contain_footprints(corridor, footprints, world: World):
    """(corridor with hull polygons added, report) for the footprints (shapely Polygons), module docstring."""
    from cobra_cli.planning.corridor import Corridor, polygon_from_vertices

    polys = list(corridor.polygons)
    shapes = [shapely.buffer(p.shape, 1e-7) for p in polys]
    obst = world.obstacle_union if world.obstacles else None
    x0, y0, x1, y1 = world.bounds
    box = shapely.box(x0, y0, x1, y1)
    path = np.asarray(corridor.path)
    added, uncovered = [], []
    for k, fp in enumerate(footprints):
        if any(s.covers(fp) for s in shapes):
            continue
        hull = fp.convex_hull
        if (obst is None or not hull.intersects(obst)) and box.covers(hull):
            c = np.asarray(fp.exterior.coords[0]) if fp.is_empty else np.asarray(fp.centroid.coords[0])
            seg = int(np.argmin([shapely.distance(shapely.LineString(path[i : i + 2]), shapely.Point(c))
                                 for i in range(len(path) - 1)]))
            new = polygon_from_vertices(np.asarray(hull.exterior.coords)[:-1], seg)
            at = max((i + 1 for i, p in enumerate(polys) if p.segment_index <= seg), default=0)
            polys.insert(at, new)
            shapes.insert(at, shapely.buffer(new.shape, 1e-7))
            added.append(k)
        else:
            uncovered.append(k)
    report = {"footprints": len(footprints), "hull_polygons_added": added, "uncovered": uncovered}
    return Corridor(tuple(polys), corridor.path, corridor.prescribed), report


def lattice_corridor_record(world: World, record: PlanRecord, settings: PlanningSettings) -> PlanRecord:
    """Add the corridor to a lattice record of status "path" (others are returned unchanged)."""
    if record.status != "path":
        return record
    t0 = time.perf_counter()
    flat = replace(record, nominal_path=_dedupe(np.asarray(record.nominal_path)), nominal_heading=None,
                   nominal_gait=None, planner=None, sections={})
    cor_rec = com_corridor(world, flat, settings)
    fps = [Polygon(v) for v in record.sections["lattice"]["footprints"]]
    cor, report = contain_footprints(cor_rec.corridor_object(), fps, world)
    return replace(record, status="corridor", map=cor_rec.map, corridor=cor.polygons,
                   timings={**cor_rec.timings, **record.timings, "corridor_s": time.perf_counter() - t0},
                   sections={**record.sections, "lattice_corridor": report})
