"""The ``cobra`` command line: a thin typer shell that loads, calls a pipeline stage, and writes.

Errors go through one handler (:func:`main`): a :class:`~cobra_cli.errors.CobraError` becomes one
line ``error: ...`` on stderr and its exit code (2 invalid input, 1 could not plan), and so does a
usage error of typer's (exit 2); nothing else is printed, outputs are checked before any work
(:func:`cobra_cli.io.check_output`) and only ever written atomically.
"""

from __future__ import annotations

import logging
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from cobra_cli.errors import CobraError

app = typer.Typer(
    help="COBRA snake-robot gait planner: map -> path -> corridor -> NMPC gait plan -> simulation -> export.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
log = logging.getLogger("cobra")


class Planner(StrEnum):
    astar = "astar"
    rrtconnect = "rrtconnect"
    rrtstar = "rrtstar"
    informedrrtstar = "informedrrtstar"
    bitstar = "bitstar"
    prmstar = "prmstar"
    lattice = "lattice"  # body-aware: a lattice of gait primitives (planning/lattice/)


class Until(StrEnum):
    path = "path"
    corridor = "corridor"
    gait = "gait"


#: --plant of `cobra plan` and --engine of `cobra simulate` / `cobra batch`: the same names (a plan made
#: on a plant replays on the engine of the same name, control/plant.py, sim/engines.py)
MODEL_NAMES_HELP = "model (the NMPC's body model, exact contacts) or mujoco (the physics simulation)"


#: the --config sections `cobra plan` reads
PLAN_SECTIONS = ("planning", "world", "nmpc", "cpg", "rom", "mujoco", "lattice", "tracking")


class ExportFormat(StrEnum):
    csv = "csv"
    json = "json"
    ros2 = "ros2"
    rosbag = "rosbag"


class BagStorage(StrEnum):
    mcap = "mcap"
    sqlite3 = "sqlite3"


class Units(StrEnum):
    rad = "rad"
    deg = "deg"
    ticks = "ticks"


ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="YAML file overriding configs/ sections (same keys).")
]


@app.callback()
def _root(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log progress details to stderr.")] = False,
) -> None:
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )


# ---- world commands (check-map) -------------------------------------------------------------------
@app.command("check-map")
def check_map(
    maps: Annotated[list[Path], typer.Argument(help="Map files (YAML) to validate.", show_default=False)],
    clearance: Annotated[
        float | None,
        typer.Option(help="Robot clearance, m (default: configs/planning.yaml clearance_m)."),
    ] = None,
) -> None:
    """Validate maps and print a summary of each (bounds, obstacles by kind, free area, start and goal clearance, straight-line distance, and the room the straight 1.7 m body has at the start and at the goal).

    Every map is checked: each invalid one prints one line `error: FILE[:LINE]: field: what is wrong` on stderr; the exit code is 2 if any map was invalid, 0 if all are valid.
    """
    from cobra_cli.errors import InvalidInput
    from cobra_cli.planning.goal_pose import room_summary
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import (
        body_extent,
        load_map,
        load_world_settings,
        planning_clearance,
        summary,
    )

    c = planning_clearance() if clearance is None else clearance
    if not (c >= 0 and c < float("inf")):
        raise InvalidInput(f"--clearance: must be a finite number >= 0, got {c}")
    ext, planning, world_settings = body_extent(), load_planning_settings(), load_world_settings()
    bad = 0
    for i, path in enumerate(maps):
        try:
            world = load_map(path, clearance=c, settings=world_settings)
        except InvalidInput as exc:
            typer.echo(f"error: {exc}", err=True)
            bad += 1
            continue
        rooms = room_summary(world, planning, ext.front, ext.back)
        typer.echo(("\n" if i else "") + summary(world, clearance_m=c) + "\n" + rooms + "\n" + _body_path_line(world))
    if bad:
        raise typer.Exit(2)


def _primitive_table(cfg, engine: str = "model", lattice=None):  # noqa: ANN001, ANN202
    """The lattice planner's primitive table on ``engine`` from the --config file ``cfg`` (a ConfigFile:
    its cpg, rom, lattice and, for MuJoCo, mujoco sections; ``lattice``: LatticeSettings already loaded)
    with the robot of configs/cobra.yaml and the gaits of configs/gaits.yaml."""
    from cobra_cli.planning.lattice.settings import load_lattice_settings
    from cobra_cli.planning.lattice.table import load_primitive_table
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.rom import load_rom_settings

    mujoco = None
    if engine == "mujoco":
        from cobra_cli.sim.mjcf import load_mujoco_settings

        mujoco = load_mujoco_settings(cfg.path_for("mujoco"))
    desc = load_description()
    return load_primitive_table(desc, load_gaits(desc=desc), load_cpg_settings(cfg.path_for("cpg")),
                                load_rom_settings(cfg.path_for("rom")),
                                lattice or load_lattice_settings(cfg.path_for("lattice")), engine, mujoco)


def _body_path_line(world) -> str:  # noqa: ANN001
    """check-map's line: whether the lattice planner finds a path for the body's footprint."""
    from cobra_cli.config import config_file
    from cobra_cli.planning.lattice.search import search_lattice
    from cobra_cli.planning.lattice.settings import load_lattice_settings

    ls = load_lattice_settings()
    out = search_lattice(world, _primitive_table(config_file(None, "cobra check-map", ()), "model", ls), ls)
    if out.plan is not None:
        return (f"  body path  yes (lattice of gait primitives: {len(out.plan.gaits)} primitives, predicted "
                f"{out.plan.predicted_time_s:.1f} s; {out.expansions} expansions in {out.search_s:.2f} s)")
    return f"  body path  not found ({out.reason})"


