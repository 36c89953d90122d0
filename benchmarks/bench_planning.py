"""Planning benchmarks (issue 2): safety corridor vs pydecomp, A* vs OMPL planners, A* vs pyastar2d."""

from __future__ import annotations

import math
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from shapely.geometry import Point, Polygon

from cobra_cli.planning.astar import band_astar, grid_astar, plan_astar
from cobra_cli.planning.corridor import clip_convex, decompose, split_path
from cobra_cli.planning.geometry import FreeSpace, ObstacleSet, path_length
from cobra_cli.planning.pipeline import find_path
from cobra_cli.planning.settings import load_planning_settings
from cobra_cli.world.mapfile import load_map, load_world_settings

TITLE = "planning (issue 2)"
NOTES = """\
corridor/*: same split path and local box (corridor_box_margin_m along and across) for both. Timed: one
  decomposition call each; ours = cobra_cli.planning.corridor.decompose on the exact pieces (built once,
  not timed; start-body handling off), pydecomp = convex_decomposition_2D on obstacle boundaries and map
  bounds sampled every 1 cm (sampling not timed). time_ratio = ours/pydecomp (target <= 3), ours with the
  tangent stage in C (corridor_kernel.c, the default); ours_numpy / time_ratio_numpy: the numpy fallback
  (corridor_native: false), the same polygons, timed in the same interleaved run; area_ratio =
  ours/pydecomp total polygon area; intrusions = polygons whose intersection with the true obstacles
  exceeds 1e-9 m^2 (target 0 for ours).
path/*: wall time of the whole path stage (grid or sampling + shortcut) per planner on each bundled map;
  where straight_line_free is True every planner returns the straight segment without searching.
  OMPL runs in this process after the first are not seeded (OMPL's RNG takes a seed only once).
astar_vs_pyastar2d/exact (the headline): 10 m x 10 m at 2 cm (500 x 500), 40 random discs, corner to corner;
  both get the same occupancy grid, start and goal, and both run optimal A* over the whole grid with
  the heuristic that is the exact free-grid distance of their own move costs (consistent, the tightest
  of its kind): pyastar2d's diagonal moves cost 1, its heuristic is the Chebyshev distance; ours cost
  sqrt(2), the octile distance (pyastar2d cannot weight a diagonal move, and ours always uses octile
  costs), so its path is longer in metres (cost_m = true lengths). Timed: the search call only (our
  graph build + search included, rasterisation excluded), the calls interleaved, median of the repeats.
  astar_vs_pyastar2d/two-level: the same with our default search (astar_coarse_factor: a coarse A*,
  then A* within a band around its path; optimal only within the band), timed in the same run.
  target: ours/pyastar2d <= 3.
"""

ROOT = Path(__file__).resolve().parents[1]
MAPS = sorted((ROOT / "maps").glob("*.yaml"))
QUICK = os.environ.get("BENCH_QUICK") == "1"


def _median_time(fn, repeats: int) -> tuple[float, object]:  # noqa: ANN001
    ts = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def _interleaved(fns: list, repeats: int) -> list[tuple[float, object]]:
    """Median time and last result of each function, calls interleaved so that load changes on a
    shared machine hit all of them alike."""
    ts: list[list[float]] = [[] for _ in fns]
    outs: list[object] = [None] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            outs[i] = fn()
            ts[i].append(time.perf_counter() - t0)
    return [(statistics.median(t), o) for t, o in zip(ts, outs, strict=True)]


def sample_points(world, step: float = 0.01) -> np.ndarray:  # noqa: ANN001
    """Obstacle boundaries and the map bounds as points every ``step`` m (pydecomp's input), (N, 2)."""
    pts = []

    def ring(coords: np.ndarray) -> None:
        for a, b in zip(coords[:-1], coords[1:], strict=True):
            n = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
            t = np.arange(n)[:, None] / n
            pts.append(a + t * (b - a))

    for o in world.obstacles:
        if o.kind == "circle":
            (cx, cy), r = o.params["center"], o.params["radius"]
            n = max(8, int(math.ceil(2 * math.pi * r / step)))
            ang = 2 * math.pi * np.arange(n) / n
            pts.append(np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)]))
        else:
            ring(np.asarray(o.geometry.exterior.coords))
    xmin, ymin, xmax, ymax = world.bounds
    ring(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]]))
    return np.vstack(pts)


