"""NMPC solve times per solver on the loop's problem, and closed-loop plan wall time against traverse time
(issue 5)."""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cobra_cli.world.mapfile import load_world_settings

TITLE = "NMPC over CPG parameters (issue 5)"
NOTES = (
    "solve/<solver>: one NMPC solve with the loop's settings (configs/nmpc.yaml: horizon, step, max_iter, "
    "tolerance, weights, margins) and the loop's polygon rows (the closed loop builds its solver for "
    "max(corridor polygon sides, bridge_max_sides) rows: polygon_rows), single start from the state's own "
    "gait (warm), over 6 problems (3 settled gaits x {open field: an 8-sided polygon, lateral goal; 0.3 m "
    "corridor: 4 sides padded, axial goal}); the solvers take turns on each problem, 3 rounds; median, "
    "p95 and max over the 18 solves. Every solver's functions are compiled to C with the same compiler, "
    "flags and cache (configs/nmpc.yaml codegen_flags, cobra_cli/cbuild.py): Gauss-Newton's as the loop "
    "builds them (cobra_cli/codegen.py), IPOPT's and fatrop's NLP functions by CasADi's code generation "
    "for nlpsol (generate_dependencies of the lifted NLP as an MX graph of calls to the one SX stage "
    "function, loaded with nlpsol from the library); 'virtual machine' rows: the NLP expanded into "
    "CasADi's virtual machine, as NMPC builds it for solver: ipopt. build_s: the one-off build (graph, C "
    "generation and compile unless cached). Quality, on the same condensed model for every solver: "
    "end_dist_m = median distance of the predicted CoM at the horizon's end from the goal for the gait "
    "numbers returned, infeasible = solves whose returned gait numbers violate the corridor/height rows "
    "by more than 1e-4 m, usable = solves the loop would use (feasible or 'recovery'). fatrop: "
    "structure_detection 'none' (a general NLP solver, no Riccati recursion over the stages): 'auto' "
    "refuses the lifted formulation, whose decision vector starts with the gait numbers that every "
    "step's prediction depends on and whose rows come as all gaps then all inequalities (CasADi: "
    "'Constraint found depending on a state of the previous interval'); exploiting fatrop's structure "
    "needs the gait numbers carried as stage states (g_k+1 = g_k) and the rows ordered per stage, a "
    "formulation nmpc.py does not have; fatrop evaluates the exact Hessian of the Lagrangian (IPOPT: "
    "L-BFGS, configs/nmpc.yaml ipopt_hessian). functions_median_ms: of a solve, the time in the NLP's "
    "function evaluations (nlpsol stats t_wall_nlp_*; the rest is the solver's own work and the "
    "Python around it). multistart: the median over the 6 problems of a solve from 1 + "
    "the presets of configs/nmpc.yaml as the closed loop does on its first solve (Gauss-Newton: the "
    "multistart_keep of lowest merit, in solve_threads threads; multistart_1thread: the same in one "
    "thread; the nlpsol solvers: every start in turn). plan/<map>: the whole `cobra "
    "plan` pipeline with the defaults on every bundled map (path, corridor, closed loop with the "
    "model plant); wall = the closed loop's plan_wall_s (solver build included), solve median / p95 "
    "over all the loop's solves, half of them multi-start (configs/nmpc.yaml multistart_every). Targets: "
    "median <= 50 ms, p95 <= 200 ms, wall <= 0.5 x traverse."
)

#: open field: a regular octagon (a bridge polygon has up to bridge_max_sides sides), 3 m circumradius
OPEN = [np.column_stack([3.0 * np.cos(np.pi / 8 + np.arange(8) * np.pi / 4),
                         3.0 * np.sin(np.pi / 8 + np.arange(8) * np.pi / 4)])]
CORRIDOR = [np.array([[-1.5, -0.15], [2.0, -0.15], [2.0, 0.15], [-1.5, 0.15]])]


def _problems(s):
    from cobra_cli.control.nmpc import gait_params
    from cobra_cli.planning.corridor_queries import as_polygons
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


