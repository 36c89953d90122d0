"""NMPC solve times per solver, and closed-loop plan wall time against traverse time (issue 5)."""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

TITLE = "NMPC over CPG parameters (issue 5)"
NOTES = (
    "solve/<solver>: one NMPC solve (horizon and step of configs/nmpc.yaml, 4-sided polygon: 16 corridor rows and 1 height row per step), single start from the "
    "state's own gait (warm), over 6 problems (3 settled gaits x {open field lateral goal, 0.3 m corridor "
    "axial goal}, each solved 3 times; median and p95 over the 18); multistart: the median over the 6 problems of a solve from 1 + the presets of configs/nmpc.yaml as the closed loop does on its "
    "first solve (6 gait numbers, nmpc.GAIT_NAMES; Gauss-Newton: the multistart_keep of lowest merit, in solve_threads threads; multistart_1thread: the same in one thread). "
    "sqpmethod (only with COBRA_BENCH_SQPMETHOD=1: about 4 min per solve): 2 problems, max_iter 10, no "
    "multistart (seconds per solve). Excludes the one-off build (graph, and the C compile unless cached: "
    "build_s). plan/<map>: the whole `cobra plan` pipeline with the defaults on every bundled map (path, "
    "corridor, closed loop with the kinematic plant); wall = the closed loop's plan_wall_s (solver build "
    "included), solve median / p95 over all the loop's solves, half of them multi-start (configs/nmpc.yaml "
    "multistart_every). Targets: median <= 50 ms, p95 <= 200 ms, wall <= 0.5 x traverse."
)

OPEN = [np.array([[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]])]
CORRIDOR = [np.array([[-1.5, -0.15], [2.0, -0.15], [2.0, 0.15], [-1.5, 0.15]])]


def _problems(s):
    from cobra_cli.control.closed_loop import as_polygons
    from cobra_cli.control.nmpc import gait_params
    from cobra_cli.robot.cpg import CPG, load_cpg_settings
    from cobra_cli.robot.description import load_description

    desc, cs = load_description(), load_cpg_settings()
    cpg = CPG(desc.n_joints, cs)
    out = []
    for name in ("forward", "sidewind-left", "roll"):
        g = np.asarray(s.presets[name], float)
        x = cpg.initial_state(gait_params(g, desc), settled=True)
        for goal, corr in (((0.0, 1.5), OPEN), ((0.6, 0.0), CORRIDOR)):
            P = as_polygons(corr)[0]
            out.append((x, np.zeros(2), 0.0, np.array(goal), P.A, P.b, g))
    return desc, cs, out


def _multistart_ms(mpc, s, probs) -> float:
    """Median time of a multi-start solve (the warm start and every preset, as the closed loop's first
    solve) over the problems."""
    ms = []
    for x, c0, psi0, goal, A, b, g in probs:
        starts = [g] + [np.asarray(v) for v in s.presets.values()]
        ms.append(mpc.solve(x, c0, psi0, goal, A, b, g, starts).solve_ms)
    return float(np.median(ms))


def run() -> dict:
    from cobra_cli.control.nmpc import NMPC, load_nmpc_settings

    quick = os.environ.get("BENCH_QUICK") == "1"
    base = replace(load_nmpc_settings(), max_polygon_sides=4)  # the bundled maps' polygons have 4 sides
    results: dict = {}
    variants = {
        "gauss-newton (condensed)": replace(base, formulation="condensed", solver="gauss-newton", max_iter=10),
        "ipopt L-BFGS (lifted)": replace(base, formulation="lifted", solver="ipopt"),
        "sqpmethod+qrqp (lifted)": replace(base, formulation="lifted", solver="sqpmethod", max_iter=10),
    }
    if quick:
        variants = dict(list(variants.items())[:1])
    elif os.environ.get("COBRA_BENCH_SQPMETHOD") != "1":
        del variants["sqpmethod+qrqp (lifted)"]
    for label, s in variants.items():
        desc, cs, probs = _problems(s)
        t0 = time.perf_counter()
        mpc = NMPC(desc, cs, s)
        build = time.perf_counter() - t0
        ms, fails = [], 0
        n_probs = 2 if quick or "sqpmethod" in label else None  # sqpmethod: seconds per solve, 2 problems
        repeats = 1 if quick or "sqpmethod" in label else 3  # the same solves again: the machine's noise
        for rep in range(repeats):
            for x, c0, psi0, goal, A, b, g in probs[:n_probs]:
                sol = mpc.solve(x, c0, psi0, goal, A, b, g, [g])
                ms.append(sol.solve_ms)
                fails += 0 if sol.ok or rep else 1
        multi = multi1 = float("nan")
        if "sqpmethod" not in label:  # the multi-start as the loop runs it, and in one thread (Gauss-Newton)
            multi = _multistart_ms(mpc, s, probs[:n_probs])
            if s.solver == "gauss-newton" and mpc.threads > 1:
                multi1 = _multistart_ms(NMPC(desc, cs, replace(s, solve_threads=1)), s, probs[:n_probs])
        results[f"solve/{label}"] = {
            "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(np.max(ms)),
            "multistart_ms": float(multi),
            "multistart_1thread_ms": float(multi1),
            "failed": fails,
            "of": len(ms) // repeats,
            "build_s": build,
            "target": "median <= 50, p95 <= 200",
            "met": bool(np.median(ms) <= 50 and np.percentile(ms, 95) <= 200),
        }
    if not quick:
        results.update(_plans())
    return results


def _plans() -> dict:
    """The whole pipeline (`cobra plan` with the defaults) on every bundled map."""
    from pathlib import Path

    from cobra_cli.control.stage import gait_stage
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import load_map

    out = {}
    st = load_planning_settings()
    for mp in sorted((Path(__file__).resolve().parents[1] / "maps").glob("*.yaml")):
        w = load_map(mp, clearance=st.clearance_m)
        rec = plan_corridor(w, plan_path(w, st), st)
        _, res = gait_stage(w, rec, progress=False)
        m = res.metrics
        out[f"plan/{mp.stem}"] = {
            "status": res.status,
            "wall_s": m["plan_wall_s"],
            "traverse_s": m["traverse_time_s"],
            "ratio": m["plan_wall_s"] / max(m["traverse_time_s"], 1e-9),
            "solve_median_ms": m["nmpc_solve_ms"]["median"],
            "solve_p95_ms": m["nmpc_solve_ms"]["p95"],
            "violation_m": m["corridor_violation_max_m"],
            "target": "ratio <= 0.5",
            "met": bool(m["plan_wall_s"] <= 0.5 * m["traverse_time_s"]),
        }
    return out
