"""Registry of simulation engines: every engine maps a joint reference at the CPG rate to a SimResult.

    simulate(engine_name, desc, joints, start_pose, world=None, settings=None) -> SimResult

The names are those of the closed loop's plants (control/plant.py), so that a plan made on a plant
replays on the engine of the same name: ``model`` is the NMPC's body model in its exact form
(sim/body_engine.py: a plan made on the model plant replays there as it was planned); ``mujoco`` is the
physics engine of sim/mujoco_engine.py (imported lazily: it loads MuJoCo). ``settings``: the engine's
settings object, built by the caller (the model engine: NMPCSettings, for its ``model`` section).
"""

from __future__ import annotations

from collections.abc import Callable

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.sim.result import SimResult


def _mujoco(desc, joints, start_pose, world=None, settings=None, **kw) -> SimResult:
    try:
        from cobra_cli.sim.mujoco_engine import simulate_mujoco
    except ImportError as exc:
        raise InvalidInput(f"--engine mujoco: not available ({exc})") from None
    return simulate_mujoco(desc, joints, start_pose, world=world, settings=settings, **kw)


def _model(desc, joints, start_pose, world=None, settings=None, **kw) -> SimResult:
    from cobra_cli.sim.body_engine import simulate_body

    return simulate_body(desc, joints, start_pose, world=world, settings=settings, **kw)


ENGINES: dict[str, Callable[..., SimResult]] = {"model": _model, "mujoco": _mujoco}
#: names of earlier releases -> the name that replaces them (plants and engines share their names)
RENAMED = {"kinematic": "model", "body": "model", "motion": "model"}


def check_name(name: str, registry, kind: str, option: str) -> str:
    """``name`` if ``registry`` holds it; else InvalidInput (a renamed one says its new name). ``kind``:
    "engine" or "plant", for the message; the plant registry (control/plant.py) checks with it too."""
    if name in registry:
        return name
    if name in RENAMED:
        raise InvalidInput(f"{option}: {name!r} is now {RENAMED[name]!r} (one of {', '.join(registry)})")
    raise InvalidInput(f"{option}: unknown {kind} {name!r} (one of {', '.join(registry)})")


def check_engine(name: str, option: str = "--engine") -> str:
    """``name`` if it names an engine (:func:`check_name`)."""
    return check_name(name, ENGINES, "engine", option)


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
    fn = ENGINES[check_engine(engine_name)]
    return fn(desc, joints, start_pose, world=world, settings=settings, **kw)


def joints_for_gait(desc: RobotDescription, gait_name: str, duration: float, cpg_settings, gaits) -> JointTrajectory:
    """Joint reference of a preset run open loop for ``duration`` s from the straight body at rest: the
    CPG schedule :meth:`CPGSchedule.ramped_start` (phases locked from the start, amplitudes ramped in
    within the servo's velocity limit), the same one ``cobra export-gait --gait`` writes.
    cpg_settings: CPGSettings; gaits: the presets {name: Gait} (robot/gaits.py load_gaits)."""
    from cobra_cli.robot.cpg import CPG, CPGSchedule, run_schedule
    from cobra_cli.robot.gaits import get_gait

    g = get_gait(gait_name, gaits)
    settings = cpg_settings
    cpg = CPG(desc.n_joints, settings)
    joints, _ = run_schedule(cpg, CPGSchedule.ramped_start(g.params, settings), duration)
    return joints
