"""The gait stage of ``cobra plan --planner lattice``: a lattice plan (planning/lattice) and its corridor ->
the closed loop that executes it (lattice_loop.py), replanning from the present pose when the robot
falls behind -> plan.json sections (control/stage.py result_sections, plus "lattice")."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from cobra_cli.control.lattice_loop import run_lattice_loop
from cobra_cli.control.nmpc import NMPC
from cobra_cli.control.plant import check_plant
from cobra_cli.control.stage import GaitSettings, result_sections
from cobra_cli.planning.corridor_queries import as_polygons

log = logging.getLogger("cobra.control")


def widen_gait_bounds(s, gaits, names):
    """NMPC settings whose gait-number bounds also hold the presets ``names`` (configs/gaits.yaml, as the
    NMPC's six numbers): the tracker must be able to run the gaits the plan was made of (compact's yaw
    amplitude 1.3 rad lies above configs/nmpc.yaml's 0.8, and a plan of compact left the NMPC behind on
    maps/gap.yaml). The joint limits still bound the amplitudes (NMPC)."""
    from cobra_cli.control.lattice_loop import preset_numbers

    G = np.array([preset_numbers(n, gaits) for n in names if n.partition("@")[0] in gaits])
    if G.size == 0:
        return s
    lo = np.minimum(np.asarray(s.gait_lower, float), G.min(axis=0))
    hi = np.maximum(np.asarray(s.gait_upper, float), G.max(axis=0))
    return replace(s, gait_lower=[float(v) for v in lo], gait_upper=[float(v) for v in hi])


def lattice_gait_stage(world, record, plan, gs: GaitSettings, replan=None, plant: str = "model", progress: bool = True,
                       tracker: str | None = None, lattice_gaits=()):
    """Run the lattice loop along ``plan`` inside ``record``'s corridor (the one grown around the plan's
    footprints) with the settings ``gs`` (GaitSettings.load(..., lattice=True)); ``replan(pose) -> (plan,
    corridor) | None`` plans again from a pose (None: never).
    tracker: "nmpc" or "primitives" (default configs/tracking.yaml lattice_tracker). lattice_gaits: the
    primitive table's gait names, whose numbers the NMPC's bounds are widened to hold
    (:func:`widen_gait_bounds`; the same for every plan of the table, so one compiled solver).

    Returns (new PlanRecord with status "reached"/"failed", the sections of result_sections, "gait_plan"
    and "lattice"; the GaitPlanResult)."""
    check_plant(plant)
    s = gs.nmpc
    ts = gs.tracking
    if tracker is not None:
        ts = replace(ts, lattice_tracker=tracker)
    desc = gs.desc
    cs = gs.cpg
    gaits = gs.gaits
    s = widen_gait_bounds(s, gaits, lattice_gaits)
    polys = as_polygons(record.corridor)
    # the solver's padded rows: enough for this corridor and for a replanned one like it
    k = max(len(p.b) for p in polys)
    s = replace(s, max_polygon_sides=max(k, s.max_polygon_sides))
    mpc = None
    if ts.lattice_tracker == "nmpc":
        mpc = NMPC(desc, cs, replace(s, multistart_keep=ts.multistart_keep))
    res = run_lattice_loop(world, plan, polys, s, ts, desc, cs, gaits, plant=plant, replan=replan, nmpc=mpc,
                           progress_bar=progress, rom_settings=gs.rom, mujoco_settings=gs.mujoco)
    rec = record.with_status(res.status, gait_s=res.metrics["plan_wall_s"])
    for name, val in result_sections(res, desc.n_joints, cs.rate_hz).items():
        rec = rec.with_section(name, val)
    rec = rec.with_section("gait_plan", {"plant": plant, "ground_rule": s.model.ground_rule, "solver": s.solver,
                                         "formulation": s.formulation, "tracker": ts.lattice_tracker, "reason": res.reason})
    # merged into the planner's own "lattice" section, if it wrote one
    rec = rec.with_section("lattice", {**(record.sections.get("lattice") or {}), "tracking": res.metrics["lattice"]})
    return rec, res


def plan_summary(plan) -> dict:
    """JSON-ready summary of a lattice plan (poses, gaits, durations, times)."""
    return {"poses": np.asarray(plan.poses, float), "gaits": list(plan.gaits),
            "durations": np.asarray(plan.durations, float), "t": np.asarray(plan.t, float),
            "predicted_time_s": float(plan.predicted_time_s)}


def path_corridor(world, plan, settings):
    """The corridor along the plan's CoM positions (planning.pipeline.plan_corridor: the A* pipeline's
    decomposition of a path), for when no corridor grown around the footprints is at hand. Positions
    that repeat (gait changes and turns in place) are dropped."""
    from cobra_cli.planning.pipeline import plan_corridor
    from cobra_cli.planning.planfile import PlanRecord, map_section

    P = np.asarray(plan.poses, float)[:, :2]
    keep = np.concatenate([[True], np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-3])
    P = P[keep]
    if len(P) < 2:
        P = np.vstack([P[:1], np.asarray(world.goal, float)[None, :]])
    rec = plan_corridor(world, PlanRecord("path", map_section(world), P, None, {}), settings)
    return rec.corridor


def lattice_replanner(world, table, lattice_settings, corridor_of, tracking=None):
    """replan(pose, gait) for the loop: the lattice planned again from the pose with that gait in force
    (planning/lattice plan_lattice), or, when there is no plan so, from rest there (the search from a
    gait in force must pay for the slow ramp out of it first, and ran out of its time budget where the
    one from rest found a plan: gap-moderate-s0001 at t = 3.7 s), or, when there is none either, from
    rest at the nearest pose whose start is free (planning/lattice/restart.py, within ``tracking``'s
    replan_start_shift_m and replan_start_turn_rad; none without ``tracking``); its corridor
    ``corridor_of(world, plan)``; None when there is no plan from there."""
    from dataclasses import replace as _replace

    from cobra_cli.planning.lattice import plan_lattice
    from cobra_cli.planning.lattice.collision import make_checker
    from cobra_cli.planning.lattice.restart import nearby_start_plan

    cache = {}  # the collision checker of the nearby starts, built once per run

    def replan(pose, gait=None):
        w = _replace(world, start=tuple(float(v) for v in pose))
        plan = None
        if gait and gait in table.gaits:
            plan = plan_lattice(w, table, lattice_settings, start=pose, start_gait=gait)
        if plan is None:  # from rest: the gait change from the gait in force is then the executor's ramp
            plan = plan_lattice(w, table, lattice_settings, start=pose)
        if plan is None and tracking is not None:
            if "checker" not in cache:
                cache["checker"] = make_checker(world, [p.footprint for p in table.primitives], lattice_settings,
                                                table.covers or None)
            plan = nearby_start_plan(w, table, lattice_settings, pose, tracking.replan_start_shift_m,
                                     tracking.replan_start_turn_rad, tracking.progress_heading_m,
                                     tracking.replan_start_searches, checker=cache["checker"])
        if plan is None:
            return None
        return plan, corridor_of(w, plan)

    return replan


def plan_from_record(record):
    """The LatticePlan of a lattice record's ``lattice`` section (planning/lattice/stage.py plan_section)."""
    from shapely.geometry import Polygon

    from cobra_cli.planning.lattice import LatticePlan

    L = record.sections["lattice"]
    return LatticePlan(poses=np.asarray(L["poses"], float), gaits=tuple(L["gaits"]),
                       durations=np.asarray(L["durations"], float), t=np.asarray(L["t"], float),
                       footprints=tuple(Polygon(v) for v in L["footprints"]),
                       predicted_time_s=float(L["predicted_time_s"]), expansions=int(L.get("expansions", 0)),
                       search_s=float(L.get("search_s", 0.0)), primitives=tuple(L.get("primitives", ())),
                       kinds=tuple(L.get("kinds", ())))


