"""Registry of simulation engines: every engine maps a joint reference at the CPG rate to a SimResult.

    simulate(engine_name, desc, joints, start_pose, world=None, settings=None) -> SimResult

``kinematic`` integrates the no-slip motion model (sim/kinematic.py); ``mujoco`` is the physics engine
of sim/mujoco_engine.py (imported lazily: it loads MuJoCo); ``body`` is the NMPC's own plant model
(sim/body_engine.py: a plan replays there as it was planned). ``settings`` is passed to the engine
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


def _body(desc, joints, start_pose, world=None, settings=None, **kw) -> SimResult:
    from cobra_cli.sim.body_engine import simulate_body

    return simulate_body(desc, joints, start_pose, world=world, settings=settings, **kw)


ENGINES: dict[str, Callable[..., SimResult]] = {"kinematic": _kinematic, "mujoco": _mujoco, "body": _body}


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


def joints_for_gait(desc: RobotDescription, gait_name: str, duration: float, cpg_settings=None) -> JointTrajectory:
    """Joint reference of a preset run open loop for ``duration`` s from the straight body at rest: the
    CPG schedule :meth:`CPGSchedule.ramped_start` (phases locked from the start, amplitudes ramped in
    within the servo's velocity limit), the same one ``cobra export-gait --gait`` writes.
    cpg_settings: CPGSettings (None: configs/cpg.yaml)."""
    from cobra_cli.robot.cpg import CPG, CPGSchedule, load_cpg_settings, run_schedule
    from cobra_cli.robot.gaits import get_gait, load_gaits

    g = get_gait(gait_name, load_gaits(desc=desc))
    settings = cpg_settings or load_cpg_settings()
    cpg = CPG(desc.n_joints, settings)
    joints, _ = run_schedule(cpg, CPGSchedule.ramped_start(g.params, settings), duration)
    return joints