# ---- end world commands ------------------------------------------------------------------------------

# ---- planning commands (plan) ---------------------------------------------------------------------------
@app.command("plan")
def plan(
    map_file: Annotated[Path, typer.Argument(metavar="MAP", help="Map file (YAML).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Output folder for plan.json and plan.png.")],
    until: Annotated[
        Until,
        typer.Option(help="Last stage to run: path, corridor, or gait (the NMPC closed loop)."),
    ] = Until.gait,
    planner: Annotated[Planner, typer.Option(help="Nominal CoM path planner.")] = Planner.astar,
    seed: Annotated[int | None, typer.Option(min=0, max=2**32 - 1, help="Random seed of the OMPL planners (same seed, same path).")] = None,
    time_limit: Annotated[
        float | None,
        typer.Option("--time-limit", min=0.001, help="OMPL planning time budget, s (default: configs/planning.yaml)."),
    ] = None,
    config: ConfigOpt = None,
    plant: Annotated[str, typer.Option(help=f"Gait-stage plant: {MODEL_NAMES_HELP}; `cobra simulate --engine` of the same name replays the plan.")] = "model",
    gif: Annotated[Path | None, typer.Option("--gif", help="Also write an animation of the gait plan (body, box, corridor): .gif, or .mp4 with ffmpeg.")] = None,
) -> None:
    """Plan MAP end to end: the nominal CoM path, the safety corridor around it, then the gait (CPG schedule and joint trajectory) that the NMPC closed loop finds to follow the path inside the corridor; write OUT/plan.json and OUT/plan.png.

    --until path or --until corridor stops after that stage. With --until gait (the default) the NMPC closed loop follows the path on the --plant model; if it fails along the shortest A* path, it is run again along paths that keep more clearance (configs/planning.yaml gait_fallback_paths) and the best attempt is kept (plan.json gait_attempts). plan.json then holds the trajectory, the CPG schedule, the joints and the metrics (reached, final_distance_m, corridor_violation_max_m); `cobra simulate` replays it and `cobra export-gait` writes its servo trajectory.

    Exit 2 for an invalid map or config, 1 (after writing plan.json with status "no_path") when no collision-free path exists.
    """
    from cobra_cli.errors import InvalidInput, PlanningFailed
    from cobra_cli.io import check_output, save_figure
    from cobra_cli.planning.corridor import start_body_segment
    from cobra_cli.planning.geometry import path_length
    from cobra_cli.planning.pipeline import NO_PATH_MESSAGE, plan_corridor, plan_path
    from cobra_cli.planning.planfile import write_plan
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.viz.plan_fig import plan_figure
    from cobra_cli.world.mapfile import body_extent, load_map

    if gif is not None and until is not Until.gait:
        raise InvalidInput("--gif: the animation shows the gait plan; it needs --until gait (the default)")
    check_output(out, folder=True)
    if gif is not None:
        check_output(gif, folder=False)
    from cobra_cli.config import config_file
    from cobra_cli.control.plant import check_plant
    from cobra_cli.world.mapfile import load_world_settings

    check_plant(plant)
    # every section is checked and loaded here, before any work, and reaches every stage that reads it
    cfg = config_file(config, "cobra plan", PLAN_SECTIONS, flat="planning")
    settings = load_planning_settings(cfg.path_for("planning"))
    gait_settings = None
    if until is Until.gait:
        from cobra_cli.control.stage import GaitSettings

        gait_settings = GaitSettings.load(cfg, plant, lattice=planner is Planner.lattice)
    world = load_map(map_file, clearance=settings.clearance_m, settings=load_world_settings(cfg.path_for("world")))
    lattice_kw = {}
    if planner is Planner.lattice:
        import time

        from cobra_cli.planning.lattice.settings import load_lattice_settings

        t0 = time.perf_counter()
        ls = gait_settings.lattice if gait_settings is not None else load_lattice_settings(cfg.path_for("lattice"))
        lattice_kw = {"lattice": ls, "table": _primitive_table(cfg, plant, ls), "engine": plant,
                      "table_s": time.perf_counter() - t0}
    record = plan_path(world, settings, planner.value, seed, time_limit, **lattice_kw)
    if until is not Until.path:
        record = plan_corridor(world, record, settings)
    if until is Until.gait and record.status == "corridor" and record.planner == "lattice":
        from cobra_cli.control.lattice_stage import lattice_plan_stage  # execute the lattice plan

        record, _gait = lattice_plan_stage(world, record, gait_settings, plant=plant)
    elif until is Until.gait and record.status == "corridor":
        from cobra_cli.control.stage import gait_stage_with_fallback

        record, _gait = gait_stage_with_fallback(world, record, settings, gait_settings, plant=plant)
    ext = body_extent()
    write_plan(out / "plan.json", record)
    save_figure(plan_figure(world, record, start_body_segment(world.start, ext.front, ext.back)), out / "plan.png")
    if gif is not None and "trajectory" in (record.sections or {}):
        from cobra_cli.io import atomic_path
        from cobra_cli.viz.plan_fig import plan_animation

        with atomic_path(gif) as tmp:
            try:
                plan_animation(world, record, tmp, gait_settings.desc)
            except (ValueError, FileNotFoundError, RuntimeError) as exc:
                raise InvalidInput(f"--gif: cannot write {gif}: {exc}") from None
    if record.status == "no_path":
        raise PlanningFailed(f"{map_file}: {record.message or NO_PATH_MESSAGE} (plan.json written with status no_path)")
    if record.status == "failed":  # the gait stage did not reach the goal
        m = record.sections.get("metrics", {})
        reason = record.sections.get("gait_plan", {}).get("reason", "")
        if "from the goal" not in reason:  # the time-limit reason already says how far
            reason += f"; {m.get('final_distance_m', float('nan')):.2f} m from the goal"
        raise PlanningFailed(f"{map_file}: gait plan failed: {reason}{_failed_solves(m)} (plan.json written)")
    n_poly = len(record.corridor or ())
    p = record.nominal_path
    typer.echo(
        f"{world.name}: {record.status}; path {path_length(p):.3f} m, {len(p)} waypoints ({record.planner})"
        + (f"; {n_poly} corridor polygons" if n_poly else "")
        + _failed_solves(record.sections.get("metrics", {}))
        + f"; wrote {out / 'plan.json'} and {out / 'plan.png'}"
        + (f" and {gif}" if gif is not None and "trajectory" in (record.sections or {}) else "")
    )


