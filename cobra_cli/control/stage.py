"""The gait stage of ``cobra plan``: corridor record -> closed-loop NMPC gait plan -> plan.json sections."""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from cobra_cli.control.closed_loop import GaitPlanResult, run_closed_loop
from cobra_cli.control.nmpc import NMPC, load_nmpc_settings
from cobra_cli.control.plant import check_plant
from cobra_cli.planning.corridor_queries import as_polygons

log = logging.getLogger("cobra.control")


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


#: the --config sections the gait stage reads (mujoco: with --plant mujoco; lattice, tracking: the lattice's)
GAIT_SECTIONS = ("nmpc", "cpg", "planning", "rom", "mujoco", "lattice", "tracking")


@dataclass(frozen=True)
class GaitSettings:
    """Every setting the gait stages use, built once at the CLI edge (:meth:`load`) and passed down: nmpc
    (NMPCSettings), cpg (CPGSettings: the plan's schedule and joints, which simulate and export-gait
    regenerate), planning (bridge polygons, the lattice's path corridor), rom (the MuJoCo plant's ROM),
    mujoco (MujocoSettings, for the MuJoCo plant; else None), lattice (LatticeSettings) and tracking
    (TrackingSettings) of the lattice stage (None when not loaded); desc (RobotDescription, configs/cobra.yaml)
    and gaits (the gait presets, configs/gaits.yaml)."""

    nmpc: object
    cpg: object
    planning: object
    rom: object
    mujoco: object = None
    lattice: object = None
    tracking: object = None
    desc: object = None
    gaits: object = None

    @staticmethod
    def load(config=None, plant: str = "model", lattice: bool = False) -> GaitSettings:
        """From a --config file (a :class:`cobra_cli.config.ConfigFile`, a path, or None: configs/);
        ``lattice``: also the lattice stage's settings."""
        from cobra_cli.config import ConfigFile, config_file
        from cobra_cli.planning.settings import load_planning_settings
        from cobra_cli.robot.cpg import load_cpg_settings
        from cobra_cli.robot.description import load_description
        from cobra_cli.robot.gaits import load_gaits
        from cobra_cli.robot.rom import load_rom_settings

        check_plant(plant)
        cf = config if isinstance(config, ConfigFile) else config_file(config, "plan", GAIT_SECTIONS, flat="nmpc")
        mujoco = lat = trk = None
        if plant == "mujoco":
            from cobra_cli.sim.mjcf import load_mujoco_settings

            mujoco = load_mujoco_settings(cf.path_for("mujoco"))
        if lattice:
            from cobra_cli.control.lattice_loop import load_tracking_settings
            from cobra_cli.planning.lattice.settings import load_lattice_settings

            lat, trk = load_lattice_settings(cf.path_for("lattice")), load_tracking_settings(cf.path_for("tracking"))
        desc = load_description()
        return GaitSettings(load_nmpc_settings(cf.path_for("nmpc")), load_cpg_settings(cf.path_for("cpg")),
                            load_planning_settings(cf.path_for("planning")), load_rom_settings(cf.path_for("rom")),
                            mujoco, lat, trk, desc, load_gaits(desc=desc))


def gait_stage(world, record, gs: GaitSettings, plant: str = "model", progress: bool = True):
    """Run the NMPC closed loop along ``record``'s nominal path inside its corridor with the settings ``gs``.

    Returns (new PlanRecord with status "reached"/"failed" and the sections of :func:`result_sections`,
    the GaitPlanResult)."""
    check_plant(plant)
    s = gs.nmpc
    desc = gs.desc
    cs = gs.cpg
    polys = as_polygons(record.corridor)
    # the solver is built for this corridor's largest polygon (fewer padded rows, a faster QP)
    # (bridge polygons, planning/bridge.py: up to bridge_max_sides)
    k = max(len(p.b) for p in polys)
    s = replace(s, max_polygon_sides=max(k, s.bridge_max_sides) if s.bridge_polygon else k)
    mpc = NMPC(desc, cs, s)
    res = run_closed_loop(world, record.nominal_path, polys, s, desc, cs, plant=plant, progress=progress, nmpc=mpc,
                          planning=gs.planning, rom_settings=gs.rom, mujoco_settings=gs.mujoco)
    rec = record.with_status(res.status, gait_s=res.metrics["plan_wall_s"])
    for name, val in result_sections(res, desc.n_joints, cs.rate_hz).items():
        rec = rec.with_section(name, val)
    rec = rec.with_section(
        "gait_plan",
        {"plant": plant, "ground_rule": s.model.ground_rule, "solver": s.solver, "formulation": s.formulation,
         "reason": res.reason},
    )
    return rec, res


