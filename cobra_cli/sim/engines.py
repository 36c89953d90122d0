"""Registry of simulation engines: every engine maps a joint reference at the CPG rate to a SimResult.

    simulate(engine_name, desc, joints, start_pose, world=None, settings=None) -> SimResult

``kinematic`` integrates the no-slip motion model (sim/kinematic.py); ``mujoco`` is the physics engine
of sim/mujoco_engine.py (imported lazily: it loads MuJoCo). ``settings`` is passed to the engine
(its own settings dataclass, or None for the defaults of configs/).
"""

from __future__ import annotations

from collections.abc import Callable

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.sim.result import SimResult


def _kinematic(desc, joints, start_pose, world=None, settings=None, **kw) -> SimResult:
    from cobra_cli.sim.kinematic import simulate_kinematic

    return simulate_kinematic(desc, joints, start_pose, world=world, settings=settings, **kw)


def _mujoco(desc, joints, start_pose, world=None, settings=None, **kw) -> SimResult:
    try:
        from cobra_cli.sim.mujoco_engine import simulate_mujoco
    except ImportError as exc:
        raise InvalidInput(f"--engine mujoco: not available ({exc})") from None
    return simulate_mujoco(desc, joints, start_pose, world=world, settings=settings, **kw)


ENGINES: dict[str, Callable[..., SimResult]] = {"kinematic": _kinematic, "mujoco": _mujoco}


def register_engine(name: str, fn: Callable[..., SimResult]) -> None:
    ENGINES[name] = fn


def simulate(
    engine_name: str,
    desc: RobotDescription,
    joints: JointTrajectory,
    start_pose,
    world=None,
    settings=None,
    **kw,
) -> SimResult:
    """Run ``joints`` (the joint reference at the CPG rate) from ``start_pose`` (CoM x, y, heading)."""
    fn = ENGINES.get(engine_name)
    if fn is None:
        raise InvalidInput(f"--engine: unknown engine '{engine_name}' (engines: {', '.join(ENGINES)})")
    return fn(desc, joints, start_pose, world=world, settings=settings, **kw)


def joints_for_gait(desc: RobotDescription, gait_name: str, duration: float) -> JointTrajectory:
    """Joint reference of a preset run open loop for ``duration`` s from the straight body at rest: the
    CPG schedule :meth:`CPGSchedule.ramped_start` (phases locked from the start, amplitudes ramped in
    within the servo's velocity limit), the same one ``cobra export-gait --gait`` writes."""
    from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, run_schedule
    from cobra_cli.robot.gaits import get_gait, load_gaits

    g = get_gait(gait_name, load_gaits(desc=desc))
    settings = load_cpg_settings()
    cpg = CPG(desc.n_joints, settings)
    joints, _ = run_schedule(cpg, CPGSchedule.ramped_start(g.params, settings), duration)
    return joints


def _plan_array(cpg: dict, key: str, M: int, width: int, where: str):
    import numpy as np

    if key not in cpg:
        raise InvalidInput(f"{where}: cpg.{key}: missing")
    a = np.asarray(cpg[key], dtype=float)
    if a.ndim == 1 and a.shape[0] == width:
        a = np.broadcast_to(a, (M, width))
    if a.ndim == 2 and a.shape[1] == 1:
        a = np.broadcast_to(a, (M, width))
    if a.shape != (M, width) or not np.all(np.isfinite(a)):
        raise InvalidInput(f"{where}: cpg.{key}: expected {M} rows of {width} finite numbers")
    return a


def joints_from_plan(path, desc: RobotDescription, duration: float | None = None):
    """Regenerate a plan's joint reference from its ``cpg`` schedule with cpg.run_schedule.

    The plan (JSON) needs ``cpg: {t: [M], amplitude: [M x n], frequency: [M x n] (rad/s), phase:
    [M x (n-1)]}`` (a single row, or one number per row for frequency, is broadcast) and a start pose
    ``map.start`` [x, y, yaw] (CoM, heading). Duration: ``duration`` if given, else ``cpg.duration_s``
    (or ``duration_s`` at top level). Returns (JointTrajectory, start_pose, world or None); the world
    is loaded from ``map.file`` when that file exists.
    """
    import json
    from pathlib import Path

    import numpy as np

    from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, run_schedule

    p = Path(path)
    try:
        plan = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInput(f"{p}: plan file not found") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InvalidInput(f"{p}: not a JSON plan file: {exc}") from None
    if not isinstance(plan, dict):
        raise InvalidInput(f"{p}: expected a JSON object")
    cpg_rec = plan.get("cpg")
    if not isinstance(cpg_rec, dict):
        raise InvalidInput(f"{p}: cpg: the plan has no CPG schedule (plan with --until gait to make one)")
    n = desc.n_joints
    t = np.asarray(cpg_rec.get("t", []), dtype=float).reshape(-1)
    M = t.shape[0]
    if M == 0 or not np.all(np.isfinite(t)) or t[0] != 0 or np.any(np.diff(t) < 0):
        raise InvalidInput(f"{p}: cpg.t: expected non-decreasing times starting at 0")
    a = _plan_array(cpg_rec, "amplitude", M, n, str(p))
    w = _plan_array(cpg_rec, "frequency", M, n, str(p))
    ph = _plan_array(cpg_rec, "phase", M, n - 1, str(p))
    rec = plan.get("joints") if isinstance(plan.get("joints"), dict) else None
    dur = duration if duration is not None else cpg_rec.get("duration_s", plan.get("duration_s"))
    if dur is None and rec is not None and isinstance(rec.get("t"), list) and rec["t"]:
        dur = rec["t"][-1]
    if dur is None:
        raise InvalidInput(f"{p}: cpg.duration_s: missing (or give --duration)")
    try:
        dur = float(dur)
    except (TypeError, ValueError):
        raise InvalidInput(f"{p}: cpg.duration_s: expected a number, got {dur!r}") from None
    if not (0 < dur < float("inf")):
        raise InvalidInput(f"{p}: cpg.duration_s: must be > 0")
    m = plan.get("map") if isinstance(plan.get("map"), dict) else {}
    start = m.get("start")
    try:
        start = tuple(float(v) for v in start)
    except (TypeError, ValueError):
        start = ()
    if len(start) != 3 or not all(np.isfinite(start)):
        raise InvalidInput(f"{p}: map.start: expected [x, y, yaw]")
    world = None
    mf = m.get("file")
    if isinstance(mf, str):
        mp = Path(mf) if Path(mf).is_absolute() else (p.parent / mf if (p.parent / mf).exists() else Path(mf))
        if mp.exists():
            from cobra_cli.world.mapfile import load_map

            world = load_map(mp)
    cpg = CPG(n, load_cpg_settings())
    sched = CPGSchedule(t=t, U=np.hstack([a, w, ph]))
    joints, _ = run_schedule(cpg, sched, dur)
    if rec is not None:  # the plan's own record of the joints: say so if the schedule does not reproduce it
        try:
            q_rec = np.asarray(rec["q"], dtype=float)
            k = min(len(q_rec), len(joints.q))
            err = float(np.max(np.abs(q_rec[:k] - joints.q[:k]))) if k else 0.0
        except (KeyError, TypeError, ValueError):
            err = float("nan")
        if not err <= 1e-6:
            import logging

            logging.getLogger("cobra").warning(
                "%s: joints: the cpg schedule regenerates them only to %.3g rad; simulating the schedule", p, err
            )
    return joints, start, world
