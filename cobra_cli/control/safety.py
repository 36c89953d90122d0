"""The closed loops' safety check of a command: the box over the next ``safety_check_s`` under the new
schedule, predicted with the exact body model (eq. 9 with the exact eq. 7 threshold, not the
optimiser's smoothed one) from the plant's observed state. A command predicted to take the box further
out of the corridor than it is now is re-solved with a larger margin; if it still is, the schedule in
force is kept when it is predicted to do better."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cobra_cli.control.command import Command, hold_idle_yaw_phases
from cobra_cli.control.nmpc import NMPCSettings
from cobra_cli.control.plant import Plant, model_chunk
from cobra_cli.planning.corridor_queries import Polygon, corridor_excess
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule
from cobra_cli.robot.rom import body_box_corners

#: how much further out (m) than now a prediction may go before the check acts
TOL_M = 1e-4


@dataclass
class SafetyCounts:
    """plan.json metrics.safety_check: commands re-solved, re-solves that were taken, schedules kept."""

    flagged: int = 0
    resolved: int = 0
    kept: int = 0

    def as_dict(self) -> dict:
        return {"flagged": int(self.flagged), "resolved": int(self.resolved), "kept": int(self.kept)}


def predicted_excess(pl: Plant, model: BodyModel, sched: CPGSchedule, x0: np.ndarray, psi: float, seconds: float,
                     polys: list[Polygon]) -> float:
    """The box over the next ``seconds`` under ``sched`` from CPG state x0, predicted with the exact model
    (:func:`cobra_cli.control.plant.model_chunk`) from the plant's observed CoM, level heading psi and
    joints: :func:`corridor_excess` of its corners (<= 0: inside the corridor throughout). For the model
    plant the prediction is the plant's own motion."""
    dt = pl.cpg.dt
    k0 = int(round(pl.t / dt))
    n = max(1, int(round(seconds / dt)))
    r = model_chunk(model, pl.cpg, x0, pl.q, pl.com, psi, pl.t, sched.step_inputs(k0 + n, dt)[k0:])
    return corridor_excess(polys, body_box_corners(r["com"], r["heading"], r["Delta"], r["bc"], pl.desc.radius))


def safety_check(cmd: Command, pl: Plant, model: BodyModel, sched: CPGSchedule | None, g_prev: np.ndarray, psi: float,
                 polys: list[Polygon], corners: np.ndarray, s: NMPCSettings,
                 resolve: Callable[[float, np.ndarray], object], shape: Callable[[np.ndarray], Command],
                 counts: SafetyCounts, max_resolves: int) -> Command:
    """The command to send instead of ``cmd`` (module docstring). ``sched``: the schedule in force (None
    before the first); g_prev: its gait numbers; corners (4, 2): the observed box; ``resolve(margin_extra,
    first_start)`` -> an NMPC solution with the corridor margin raised by margin_extra (m);
    ``shape(g)`` -> the Command of gait numbers g (command.shape_command); at most ``max_resolves``
    re-solves. Counts into ``counts``."""
    horizon = s.safety_check_s
    e_now = max(corridor_excess(polys, corners), 0.0)
    ex = predicted_excess(pl, model, cmd.schedule, cmd.x0, psi, horizon, polys)
    extra, n_try = 0.0, 0
    while ex > e_now + TOL_M and n_try < max_resolves:
        n_try += 1
        extra += ex - e_now + s.corridor_margin_m
        sol = resolve(extra, cmd.g)
        if not sol.ok:
            continue
        c2 = shape(hold_idle_yaw_phases(sol.g, g_prev, s.yaw_idle_rad))
        ex2 = predicted_excess(pl, model, c2.schedule, c2.x0, psi, horizon, polys)
        if ex2 < ex:
            cmd, ex = c2, ex2
            counts.resolved += 1
    if (ex > e_now + TOL_M and sched is not None
            and predicted_excess(pl, model, sched, pl.x, psi, horizon, polys) < ex):
        cmd = Command(g_prev, sched, pl.x, 0)
        counts.kept += 1
    counts.flagged += n_try > 0
    return cmd