def _attempt_summary(label, record, res) -> dict:
    m = res.metrics
    from cobra_cli.planning.geometry import path_length

    return {
        "path": label,
        "path_length_m": path_length(np.asarray(record.nominal_path, float)),
        "corridor_polygons": len(record.corridor or ()),
        **{k: m.get(k) for k in ("reached", "final_distance_m", "corridor_violation_max_m", "traverse_time_s",
                                 "plan_wall_s")},
    }


def _rank(res, tol: float) -> tuple:
    """Sort key of an attempt (smaller is better): within the violation, reached, violation, distance."""
    m = res.metrics
    reached = bool(m.get("reached"))
    viol = float(m.get("corridor_violation_max_m") or 0.0)
    return (not (reached and viol <= tol), not reached, viol if reached else 0.0, float(m.get("final_distance_m")))


def gait_stage_with_fallback(world, record, settings, config: GaitSettings, plant: str = "model",
                             progress: bool = True):
    """:func:`gait_stage` along ``record``'s path, then, while no attempt has reached the goal with the box
    within ``settings.gait_fallback_violation_m`` of the corridor, along the A* paths of
    ``settings.gait_fallback_paths`` ((preferred clearance m, weight) pairs, configs/planning.yaml).

    Only for A* paths (not a prescribed corridor nor an OMPL path). Returns (record of the best attempt
    with a "gait_attempts" section listing every attempt in order, and metrics.plan_wall_s the total wall
    time of all attempts; its GaitPlanResult)."""
    from cobra_cli.planning.pipeline import plan_corridor, plan_path

    tol = settings.gait_fallback_violation_m
    rec, res = gait_stage(world, record, config, plant=plant, progress=progress)
    attempts = [(rec, res)]
    summary = [_attempt_summary("shortest" if settings.astar_clearance_weight == 0 else
                                [settings.astar_preferred_clearance_m, settings.astar_clearance_weight], rec, res)]
    if record.planner == "astar":
        for pref, weight in settings.gait_fallback_paths:
            best = min((r for _, r in attempts), key=lambda r: _rank(r, tol))
            if not _rank(best, tol)[0]:
                break  # reached within the violation
            s2 = replace(settings, astar_preferred_clearance_m=float(pref), astar_clearance_weight=float(weight))
            alt = plan_corridor(world, plan_path(world, s2, "astar"), s2)
            if alt.status != "corridor" or any(np.array_equal(r.nominal_path, alt.nominal_path) for r, _ in attempts):
                continue
            m = best.metrics
            log.warning(
                "gait plan %s (%.2f m from the goal, box up to %.3f m out of the corridor); planning again along "
                "a path keeping up to %.2f m from the obstacles (weight %g)",
                "reached the goal" if m.get("reached") else "failed", m.get("final_distance_m"),
                m.get("corridor_violation_max_m") or 0.0, pref, weight,
            )
            r2, res2 = gait_stage(world, alt, config, plant=plant, progress=progress)
            attempts.append((r2, res2))
            summary.append(_attempt_summary([float(pref), float(weight)], r2, res2))
    k = min(range(len(attempts)), key=lambda i: _rank(attempts[i][1], tol))
    rec, res = attempts[k]
    if len(attempts) > 1:
        total = float(sum(a["plan_wall_s"] for a in summary))
        rec = rec.with_section("metrics", {**rec.sections["metrics"], "plan_wall_s": total})
        rec = rec.with_section("gait_attempts", [{**a, "kept": i == k} for i, a in enumerate(summary)])
    return rec, res
