"""Lattice planner benchmark: search time per map on the bundled maps and a few generated ones, beside the
A* CoM path on the same maps."""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import numpy as np

from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.planning.lattice.settings import load_lattice_settings
from cobra_cli.planning.pipeline import find_path
from cobra_cli.planning.settings import load_planning_settings
from cobra_cli.world.generate import generate_map, load_generate_settings
from cobra_cli.world.mapfile import load_map, load_world_settings

TITLE = "lattice planner (body-aware, gait primitives)"
NOTES = """\
map/*: one lattice search per map (cobra_cli.planning.lattice.search_lattice with configs/lattice.yaml),
  timed from the call to its return: the collision checker and the cost-to-go field for the map are built
  inside it and included; the primitive table (cached on disk) is loaded once before and not timed.
  found / reason: the plan or why none; expansions; predicted_s: the plan's predicted traverse time;
  astar_s: the A* CoM path (find_path, configs/planning.yaml) on the same map, timed the same way.
  Maps: the bundled maps and generated ones (cobra generate-map, moderate, seeds 0-2 of clutter,
  corridor, room-turn, gap).
collision/*: one node's successors checked at 200 random poses (the 12 primitives that may follow
  sidewind-left), per checker, on scattered and corridor_room_turn: build_s (per map, once) and per_node_ms
  (median of the calls); agree = the fraction of footprints with the exact (shapely) answer; sdf is
  conservative (never free where the exact check collides), so its disagreements are false collisions.
summary: median and p95 of the search times over all maps; target median <= 0.5 s, p95 <= 2 s.
"""

ROOT = Path(__file__).resolve().parents[1]
QUICK = os.environ.get("BENCH_QUICK") == "1"


def default_table(ls):
    """The primitive table of configs/ (cobra.yaml, gaits.yaml, cpg.yaml, rom.yaml) for the lattice settings
    ``ls``, built from settings loaded here (as `cobra plan` does at its edge)."""
    from cobra_cli.planning.lattice.table import load_primitive_table
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.rom import load_rom_settings

    desc = load_description()
    return load_primitive_table(desc, load_gaits(desc=desc), load_cpg_settings(), load_rom_settings(), ls)


def _maps():
    out = [(p.stem, load_map(p, settings=load_world_settings())) for p in sorted((ROOT / "maps").glob("*.yaml"))]
    seeds = (0,) if QUICK else (0, 1, 2)
    for kind in ("clutter", "corridor", "room-turn", "gap"):
        for s in seeds:
            gm = generate_map(kind, s, settings=load_generate_settings(), world_settings=load_world_settings())
            out.append((gm.name, gm.world))
    return out[:3] if QUICK else out


def _collision_rows(table, ls) -> dict:
    import dataclasses

    from cobra_cli.planning.lattice.collision import make_checker

    out = {}
    prims = list(table.successors("sidewind-left"))
    fps = [p.footprint for p in table.primitives]
    for mname in ("scattered", "corridor_room_turn"):
        world = load_map(ROOT / f"maps/{mname}.yaml", settings=load_world_settings())
        rng = np.random.default_rng(0)
        x0, y0, x1, y1 = world.bounds
        poses = np.column_stack([rng.uniform(x0, x1, 200), rng.uniform(y0, y1, 200), rng.uniform(-np.pi, np.pi, 200)])
        ref = None
        for kind in ("shapely", "hybrid", "sdf"):
            t0 = time.perf_counter()
            ch = make_checker(world, fps, dataclasses.replace(ls, collision=kind), table.covers)
            build = time.perf_counter() - t0
            ts, res = [], []
            for p in poses[: 50 if QUICK else 200]:
                t0 = time.perf_counter()
                res.append(ch.free(prims, p))
                ts.append(time.perf_counter() - t0)
            res = np.array(res)
            ref = res if ref is None else ref
            out[f"collision/{mname}/{kind}"] = {"build_s": round(build, 4), "per_node_ms": round(1e3 * statistics.median(ts), 3),
                                                "agree": round(float(np.mean(res == ref)), 4),
                                                "free_frac": round(float(res.mean()), 3)}
    return out


def run() -> dict:
    ls, ps = load_lattice_settings(), load_planning_settings()
    table = default_table(ls)
    res: dict = {}
    times = []
    for name, world in _maps():
        out = search_lattice(world, table, ls)
        t0 = time.perf_counter()
        com = find_path(world, ps, "astar")
        t_astar = time.perf_counter() - t0
        times.append(out.search_s)
        res[f"map/{name}"] = {
            "search_s": round(out.search_s, 3),
            "expansions": out.expansions,
            "found": out.plan is not None,
            "predicted_s": round(out.plan.predicted_time_s, 1) if out.plan is not None else None,
            "primitives": len(out.plan.gaits) if out.plan is not None else None,
            "astar_s": round(t_astar, 3),
            "com_path": com is not None,
            "reason": out.reason or "",
        }
    med, p95 = statistics.median(times), float(np.percentile(times, 95))
    found = sum(r["found"] for r in res.values())
    res.update(_collision_rows(table, ls))
    res["summary/search"] = {"maps": len(times), "found": found, "median_s": round(med, 3), "p95_s": round(p95, 3),
                             "target": "median <= 0.5, p95 <= 2", "met": bool(med <= 0.5 and p95 <= 2.0)}
    return res