def _failed_solves(metrics: dict) -> str:
    """'; N of M NMPC solves failed (...)' when any did (each is logged with --verbose), else ''."""
    n = int(metrics.get("solver_failures") or 0)
    return (f"; {n} of {metrics.get('nmpc_solves', '?')} NMPC solves failed (the last good parameters kept; "
            "--verbose lists them)" if n else "")


# ---- end planning commands -------------------------------------------------------------------------------

# ---- lattice primitive table (lattice-table) ---------------------------------------------------------
@app.command("lattice-table")
def lattice_table_cmd(
    engine: Annotated[str, typer.Option(help=f"{MODEL_NAMES_HELP} (on flat ground).")] = "model",
    compare: Annotated[bool, typer.Option("--compare", help="Print the model and MuJoCo tables side by side with their differences.")] = False,
    switches: Annotated[bool, typer.Option("--switches", help="Also list the gait changes.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    config: ConfigOpt = None,
) -> None:
    """The lattice planner's primitive table (configs/lattice.yaml): per primitive its body-frame motion
    (dx, dy, dpsi) over one cycle, half a cycle, a start from rest or a gait change, its duration and its
    swept footprint's area; cached on disk per robot, gait, CPG and ROM configuration."""
    import json

    from cobra_cli.config import config_file
    from cobra_cli.planning.lattice.primitives import compare_tables
    from cobra_cli.sim.engines import check_engine

    check_engine(engine)
    cfg = config_file(config, "cobra lattice-table", ("lattice", "cpg", "rom", "mujoco"), flat="lattice")
    if compare:
        rows = compare_tables(_primitive_table(cfg, "model"), _primitive_table(cfg, "mujoco"))
        rows = [r for r in rows if switches or r["kind"] != "switch"]
        if json_out:
            typer.echo(json.dumps(rows, indent=1))
            return
        typer.echo(f"{'primitive':<26} {'model dx dy dpsi':>22} {'mujoco dx dy dpsi':>22} {'|d xy| m':>8} {'d psi':>7} {'fp diff':>7}")
        for r in rows:
            a, b = r["a"], r["b"]
            typer.echo(f"{r['name']:<26} {a[0]:7.3f}{a[1]:7.3f}{a[2]:8.3f} {b[0]:7.3f}{b[1]:7.3f}{b[2]:8.3f} "
                       f"{r['translation_diff_m']:8.3f} {r['heading_diff_rad']:+7.3f} {r['footprint_sym_diff']:7.2f}")
        d = [r["translation_diff_m"] for r in rows]
        typer.echo(f"median |d xy| {sorted(d)[len(d) // 2]:.3f} m, max {max(d):.3f} m; fp diff = symmetric difference "
                   "of the footprints over the model's area")
        return
    rows = [r for r in _primitive_table(cfg, engine).rows() if switches or r["kind"] != "switch"]
    if json_out:
        typer.echo(json.dumps(rows, indent=1))
        return
    typer.echo(f"{'primitive':<30} {'kind':<6} {'dx m':>7} {'dy m':>7} {'dpsi':>7} {'T s':>6} {'area m2':>7}")
    for r in rows:
        typer.echo(f"{r['name']:<30} {r['kind']:<6} {r['dx_m']:7.3f} {r['dy_m']:7.3f} {r['dpsi_rad']:7.3f} "
                   f"{r['duration_s']:6.2f} {r['footprint_area_m2']:7.3f}")


# ---- robot-model commands (gaits, simulate) ------------------------------------------------------------
@app.command("gaits")
def gaits_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="Print a JSON list instead of a table.")] = False,
    gaits_file: Annotated[
        Path | None, typer.Option("--gaits", help="Gait presets file (default configs/gaits.yaml).")
    ] = None,
) -> None:
    """List the gait presets with what the kinematic motion model predicts over one steady cycle:
    forward and lateral CoM displacement in the body frame (m), turn (rad), largest box half extents (m)."""
    import json

    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import gait_table, load_gaits
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import load_rom_settings
    from cobra_cli.sim.kinematic import load_sim_settings

    desc = load_description()
    rows = gait_table(load_gaits(gaits_file, desc=desc), MotionModel(desc, load_rom_settings()),
                      load_sim_settings().gait_warmup_cycles)
    if json_out:
        typer.echo(json.dumps(rows, indent=1))
        return
    typer.echo(f"{'gait':<15} {'f Hz':>5} {'fwd m':>7} {'lat m':>7} {'turn rad':>8}  {'box half extents m':<20} description")
    for r in rows:
        pc, b = r["per_cycle"], r["box_half_extents_m"]
        f = r["cpg"]["frequency"][0] / (2 * 3.141592653589793)
        typer.echo(
            f"{r['name']:<15} {f:5.2f} {pc['forward_m']:7.3f} {pc['lateral_m']:7.3f} {pc['turn_rad']:8.3f}  "
            f"{b[0]:.3f} {b[1]:.3f} {b[2]:.3f}    {r['description']}"
        )


