"""The gait stage of ``cobra plan``: corridor record -> closed-loop NMPC gait plan -> plan.json sections."""

from __future__ import annotations

import numpy as np

from cobra_cli.control.closed_loop import GaitPlanResult, as_polygons, run_closed_loop
from cobra_cli.control.nmpc import NMPC, load_nmpc_settings


def result_sections(res: GaitPlanResult, n_joints: int, rate_hz: float) -> dict:
    """plan.json sections (JSON-ready) of a closed-loop result."""
    U = np.asarray(res.schedule.U)
    n = n_joints
    return {
        "trajectory": {
            "t": res.t,
            "com": res.com,
            "heading": res.heading,
            "box_half_extents": res.box_half_extents,
            "box_center": res.box_center,
            "corridor_index": res.corridor_index,
        },
        "cpg": {
            "t": res.schedule.t,
            "amplitude": U[:, :n],
            "frequency": U[:, n : 2 * n],
            "phase": U[:, 2 * n :],
            "gait_numbers": res.gait_numbers,
        },
        "joints": {"rate_hz": rate_hz, "names": res.joint_names, "t": res.joints_t, "q": res.joints_q},
        "metrics": res.metrics,
    }


def gait_stage(world, record, config=None, plant: str = "kinematic", progress: bool = True):
    """Run the NMPC closed loop along ``record``'s nominal path inside its corridor.

    Returns (new PlanRecord with status "reached"/"failed" and the sections of :func:`result_sections`,
    the GaitPlanResult)."""
    from cobra_cli.control.closed_loop import PLANTS
    from cobra_cli.errors import InvalidInput
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description

    if plant not in PLANTS:
        raise InvalidInput(f"--plant {plant}: not wired to the NMPC loop (one of {', '.join(PLANTS)})")
    s = load_nmpc_settings(config)
    desc = load_description()
    cs = load_cpg_settings()
    polys = as_polygons(record.corridor)
    from dataclasses import replace

    # the solver is built for this corridor's largest polygon (fewer padded rows, a faster QP)
    # (bridge polygons, planning/bridge.py: up to bridge_max_sides)
    k = max(len(p.b) for p in polys)
    s = replace(s, max_polygon_sides=max(k, s.bridge_max_sides) if s.bridge_polygon else k)
    mpc = NMPC(desc, cs, s)
    from cobra_cli.planning.settings import load_planning_settings

    res = run_closed_loop(world, record.nominal_path, polys, s, desc, cs, plant=plant, progress=progress, nmpc=mpc,
                          planning=load_planning_settings(config))
    rec = record.with_status(res.status, gait_s=res.metrics["plan_wall_s"])
    for name, val in result_sections(res, desc.n_joints, cs.rate_hz).items():
        rec = rec.with_section(name, val)
    rec = rec.with_section(
        "gait_plan",
        {"plant": plant, "solver": s.solver, "formulation": s.formulation, "reason": res.reason},
    )
    return rec, res