def corridor_builder(planning_settings, engine: str = "model"):
    """corridor_of(world, plan): the corridor the lattice stage grows around the plan's footprints
    (planning/lattice/stage.py lattice_corridor_record: along the CoM positions, plus a hull polygon for
    each footprint no polygon covers)."""
    from cobra_cli.planning.lattice.stage import lattice_corridor_record, plan_section
    from cobra_cli.planning.planfile import PlanRecord, map_section

    ps = planning_settings

    def corridor_of(world, plan):
        rec = PlanRecord("path", map_section(world), np.asarray(plan.poses, float)[:, :2].copy(), None, {},
                         planner="lattice", sections={"lattice": plan_section(plan, engine)})
        return lattice_corridor_record(world, rec, ps).corridor

    return corridor_of


def lattice_plan_stage(world, record, gs: GaitSettings, plant: str = "model", progress: bool = True, plan=None,
                       tracker: str | None = None, corridor_of=None):
    """``cobra plan --planner lattice --until gait``: the lattice plan (``plan``, else the one in
    ``record``'s lattice section, else planned here from the map's start), with the primitive table of
    the plant (MuJoCo's for --plant mujoco, the motion model's otherwise), its corridor (``record``'s when
    it has one, else ``corridor_of``), then :func:`lattice_gait_stage` with receding replanning. Returns
    (record, GaitPlanResult or None when there is no lattice plan)."""
    from cobra_cli.planning.lattice import plan_lattice
    from cobra_cli.planning.lattice.table import load_primitive_table

    engine = plant  # the plant's primitive table (plant and engine names are the same)
    ls = gs.lattice
    table = load_primitive_table(gs.desc, gs.gaits, gs.cpg, gs.rom, ls, engine, gs.mujoco)
    if plan is None and "poses" in (record.sections.get("lattice") or {}):
        plan = plan_from_record(record)
    if plan is None:
        plan = plan_lattice(world, table, ls)
        if plan is None:
            return record, None
    corridor_of = corridor_of or corridor_builder(gs.planning, engine)
    if record.corridor is None:
        from dataclasses import replace as _replace

        record = _replace(record, corridor=tuple(corridor_of(world, plan)), status="corridor")
    replan = lattice_replanner(world, table, ls, corridor_of, gs.tracking)
    rec, res = lattice_gait_stage(world, record, plan, gs, replan, plant, progress, tracker,
                                  lattice_gaits=table.gaits if gs.tracking.widen_gait_bounds else ())
    if "poses" not in rec.sections["lattice"]:
        rec = rec.with_section("lattice", {**rec.sections["lattice"], **plan_summary(plan)})
    return rec, res