@app.command("simulate")
def simulate_cmd(
    plan: Annotated[
        Path | None, typer.Argument(help="Plan file (JSON) to replay from its `cpg` schedule.", show_default=False)
    ] = None,
    gait: Annotated[str | None, typer.Option("--gait", help="Preset to run open loop (see `cobra gaits`).")] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Simulated time, s (gait default 10; plan: its own).")
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Output folder for sim.json and sim.png.")] = Path("out/sim"),
    engine: Annotated[str, typer.Option("--engine", help=(
        f"Simulation engine: {MODEL_NAMES_HELP}; a plan made on `cobra plan --plant` of the same name "
        "replays as it was planned."))] = "model",
    video: Annotated[Path | None, typer.Option("--video", help="Also write an animation (.gif, or .mp4 with ffmpeg).")] = None,
    start: Annotated[
        str | None, typer.Option("--start", help="Start pose 'x,y,yaw' (CoM, heading) for --gait; default 0,0,0.")
    ] = None,
    config: ConfigOpt = None,
) -> None:
    """Simulate a gait preset open loop from a straight start, or replay a plan's CPG schedule.
    Writes OUT/sim.json and OUT/sim.png. A replay is scored as the plan scored itself (sim.json
    `outcome`: reached, final_distance_m, traverse_time_s, corridor_violation_max_m) on this engine.
    --config sections read: cpg (give the plan's, as to export-gait), sim, rom, mujoco, nmpc (the model engine's model), world."""
    import dataclasses

    from cobra_cli.config import config_file
    from cobra_cli.errors import InvalidInput, check_duration
    from cobra_cli.io import atomic_path, check_output, save_figure
    from cobra_cli.planning.outcome import replay_outcome
    from cobra_cli.planning.replay import joints_from_plan
    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.engines import check_engine, joints_for_gait, simulate
    from cobra_cli.sim.kinematic import load_sim_settings
    from cobra_cli.sim.result import write_sim_json
    from cobra_cli.viz.sim_fig import sim_animation, sim_figure

    check_engine(engine)
    if (plan is None) == (gait is None):
        raise InvalidInput("give either a PLAN file or --gait NAME (not both)")
    cfg = config_file(config, "cobra simulate", ("cpg", "sim", "rom", "mujoco", "nmpc", "world"))
    sim_settings = load_sim_settings(cfg.path_for("sim"))
    cpg_settings, engine_kw = _simulate_settings(cfg, engine)
    if duration is not None:
        check_duration(duration, sim_settings.max_duration_s)
    check_output(out, folder=True)
    if video is not None:
        check_output(video, folder=False)
    desc = load_description()
    world = task = None
    if gait is not None:
        pose = (0.0, 0.0, 0.0)
        if start is not None:
            try:
                pose = tuple(float(v) for v in start.split(","))
            except ValueError:
                pose = ()
            if len(pose) != 3 or not all(abs(v) < float("inf") for v in pose):
                raise InvalidInput(f"--start: expected 'x,y,yaw' (three numbers), got '{start}'")
        from cobra_cli.robot.gaits import load_gaits

        joints = joints_for_gait(desc, gait, 10.0 if duration is None else duration, cpg_settings,
                                 load_gaits(desc=desc))
        source = f"gait {gait}"
    else:
        from cobra_cli.world.mapfile import load_world_settings

        replay = joints_from_plan(plan, desc, duration, cpg_settings=cpg_settings,
                                  world_settings=load_world_settings(cfg.path_for("world")))
        joints, pose, world, task = replay.joints, replay.start, replay.world, replay.task
        source = f"plan {plan}"
        if engine == "model":
            engine_kw = _plan_ground_rule(plan, engine_kw)
    result = simulate(engine, desc, joints, pose, world=world, **engine_kw)
    outcome = None if task is None else replay_outcome(result, task, desc.radius)
    result = dataclasses.replace(result, source=source, outcome=outcome)
    write_sim_json(out / "sim.json", result)
    save_figure(sim_figure(result, sim_settings.snapshots, world=world, task=task), out / "sim.png")
    if video is not None:
        with atomic_path(video) as tmp:
            try:
                sim_animation(result, tmp, world=world, task=task)
            except (ValueError, FileNotFoundError, RuntimeError) as exc:
                raise InvalidInput(f"--video: cannot write {video}: {exc}") from None
    s = result.summary()
    typer.echo(
        f"{result.engine}: {source}, {s['duration_s']:.2f} s simulated at {result.realtime_factor:.0f}x real time; "
        f"CoM moved {s['distance_m']:.3f} m (forward {s['forward_m']:.3f}, lateral {s['lateral_m']:.3f}), "
        f"turned {s['turn_rad']:.3f} rad; wrote {out / 'sim.json'}, {out / 'sim.png'}"
        + (f", {video}" if video is not None else "")
    )
    if outcome is not None:
        viol = outcome["corridor_violation_max_m"]
        hits = None if result.collisions is None else int((result.collisions > 0).sum())
        typer.echo(
            f"{result.engine}: {'reached' if outcome['reached'] else 'not reached'}, "
            f"{outcome['final_distance_m']:.3f} m from the goal (tolerance {outcome['goal_tolerance']:g} m)"
            + ("" if viol is None else f"; box out of the corridor by at most {viol:.3f} m")
            + ("" if hits is None else f"; {hits} samples with obstacle contact")
        )