def halfplanes_polygon(A: np.ndarray, b: np.ndarray, big: float = 1e3) -> np.ndarray:
    """Vertices of {x : A x <= b} (bounded by a big box), (V, 2)."""
    v = np.array([[-big, -big], [big, -big], [big, big], [-big, big]])
    lab = [0, 1, 2, 3]
    for k in range(len(b)):
        n = A[k]
        nn = float(np.hypot(*n))
        if nn > 0:
            v, lab = clip_convex(v, lab, n / nn, float(b[k]) / nn, 4 + k)
    return v


def _intrusion(verts: np.ndarray, world) -> float:  # noqa: ANN001
    """Area of the polygon inside the true obstacles (circles exact up to a 256-gon), m^2."""
    if len(verts) < 3:
        return 0.0
    sh = Polygon(verts)
    area = 0.0
    for o in world.obstacles:
        if o.kind == "circle":
            g = Point(o.params["center"]).buffer(o.params["radius"], quad_segs=64)
        else:
            g = o.geometry
        area += sh.intersection(g).area
    return area


def bench_corridor(st, repeats: int) -> dict:  # noqa: ANN001
    import pydecomp

    out = {}
    st_nobody = replace(st, corridor_contain_start_body=False)
    for mp in MAPS:
        w = load_map(mp, clearance=st.clearance_m, settings=load_world_settings())
        path = find_path(w, st)
        if path is None:
            continue
        wp = split_path(path, st.corridor_max_segment_m)
        obs = ObstacleSet.from_world(w)
        pts = sample_points(w)
        box = np.array([[st.corridor_box_margin_m, st.corridor_box_margin_m]])
        st_numpy = replace(st_nobody, corridor_native=False)
        (t_ours, cor), (t_pd, (As, bs)), (t_np, _) = _interleaved(
            [
                lambda: decompose(wp, obs, w.bounds, st_nobody),  # noqa: B023
                lambda: pydecomp.convex_decomposition_2D(pts, wp, box),  # noqa: B023
                lambda: decompose(wp, obs, w.bounds, st_numpy),  # noqa: B023
            ],
            repeats,
        )
        pd_polys = [halfplanes_polygon(np.asarray(A), np.asarray(b).ravel()) for A, b in zip(As, bs, strict=True)]
        ours_area = sum(p.area for p in cor.polygons)
        pd_area = sum(Polygon(v).area for v in pd_polys if len(v) >= 3)
        ours_intr = [_intrusion(p.vertices, w) for p in cor.polygons]
        pd_intr = [_intrusion(v, w) for v in pd_polys]
        out[f"corridor/{mp.stem}"] = {
            "segments": len(wp) - 1,
            "points_pydecomp": len(pts),
            "ours_ms": t_ours * 1e3,
            "pydecomp_ms": t_pd * 1e3,
            "time_ratio": t_ours / t_pd,
            "ours_numpy_ms": t_np * 1e3,
            "time_ratio_numpy": t_np / t_pd,
            "area_ratio": ours_area / pd_area if pd_area > 0 else float("nan"),
            "ours_intrusions": sum(a > 1e-9 for a in ours_intr),
            "pydecomp_intrusions": sum(a > 1e-9 for a in pd_intr),
            "pydecomp_max_intrusion_m2": max(pd_intr, default=0.0),
            "time_target_met": t_ours / t_pd <= 3.0,
        }
    return out


def bench_paths(st, repeats: int) -> dict:  # noqa: ANN001
    out = {}
    planners = ["astar", "rrtconnect", "rrtstar", "informedrrtstar", "bitstar", "prmstar"]
    for mp in MAPS:
        w = load_map(mp, clearance=st.clearance_m, settings=load_world_settings())
        free = FreeSpace.from_world(w, st.clearance_m)
        row: dict = {"straight_line_free": free.segment_valid(np.array(w.start[:2]), np.array(w.goal))}
        for pl in planners:
            t, path = _median_time(lambda: find_path(w, st, pl, seed=1, time_limit=st.ompl_time_limit_s), repeats)  # noqa: B023
            row[f"{pl}_ms"] = t * 1e3
            row[f"{pl}_len_m"] = path_length(path) if path is not None else float("nan")
        out[f"path/{mp.stem}"] = row
    return out