def loop_polygon_rows(s, sides: int) -> int:
    """The NMPC's polygon rows as the closed loop sets them (control/stage.py) for a corridor whose
    largest polygon has ``sides`` sides."""
    return max(sides, s.bridge_max_sides) if s.bridge_polygon else sides


def compiled_nlpsol(plugin: str, nlp: dict, opts: dict, flags: list[str]):
    """nlpsol ``plugin`` on ``nlp`` with its functions compiled to C (CasADi's generate_dependencies, built
    and cached by cobra_cli.cbuild like the Gauss-Newton functions); None if it cannot be compiled."""
    import casadi as ca

    from cobra_cli.cbuild import build_shared

    o = {k: v for k, v in opts.items() if k != "expand"}  # an MX graph: the stage function stays one call
    solver = ca.nlpsol("nmpc", plugin, nlp, o)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="cobra-nlp-") as tmp:
        os.chdir(tmp)
        try:
            solver.generate_dependencies("cobra_nmpc_nlp.c")
            text = Path("cobra_nmpc_nlp.c").read_bytes()
        finally:
            os.chdir(cwd)
    lib = build_shared(text, list(flags), f"cobra_nmpc_{plugin}", f"the {plugin} NLP (CasADi functions)",
                       salt=ca.__version__)
    return None if lib is None else ca.nlpsol("nmpc", plugin, str(lib), o)


def _fatrop_opts(s) -> dict:
    return {"print_time": False, "structure_detection": "none",
            "fatrop": {"print_level": 0, "max_iter": s.max_iter, "tol": s.tolerance}}


def _variants(base, quick: bool) -> dict:
    """label -> (settings, functions: "compiled" | "virtual machine", nlpsol plugin to swap in or None)."""
    import casadi as ca

    lifted = replace(base, formulation="lifted", solver="ipopt")
    v = {
        "gauss-newton (condensed)": (replace(base, formulation="condensed", solver="gauss-newton"), "compiled", None),
        "ipopt L-BFGS (lifted)": (lifted, "compiled", "ipopt"),
        "ipopt L-BFGS (lifted, virtual machine)": (lifted, "virtual machine", None),
    }
    if ca.has_nlpsol("fatrop"):
        v["fatrop (lifted, no structure)"] = (lifted, "compiled", "fatrop")
    if quick:  # the loop's solver and the compiled IPOPT
        v = {k: v[k] for k in list(v)[:2]}
    return v


def _build(label: str, s, functions: str, plugin: str | None, desc, cs):
    """(NMPC, build seconds, functions actually used)."""
    import casadi as ca

    from cobra_cli.control.nmpc import NMPC

    t0 = time.perf_counter()
    if s.solver == "gauss-newton" or plugin is None:
        mpc = NMPC(desc, cs, s)
        used = ("compiled" if mpc.compiled else "virtual machine") if s.solver == "gauss-newton" else functions
        return mpc, time.perf_counter() - t0, used
    mpc = NMPC(desc, cs, s)
    opts = mpc.nlp_opts if plugin == "ipopt" else _fatrop_opts(s) | {"expand": True}
    solver = compiled_nlpsol(plugin, mpc.nlp, opts, list(s.codegen_flags)) if s.codegen else None
    if solver is None:  # no compiler: the virtual machine, said so in the row
        solver, functions = ca.nlpsol("nmpc", plugin, mpc.nlp, opts), "virtual machine"
    mpc.solver = solver
    return mpc, time.perf_counter() - t0, functions