def _simulate_settings(cfg, engine: str) -> tuple:
    """(CPGSettings, the engine's settings keywords) of `cobra simulate` from its --config file."""
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.rom import load_rom_settings

    if engine == "mujoco":
        from cobra_cli.sim.mjcf import load_mujoco_settings

        kw = {"settings": load_mujoco_settings(cfg.path_for("mujoco")), "rom_settings": load_rom_settings(cfg.path_for("rom"))}
    else:
        from cobra_cli.control.nmpc import load_nmpc_settings

        kw = {"settings": load_nmpc_settings(cfg.path_for("nmpc"))}
    return load_cpg_settings(cfg.path_for("cpg")), kw


def _plan_ground_rule(plan: Path, engine_kw: dict) -> dict:
    """The model engine replays a plan on the ground rule it was planned with (plan.json gait_plan.ground_rule),
    saying so in one line when the configured rule differs."""
    import dataclasses
    import json

    # the plan was validated by joints_from_plan; a plan without a gait_plan section has no rule recorded
    gp = json.loads(plan.read_text()).get("gait_plan")
    rule = gp.get("ground_rule") if isinstance(gp, dict) else None
    s = engine_kw["settings"]
    if rule not in ("plane", "hull") or rule == s.model.ground_rule:
        return engine_kw
    typer.echo(f"model: the plan was made with ground rule {rule}; replaying with it (configured: {s.model.ground_rule})",
               err=True)
    return {**engine_kw, "settings": dataclasses.replace(s, model=dataclasses.replace(s.model, ground_rule=rule))}


# ---- end robot-model commands ----------------------------------------------------------------------------

# ---- mujoco commands (mjcf, validate-rom) --------------------------------------------------------------
RobotOpt = Annotated[
    Path | None, typer.Option("--robot", help="Robot description file (default configs/cobra.yaml).")
]