def random_disc_grid(n: int = 500, res: float = 0.02, discs: int = 40, seed: int = 0):  # noqa: ANN201
    rng = np.random.default_rng(seed)
    xs = (np.arange(n) + 0.5) * res
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    occ = np.zeros((n, n), bool)
    for _ in range(discs):
        c = rng.uniform(1.0, n * res - 1.0, 2)
        r = rng.uniform(0.2, 0.5)
        occ |= (X - c[0]) ** 2 + (Y - c[1]) ** 2 < r * r
    s, g = (5, 5), (n - 6, n - 6)
    occ[s] = occ[g] = False
    return occ, s, g


def _cells_len_m(cells: np.ndarray, res: float) -> float:
    return float(np.hypot(*np.diff(np.asarray(cells, dtype=float), axis=0).T).sum()) * res


def bench_astar_vs_pyastar2d(st, repeats: int) -> dict:  # noqa: ANN001
    import pyastar2d

    res = 0.02
    occ, s, g = random_disc_grid(res=res)
    weights = np.where(occ, np.inf, 1.0).astype(np.float32)
    factor = max(st.astar_coarse_factor, 2)
    (t_py, p_py), (t_exact, p_exact), (t_band, p_band) = _interleaved(
        [
            lambda: pyastar2d.astar_path(weights, s, g, allow_diagonal=True),
            lambda: grid_astar(occ, s, g),
            lambda: band_astar(occ, s, g, factor, st.astar_band_cells),
        ],
        repeats,
    )
    # the whole A* stage on the same world (rasterise at 2 cm with the clearance, search, shortcut)
    from cobra_cli.world.model import Obstacle, World

    rng = np.random.default_rng(0)
    obstacles = []
    for _ in range(40):
        c = rng.uniform(1.0, 9.0, 2)
        r = float(rng.uniform(0.2, 0.5))
        obstacles.append(Obstacle("circle", {"center": (float(c[0]), float(c[1])), "radius": r}, Point(c).buffer(r)))
    world = World("discs", "<bench>", (0.0, 0.0, 10.0, 10.0), (0.11, 0.11, 0.0), (9.89, 9.89), 0.15, tuple(obstacles))
    free = FreeSpace.from_world(world, st.clearance_m)
    t_full, p_full = _median_time(
        lambda: plan_astar(free, np.array(world.start[:2]), np.array(world.goal), res, st.astar_coarse_factor, st.astar_band_cells),
        max(1, repeats // 2),
    )
    grid = f"{occ.shape[0]}x{occ.shape[1]}"
    py_cost = _cells_len_m(p_py, res)
    return {
        # headline: both optimal A* on the whole grid
        "astar_vs_pyastar2d/exact (headline)": {
            "grid": grid,
            "ours": "exact A*, full grid",
            "ours_ms": t_exact * 1e3,
            "pyastar2d_ms": t_py * 1e3,
            "ratio": t_exact / t_py,
            "ours_cost_m": _cells_len_m(p_exact, res),
            "pyastar2d_cost_m": py_cost,
            "target": "ratio <= 3",
            "met": t_exact / t_py <= 3.0,
        },
        # second row: the default search, optimal only within its band
        "astar_vs_pyastar2d/two-level (default search)": {
            "grid": grid,
            "ours": f"two-level (coarse x{factor}, band {st.astar_band_cells}), not optimal",
            "ours_ms": t_band * 1e3,
            "pyastar2d_ms": t_py * 1e3,
            "ratio": t_band / t_py,
            "ours_cost_m": _cells_len_m(p_band, res),
            "pyastar2d_cost_m": py_cost,
            "target": "ratio <= 3",
            "met": t_band / t_py <= 3.0,
        },
        "astar_stage_10m_40discs": {
            "ms": t_full * 1e3,
            "len_m": path_length(p_full) if p_full is not None else float("nan"),
            "what": f"rasterise + search + shortcut, clearance {st.clearance_m:g} m",
        },
    }


def run() -> dict:
    st = load_planning_settings()
    reps = 3 if QUICK else 21
    out = {}
    out.update(bench_astar_vs_pyastar2d(st, reps))
    out.update(bench_corridor(st, reps))
    out.update(bench_paths(replace(st, ompl_time_limit_s=0.5 if QUICK else 1.0), 1 if QUICK else 3))
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1, default=str))
