"""Scale benchmark: a 100 m x 100 m map with 20,000 circles of 5 cm through check-map and the path and
corridor stages."""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from cobra_cli.world.mapfile import load_world_settings

TITLE = "scale: 100 m x 100 m, 20,000 circles"
NOTES = """\
A map generated in memory (seed 0: 20,000 circles of radius 0.05 m drawn uniformly over 100 m x 100 m,
none within 1.5 m of the start (2, 2) or the goal (98, 98), written to a temporary YAML file).
load_validate: `cobra check-map`'s work: read + parse + validate the file (load_map) and its summary
  (free area, clearances, body room at start and goal). target < 2 s.
path_corridor: `cobra plan --until corridor`'s stages on the loaded map (plan_path with A*, then
  plan_corridor: decomposition, goal room, goal polygon), map loading excluded. target < 10 s.
s: wall time, the target's measure; cpu_s: this process's CPU time (the same on an idle machine; on a
  shared one the wall time is larger by the other processes' share). Medians over 3 runs (1 with
  BENCH_QUICK=1)."""

QUICK = os.environ.get("BENCH_QUICK") == "1"
SIZE_M, N_CIRCLES, RADIUS_M = 100.0, 20_000, 0.05
START, GOAL, KEEP_OUT_M = (2.0, 2.0, 0.0), (98.0, 98.0), 1.5


def scale_map_text(seed: int = 0, size: float = SIZE_M, n: int = N_CIRCLES, radius: float = RADIUS_M) -> str:
    """YAML text of the scale map: ``n`` circles of ``radius`` uniform over a ``size`` square, none within
    KEEP_OUT_M of the start or the goal (seeded: the same seed, the same map)."""
    rng = np.random.default_rng(seed)
    s, g = np.asarray(START[:2]), np.asarray(GOAL) - SIZE_M + size  # 2 m in from two corners
    c = np.empty((0, 2))
    while len(c) < n:
        p = rng.uniform(radius, size - radius, size=(2 * n, 2))
        far = (np.linalg.norm(p - s, axis=1) > KEEP_OUT_M) & (np.linalg.norm(p - g, axis=1) > KEEP_OUT_M)
        c = np.vstack([c, p[far]])
    c = c[:n]
    lines = [
        f"name: scale-{n}-s{seed}",
        f"bounds: [0, 0, {size:g}, {size:g}]",
        f"start: [{s[0]:g}, {s[1]:g}, 0.0]",
        f"goal: [{g[0]:g}, {g[1]:g}]",
        "obstacles:",
        *(f"  - circle: {{center: [{x:.4f}, {y:.4f}], radius: {radius:g}}}" for x, y in c),
    ]
    return "\n".join(lines) + "\n"


def _median(fn, repeats: int) -> tuple[float, float, object]:  # noqa: ANN001
    """Median wall and CPU (process) time over ``repeats`` calls, and the last result."""
    ts, cs, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return statistics.median(ts), statistics.median(cs), out


def run() -> dict:
    from cobra_cli.planning.goal_pose import room_summary
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import body_extent, load_map, summary

    st = load_planning_settings()
    ext = body_extent()
    repeats = 1 if QUICK else 3
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "scale.yaml"
        f.write_text(scale_map_text(0))

        def check_map():
            w = load_map(f, clearance=st.clearance_m, settings=load_world_settings())
            return w, summary(w, clearance_m=st.clearance_m) + room_summary(w, st, ext.front, ext.back)

        t_load, c_load, (world, _) = _median(check_map, repeats)

    def path_corridor():
        return plan_corridor(world, plan_path(world, st, "astar"), st)

    t_plan, c_plan, rec = _median(path_corridor, repeats)
    return {
        "scale/load_validate": {"s": t_load, "cpu_s": c_load, "obstacles": len(world.obstacles), "target_s": "< 2",
                                "met": t_load < 2.0},
        "scale/path_corridor": {"s": t_plan, "cpu_s": c_plan, "status": rec.status, "path_s": rec.timings.get("path_s"),
                                "corridor_s": rec.timings.get("corridor_s"),
                                "polygons": len(rec.corridor or ()), "target_s": "< 10", "met": t_plan < 10.0},
    }