@app.command("mjcf")
def mjcf_cmd(
    output: Annotated[Path, typer.Option("-o", "--output", help="MJCF file to write.")] = Path("cobra.xml"),
    map_file: Annotated[Path | None, typer.Option("--map", help="Map whose obstacles become walls.")] = None,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Write the MuJoCo model (MJCF) generated from the robot description, with the map's walls."""
    from cobra_cli.config import config_file
    from cobra_cli.io import check_output, write_text
    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.mjcf import build_model, load_mujoco_settings, mjcf_xml

    check_output(output, folder=False)
    desc = load_description(robot)
    cfg = config_file(config, "cobra mjcf", ("mujoco", "world"), flat="mujoco")
    settings = load_mujoco_settings(cfg.path_for("mujoco"))
    world = None
    if map_file is not None:
        from cobra_cli.world.mapfile import load_map, load_world_settings

        world = load_map(map_file, settings=load_world_settings(cfg.path_for("world")))
    model = build_model(desc, settings, world)  # compiles: refuses a model MuJoCo would not load
    write_text(output, mjcf_xml(desc, settings, world))
    typer.echo(
        f"wrote {output}: {desc.name}, {desc.n_links} links, {desc.n_joints} servos, "
        f"{model.ngeom - desc.n_links - 1} obstacle geoms, timestep {model.opt.timestep:g} s"
    )


@app.command("urdf")
def urdf_cmd(
    output: Annotated[Path, typer.Option("-o", "--output", help="URDF file to write.")] = Path("cobra.urdf"),
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Write the robot's URDF (links, J1..J11 with limits, inertias, geometry as in the MJCF, ros2_control)."""
    from cobra_cli.export.trajectory import load_export_settings
    from cobra_cli.io import check_output, write_text
    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.mjcf import load_mujoco_settings
    from cobra_cli.sim.urdf import check_urdf, urdf_xml

    check_output(output, folder=False)
    desc = load_description(robot)
    plugin = load_export_settings().ros2_control.hardware_plugin
    xml = urdf_xml(desc, load_mujoco_settings(config), plugin)
    check_urdf(xml, desc)  # MuJoCo's URDF import: refuses a file it would not load
    write_text(output, xml)
    typer.echo(f"wrote {output}: {desc.name}, {desc.n_links} links, {desc.n_joints} revolute joints, "
               f"{desc.total_mass:g} kg, ros2_control {plugin}")


@app.command("validate-rom")
def validate_rom_cmd(
    gait: Annotated[str | None, typer.Option("--gait", help="Gait preset (default: configs/mujoco.yaml).")] = None,
    duration: Annotated[float | None, typer.Option("--duration", help="Simulated time, s.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("out/validate"),
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Validate the reduced-order model against MuJoCo (the paper's evaluation): contact estimate
    (eq. 7), 0.1 s CoM predictions (eq. 9) and a whole-run open-loop prediction.
    Writes OUT/validation.json and figures. --config may hold `mujoco:`, `rom:`, `cpg:`, `sim:` and `nmpc:` (its model) sections."""
    from cobra_cli.config import config_file
    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.io import check_output
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.rom import load_rom_settings
    from cobra_cli.sim.kinematic import load_sim_settings
    from cobra_cli.sim.mjcf import load_mujoco_settings
    from cobra_cli.sim.validation import VALIDATION_SECTIONS, run_validation, write_validation
    from cobra_cli.viz.validation_fig import validation_figures

    check_output(out, folder=True)
    desc = load_description(robot)
    cfg = config_file(config, "cobra validate-rom", VALIDATION_SECTIONS, flat="mujoco")
    settings, rom_settings = load_mujoco_settings(cfg.path_for("mujoco")), load_rom_settings(cfg.path_for("rom"))
    cpg_settings, sim_settings = load_cpg_settings(cfg.path_for("cpg")), load_sim_settings(cfg.path_for("sim"))
    v = settings.validation
    report = run_validation(desc, gait or v.gait, v.duration_s if duration is None else duration, settings,
                            progress=sys.stderr.isatty(), rom_settings=rom_settings, cpg_settings=cpg_settings,
                            sim_settings=sim_settings, model_settings=load_nmpc_settings(cfg.path_for("nmpc")).model,
                            gaits=load_gaits(desc=desc))
    paths = write_validation(report, out) + validation_figures(report, out, settings, desc)
    j = report.to_json()
    cp, ol, sim = j["com_prediction"], j["open_loop"], j["simulation"]
    typer.echo(
        f"mujoco: {gait or v.gait}, {sim['duration_s']:.1f} s, CoM moved {sim['displacement_m']:.3f} m "
        f"({sim['realtime_factor']:.0f}x real time)\n"
        f"contact_agreement {j['contact_agreement']:.3f} ({j['contact_agreement_form']}); on MuJoCo's states "
        + ", ".join(f"{k.replace('_', ' ')} {a:.3f}" for k, a in j["contact_agreement_mujoco_states"].items())
        + f"\ncom_prediction ({cp['horizon_s']:g} s, {cp['joints']} joints) "
        f"median {1000 * cp['median_error_m']:.1f} mm, p95 {1000 * cp['p95_error_m']:.1f} mm, "
        f"median relative {cp['median_relative_error']:.3f}; open_loop final {ol['final_error_m']:.3f} m, "
        f"relative {ol['relative_error']:.3f}\nwrote " + ", ".join(str(p) for p in paths)
    )


# ---- end mujoco commands ---------------------------------------------------------------------------------

# ---- export commands (export-gait) ---------------------------------------------------------------------
@app.command("export-gait")
def export_gait_cmd(
    plan: Annotated[
        Path | None, typer.Argument(help="plan.json (format cobra-plan/1) with the gait's CPG schedule.")
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output file, or folder for rosbag (written atomically).")] = ...,
    fmt: Annotated[
        ExportFormat | None,
        typer.Option("--format", help="csv, json (cobra-gait/1), ros2 (JointTrajectory YAML) or rosbag (a rosbag2 "
                     "folder); default from -o's suffix."),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option(
            help="Sample rate, Hz. Default: the CPG's 200 Hz samples, exactly. Other rates: cubic Hermite "
            "interpolation through the CPG samples' exact positions and velocities."
        ),
    ] = None,
    units: Annotated[
        Units, typer.Option(help="rad, deg, or servo ticks (integers; ids, direction, offsets from configs/cobra.yaml).")
    ] = Units.rad,
    clamp: Annotated[
        bool,
        typer.Option(
            "--clamp", help="Clamp to the joint position and servo velocity limits (warns; recorded in JSON) instead of failing."
        ),
    ] = False,
    gait: Annotated[str | None, typer.Option(help="Export a preset gait (see configs/gaits.yaml) instead of a plan.")] = None,
    duration: Annotated[float | None, typer.Option(help="Duration of the preset gait, s (with --gait).")] = None,
    storage: Annotated[
        BagStorage | None, typer.Option(help="rosbag storage (default configs/export.yaml rosbag.storage: mcap).")
    ] = None,
    start_stamp: Annotated[
        float | None, typer.Option(help="rosbag: stamp of the plan's t = 0, s (default rosbag.start_stamp_s: 0).")
    ] = None,
    config: ConfigOpt = None,
) -> None:
    """Export the servo joint trajectory of a plan (or of a preset gait, started from rest).

    The trajectory is regenerated from the plan's CPG schedule with the planner's CPG code and must match the plan's recorded joints. A sample outside a joint's position limits or the servo velocity limit is an error (exit 1) unless --clamp; a missing, corrupt or other-format plan exits 2.
    """
    from cobra_cli.export.gait_export import export_gait, infer_format
    from cobra_cli.io import check_output, write_text

    if fmt is ExportFormat.rosbag:
        _export_rosbag(plan, out, rate, units, clamp, gait, duration, storage, start_stamp, config)
        return
    check_output(out, folder=False)
    cfg, settings, cpg_settings, desc, gaits = _export_settings(config, gait is not None)
    res = export_gait(
        plan=plan,
        gait=gait,
        duration_s=duration,
        fmt=fmt.value if fmt is not None else infer_format(out),
        rate_hz=rate,
        units=units.value,
        clamp_limits=clamp,
        settings=settings,
        cpg_settings=cpg_settings,
        desc=desc,
        gaits=gaits,
    )
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)
    write_text(out, res.text)
    st = res.servo
    typer.echo(f"{out}: {len(st.t)} samples x {len(st.joint_names)} joints, {st.t[-1]:.3f} s at "
               f"{st.metadata['rate_hz']:g} Hz, {st.units}")


def _export_settings(config, preset: bool) -> tuple:  # noqa: ANN001
    """export-gait's (ConfigFile, ExportSettings, CPGSettings, RobotDescription, gait presets or None) from
    its --config file: configs/export.yaml and cpg.yaml, or the file's ``export`` and ``cpg`` sections (a
    file without sections holds export settings; other commands' sections are theirs; an unknown one is
    refused: cobra_cli.config.config_file). The presets are read for a --gait export only."""
    from cobra_cli.config import config_file
    from cobra_cli.export.trajectory import load_export_settings
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits

    cfg = config_file(config, "cobra export-gait", ("export", "cpg"), flat="export")
    settings, cpg_settings = load_export_settings(cfg.path_for("export")), load_cpg_settings(cfg.path_for("cpg"))
    desc = load_description()
    return cfg, settings, cpg_settings, desc, load_gaits(desc=desc) if preset else None


def _export_rosbag(plan, out, rate, units, clamp, gait, duration, storage, start_stamp, config) -> None:
    from cobra_cli.export.gait_export import export_rosbag
    from cobra_cli.export.rosbag import check_bag_output
    from cobra_cli.sim.mjcf import load_mujoco_settings
    from cobra_cli.world.mapfile import load_world_settings

    check_bag_output(out)
    cfg, settings, cpg_settings, desc, gaits = _export_settings(config, gait is not None)
    res = export_rosbag(out, plan=plan, gait=gait, duration_s=duration, rate_hz=rate, units=units.value,
                        clamp_limits=clamp, storage=storage.value if storage is not None else None,
                        start_stamp_s=start_stamp, settings=settings, cpg_settings=cpg_settings, desc=desc,
                        gaits=gaits, mujoco_settings=load_mujoco_settings(cfg.path_for("mujoco")),
                        world_settings=load_world_settings(cfg.path_for("world")))
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)
    st = res.export.servo
    typer.echo(f"{out}: rosbag2 ({res.storage}), {sum(res.counts.values())} messages on {len(res.counts)} topics, "
               f"{len(st.t)} samples x {len(st.joint_names)} joints, {st.t[-1]:.3f} s at {st.metadata['rate_hz']:g} Hz")


# ---- end export commands ---------------------------------------------------------------------------------

# ---- batch commands (batch) ------------------------------------------------------------------------------
class MapKind(StrEnum):
    clutter = "clutter"
    corridor = "corridor"
    room_turn = "room-turn"
    gap = "gap"
    gap_wall = "gap-wall"
    corridor_entry = "corridor-entry"
    l_corridor = "l-corridor"
    slalom = "slalom"


class Difficulty(StrEnum):
    easy = "easy"
    moderate = "moderate"
    hard = "hard"


@app.command("generate-map")
def generate_map_cmd(
    kind: Annotated[MapKind, typer.Option("--kind", help="Map family.", show_default=False)],
    seed: Annotated[int, typer.Option("--seed", help="Random seed (same seed, same map).", min=0)],
    output: Annotated[Path, typer.Option("-o", "--output", help="Map file (YAML) to write.", show_default=False)],
    size: Annotated[
        float | None,
        typer.Option(help="Family size, m: clutter/gap/gap-wall map side, corridor length, room-turn room side."),
    ] = None,
    difficulty: Annotated[Difficulty, typer.Option(help="Difficulty level (configs/generate.yaml).")] = Difficulty.moderate,
    config: ConfigOpt = None,
    count: Annotated[
        int,
        typer.Option(
            min=1,
            help="Maps of seeds SEED .. SEED+COUNT-1; with COUNT > 1, -o is a folder (NAME.yaml in it) and a "
            "summary of the rejected draws and times per family is printed.",
        ),
    ] = 1,
) -> None:
    """Generate a valid map of a family (clutter, corridor, room-turn, gap, gap-wall, corridor-entry,
    l-corridor, slalom), reproducible by seed.

    The map is validated with the map loader before it is written (atomically); an invalid draw is
    retried with derived seeds a bounded number of times. The gap-wall, corridor-entry, l-corridor and
    slalom families keep a draw only when the straight body, as a rigid 1.9 m x 0.3 m box, can make the
    trip (an SE(2) check with OMPL; configs/generate.yaml body_check). Its name is KIND-DIFFICULTY-sSEED.
    """
    from cobra_cli.io import check_output
    from cobra_cli.world.generate import (
        generate_map,
        generation_summary,
        load_generate_settings,
        write_generated,
    )

    check_output(output, folder=count > 1)
    from cobra_cli.config import config_file

    cfg = config_file(config, "cobra generate-map", ("generate",), flat="generate")
    from cobra_cli.world.mapfile import load_world_settings

    settings = load_generate_settings(cfg.path_for("generate"))
    world_settings = load_world_settings(cfg.path_for("world"))
    made = []
    for s in range(seed, seed + count):
        gm = generate_map(kind.value, s, size=size, difficulty=difficulty.value, settings=settings,
                          world_settings=world_settings)
        path = output if count == 1 else output / f"{gm.name}.yaml"
        write_generated(gm, path)
        made.append(gm)
        w = gm.world
        typer.echo(
            f"{path}: {gm.name}: {len(w.obstacles)} obstacles, start ({w.start[0]:g}, {w.start[1]:g}), "
            f"goal ({w.goal[0]:g}, {w.goal[1]:g})"
        )
        box = "" if gm.body_check is None else (
            f" ({gm.body_rejects} by the rigid-box check; box path in {gm.body_check.iterations} iterations)"
        )
        typer.echo(f"  accepted after {gm.rejected} rejected draws{box}, {gm.seconds:.2f} s")
    if count > 1:
        typer.echo(generation_summary(made))


def plan_option_names() -> set[str]:
    """Long option names of ``cobra plan`` (e.g. ``--until``): what a batch may pass through."""
    from cobra_cli.errors import InvalidInput

    cmd = getattr(typer.main.get_command(app), "commands", {}).get("plan")
    if cmd is None:
        raise InvalidInput("batch: this cobra has no `plan` command to run")
    return {o for p in cmd.params for o in getattr(p, "opts", []) if o.startswith("--")}


@app.command("batch")
def batch_cmd(
    maps: Annotated[
        list[str],
        typer.Argument(
            metavar="MAPS_OR_GLOB", help="Map files, directories or glob patterns (quote them).", show_default=False
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="Output folder.", show_default=False)],
    workers: Annotated[
        int | None, typer.Option(help="Maps planned at once by the local executor (default: configs/batch.yaml).")
    ] = None,
    scheduler: Annotated[
        str, typer.Option(help="'local' (concurrent.futures) or a Dask scheduler address (tcp://host:8786).")
    ] = "local",
    engine: Annotated[
        str | None,
        typer.Option(help=f"Also replay each gait plan on this engine (`cobra simulate`: {MODEL_NAMES_HELP}); rows then report the simulated outcome."),
    ] = None,
    timeout: Annotated[float | None, typer.Option(help="Wall-clock limit per map, s (default: configs/batch.yaml).")] = None,
    repeats: Annotated[
        int,
        typer.Option(min=1, help="Runs per map: run 0 as written, the others from a jittered start (configs/batch.yaml)."),
    ] = 1,
    until: Annotated[Until | None, typer.Option(help="Last stage of each plan, passed to `cobra plan`.")] = None,
    planner: Annotated[Planner | None, typer.Option(help="Path planner, passed to `cobra plan`.")] = None,
    seed: Annotated[int | None, typer.Option(min=0, max=2**32 - 1, help="Planner seed, passed to `cobra plan`.")] = None,
    plan_config: Annotated[
        Path | None, typer.Option("--plan-config", help="Config file passed to `cobra plan --config`.")
    ] = None,
    plan_args: Annotated[
        str | None, typer.Option("--plan-args", help="Further `cobra plan` arguments, shell-quoted.")
    ] = None,
    config: ConfigOpt = None,
) -> None:
    """Run `cobra plan` on every map (one subprocess each), locally or on a Dask cluster.

    Writes OUT/results.csv (one row per run, sorted by map and run), OUT/summary.json (counts, success
    rate with a 95 % interval over maps, medians, per family) and OUT/batch.png; each map's plan goes to
    OUT/runs/NAME (repeat k: OUT/runs/NAME.runk, with the jittered map). A map that crashes or times out
    is a row with its error; the exit code is 0 whenever the batch ran.
    """
    from cobra_cli.batch.evaluate import PlanOptions, run_batch
    from cobra_cli.batch.runner import load_batch_settings
    from cobra_cli.config import config_file
    from cobra_cli.io import check_output

    if engine is not None:
        from cobra_cli.sim.engines import check_engine

        check_engine(engine)
    check_output(out, folder=True)
    settings = load_batch_settings(config_file(config, "cobra batch", ("batch",), flat="batch").path_for("batch"))
    if plan_config is not None:  # refused here, once, rather than by every map's `cobra plan`
        config_file(plan_config, "cobra plan", PLAN_SECTIONS, flat="planning")
    args = PlanOptions(
        until=until.value if until else None,
        planner=planner.value if planner else None,
        seed=seed,
        config=plan_config.resolve() if plan_config else None,
        extra=plan_args,
    ).args(known=plan_option_names())
    result = run_batch(
        maps,
        out,
        workers=workers,
        scheduler=scheduler,
        args=args,
        until=until.value if until else None,
        timeout_s=timeout,
        settings=settings,
        engine=engine,
        repeats=repeats,
    )
    s = result.summary
    counts = ", ".join(f"{k} {v}" for k, v in s["counts"].items())
    runs = f" x {s['repeats']} runs" if s["repeats"] > 1 else ""
    ci = s["success_rate_ci95"]
    ci_text = f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else ""
    typer.echo(
        f"{result.results_csv}: {s['maps']} maps{runs} ({counts}); success rate {s['success_rate']:.2f}{ci_text} "
        f"(status {'/'.join(s['success_statuses'])}); {s['batch']['wall_s']:.1f} s"
    )


# ---- end batch commands ----------------------------------------------------------------------------------


# typer's usage errors (unknown option, bad choice, missing argument): its click exception base class
_UsageErrorBase = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def main() -> None:
    """Console entry point: run the app, turning every error into one line and an exit code.

    Project errors (:class:`~cobra_cli.errors.CobraError`) give their own exit code (2 invalid input, 1
    could not plan); typer's usage errors (unknown option, bad choice, missing argument) exit 2 with
    ``error: COMMAND: what is wrong (see 'COMMAND --help')`` instead of typer's boxed usage message.
    """
    try:
        rv = app(standalone_mode=False, prog_name="cobra")
    except CobraError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except _UsageErrorBase as exc:
        if type(exc).__name__ != "NoArgsIsHelpError":  # that one has printed the help already
            ctx = getattr(exc, "ctx", None)
            where = f"{ctx.command_path}: " if ctx is not None else ""
            hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            typer.echo(f"error: {where}{' '.join(exc.format_message().split())}{hint}", err=True)
        sys.exit(exc.exit_code)
    except (KeyboardInterrupt, typer.Abort):
        rv = 130
    if rv == 130:  # typer turns Ctrl-C inside a command into exit code 130
        typer.echo("error: interrupted", err=True)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