def _quality(ref, desc, prob, g) -> tuple[float, float]:
    """(distance of the predicted CoM at the horizon's end from the goal, max row violation) of gait
    numbers g on ``ref``'s condensed model (the same evaluation for every solver)."""
    from cobra_cli.control.nmpc import gait_vectors

    x, c0, psi0, goal, A, b, gp = prob
    p = ref._pack_params(x, np.asarray(c0, float), float(psi0), np.asarray(goal, float), A, b, gp,
                         gait_vectors(np.asarray(gp, float), desc))
    w = ref.decision(g)
    P, _, _ = ref.rollout(w, p)
    return float(np.linalg.norm(np.asarray(P)[:, -1] - goal)), float(ref.violation_fun(w, p))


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
    loaded = load_nmpc_settings()
    rows = loop_polygon_rows(loaded, max(len(OPEN[0]), len(CORRIDOR[0])))
    base = replace(loaded, max_polygon_sides=rows)
    variants = _variants(base, quick)
    desc, cs, probs = _problems(base)
    built = {label: _build(label, s, fn, plugin, desc, cs) for label, (s, fn, plugin) in variants.items()}
    ref = next(m for m, _, _ in built.values() if m.s.formulation == "condensed")
    n_probs = 2 if quick else len(probs)
    rounds = 1 if quick else 3
    times: dict[str, list[float]] = {k: [] for k in built}
    quality: dict[str, list[tuple[float, float, bool]]] = {k: [] for k in built}
    fn_ms: dict[str, list[float]] = {k: [] for k in built}
    slow: set[str] = set()  # solvers run on 2 problems only (none at present)
    for rnd in range(rounds):  # the solvers take turns on each problem: load changes hit them alike
        for i, prob in enumerate(probs[:n_probs]):
            for label, (mpc, _, _) in built.items():
                if label in slow and (rnd or i >= 2):
                    continue
                x, c0, psi0, goal, A, b, g = prob
                sol = mpc.solve(x, c0, psi0, goal, A, b, g, [g])
                times[label].append(sol.solve_ms)
                if mpc.solver is not None:  # nlpsol: the time its function evaluations took (one start)
                    st = mpc.solver.stats()
                    fn_ms[label].append(1e3 * sum(v for k, v in st.items() if k.startswith("t_wall_nlp_")))
                if rnd == 0:
                    quality[label].append((*_quality(ref, desc, prob, sol.g), bool(sol.ok)))
    results: dict = {}
    for label, (mpc, build_s, functions) in built.items():
        s = mpc.s
        ms = np.asarray(times[label])
        multi = multi1 = float("nan")
        if label not in slow and "virtual machine" not in label and "fatrop" not in label:
            multi = _multistart_ms(mpc, s, probs[:n_probs])
            if s.solver == "gauss-newton" and mpc.threads > 1:
                multi1 = _multistart_ms(NMPC(desc, cs, replace(s, solve_threads=1)), s, probs[:n_probs])
        q = quality[label]
        results[f"solve/{label}"] = {
            "functions": functions,
            "polygon_rows": mpc.K,
            "max_iter": s.max_iter,
            "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(np.max(ms)),
            "functions_median_ms": float(np.median(fn_ms[label])) if fn_ms[label] else float("nan"),
            "solves": len(ms),
            "end_dist_m": float(np.median([d for d, _, _ in q])),
            "infeasible": sum(v > 1e-4 for _, v, _ in q),
            "usable": sum(ok for _, _, ok in q),
            "of": len(q),
            "multistart_ms": multi,
            "multistart_1thread_ms": multi1,
            "build_s": build_s,
            "target": "median <= 50, p95 <= 200",
            "met": bool(np.median(ms) <= 50 and np.percentile(ms, 95) <= 200),
        }
    if not quick:
        results.update(_plans())
    return results


def _plans() -> dict:
    """The whole pipeline (`cobra plan` with the defaults) on every bundled map."""
    from pathlib import Path

    from cobra_cli.control.stage import GaitSettings, gait_stage
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import load_map

    out = {}
    st = load_planning_settings()
    gs = GaitSettings.load()
    for mp in sorted((Path(__file__).resolve().parents[1] / "maps").glob("*.yaml")):
        w = load_map(mp, clearance=st.clearance_m, settings=load_world_settings())
        rec = plan_corridor(w, plan_path(w, st), st)
        _, res = gait_stage(w, rec, gs, progress=False)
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
