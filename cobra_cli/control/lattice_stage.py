"""The gait stage of ``cobra plan --planner lattice``: a lattice plan (planning/lattice) and its corridor ->
the closed loop that executes it (lattice_loop.py), replanning from the present pose when the robot
falls behind -> plan.json sections (control/stage.py result_sections, plus "lattice")."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from cobra_cli.control.closed_loop import as_polygons
from cobra_cli.control.lattice_loop import load_tracking_settings, run_lattice_loop
from cobra_cli.control.nmpc import NMPC, load_nmpc_settings
from cobra_cli.control.stage import result_sections

log = logging.getLogger("cobra.control")


def lattice_gait_stage(world, record, plan, replan=None, config=None, plant: str = "kinematic", progress: bool = True,
                       tracker: str | None = None):
    """Run the lattice loop along ``plan`` inside ``record``'s corridor (the one grown around the plan's
    footprints); ``replan(pose) -> (plan, corridor) | None`` plans again from a pose (None: never).
    tracker: "nmpc" or "primitives" (default configs/tracking.yaml lattice_tracker).

    Returns (new PlanRecord with status "reached"/"failed", the sections of result_sections, "gait_plan"
    and "lattice"; the GaitPlanResult)."""
    from cobra_cli.control.closed_loop import PLANTS
    from cobra_cli.errors import InvalidInput
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits

    if plant not in PLANTS:
        raise InvalidInput(f"--plant {plant}: not wired to the lattice loop (one of {', '.join(PLANTS)})")
    s = load_nmpc_settings(config)
    ts = load_tracking_settings(config)
    if tracker is not None:
        ts = replace(ts, lattice_tracker=tracker)
    desc = load_description()
    cs = load_cpg_settings()
    gaits = load_gaits(desc=desc)
    polys = as_polygons(record.corridor)
    # the solver's padded rows: enough for this corridor and for a replanned one like it
    k = max(len(p.b) for p in polys)
    s = replace(s, max_polygon_sides=max(k, s.max_polygon_sides))
    mpc = None
    if ts.lattice_tracker == "nmpc":
        mpc = NMPC(desc, cs, replace(s, polygon_switch=True, multistart_keep=ts.multistart_keep))
    res = run_lattice_loop(world, plan, polys, s, ts, desc, cs, gaits, plant=plant, replan=replan, nmpc=mpc,
                           progress_bar=progress)
    rec = record.with_status(res.status, gait_s=res.metrics["plan_wall_s"])
    for name, val in result_sections(res, desc.n_joints, cs.rate_hz).items():
        rec = rec.with_section(name, val)
    rec = rec.with_section("gait_plan", {"plant": plant, "solver": s.solver, "formulation": s.formulation,
                                         "tracker": ts.lattice_tracker, "reason": res.reason})
    rec = rec.with_section("lattice", {k: v for k, v in res.metrics["lattice"].items()})
    return rec, res


def plan_summary(plan) -> dict:
    """JSON-ready summary of a lattice plan (poses, gaits, durations, times)."""
    return {"poses": np.asarray(plan.poses, float), "gaits": list(plan.gaits),
            "durations": np.asarray(plan.durations, float), "t": np.asarray(plan.t, float),
            "predicted_time_s": float(plan.predicted_time_s)}
