"""Receding-horizon closed loop: read the plant state, solve the NMPC, send the parameters to the CPG,
advance the plant, repeat until the CoM is within the goal tolerance or the time limit.

The default plant is the NMPC's body model in its exact form at the CPG rate (control/plant.py
``model``); the optimiser uses the same model with smoothed contacts. A solver failure keeps the last
good parameters (or the hold gait before any), is logged and counted; after ``max_failures``
consecutive failures the run stops with status "failed".

Active polygon: the furthest corridor polygon holding the whole box (planning/corridor_queries.py
holding_polygons); the NMPC's next-polygon term (nmpc.py) steers the box toward the polygon after it.
With ``bridge_polygon``, a convex polygon inside the corridor's union that holds the box now, grown
toward the look-ahead point, is tried first (planning/bridge.py). Heading reference
(corridor_queries.reference_heading): when the box at its present heading would fit no polygon with the
CoM anywhere within the goal tolerance, the NMPC is given the heading at which it fits best there (or
the map's goal heading); otherwise, with ``transition_heading``, when the box at its present heading fits
the next polygon nowhere along the nominal path, the heading at which it fits there best. The box's
present excess over the active polygon goes to the NMPC (``v0``), whose first steps allow it
(nmpc.margin_schedule). Each new parameter set is shaped and sent as a rate-limited ramp
(control/command.py) and checked against the exact model (control/safety.py).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from cobra_cli.control.command import hold_idle_yaw_phases, shape_command
from cobra_cli.control.nmpc import N_GAIT, NMPC, NMPCSettings, gait_vectors
from cobra_cli.control.plant import Plant, make_plant, observed_corners, stop_at_goal
from cobra_cli.control.safety import SafetyCounts, safety_check
from cobra_cli.planning.corridor_queries import (
    Polygon,
    as_polygons,
    box_violation_max,
    bridge_for,
    corner_excess,
    holding_polygons,
    lookahead_point,
    reference_heading,
    transition_heading,
)
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule, CPGSettings
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import body_box_corners

log = logging.getLogger("cobra.control")


# ---- result ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitPlanResult:
    """Closed-loop gait plan.

    t (T,), com (T, 3), heading (T,), box_half_extents (T, 3), box_center (T, 2) (the box's centre in
    CoM-frame coordinates: the box is not centred on the CoM), corridor_index (T,) at the plant rate
    decimated by ``traj_decimation`` (:func:`decimation_index`: the last sample, the state scored by
    the metrics, is always kept); schedule: the CPG inputs actually sent; joints_t (J,), joints_q (J, n)
    at the CPG rate; solve_ms (S,) per NMPC solve; gait_numbers (S, 6) chosen (nmpc.GAIT_NAMES); metrics
    the plan.json metrics (:meth:`LoopCounters.metrics`)."""

    status: str
    reason: str
    t: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    box_half_extents: np.ndarray
    box_center: np.ndarray
    corridor_index: np.ndarray
    schedule: CPGSchedule
    joints_t: np.ndarray
    joints_q: np.ndarray
    joint_names: list[str]
    solve_ms: np.ndarray
    gait_numbers: np.ndarray
    metrics: dict = field(default_factory=dict)


@dataclass
class LoopCounters:
    """What a closed loop counts (plan.json metrics)."""

    solve_ms: list[float] = field(default_factory=list)  # per NMPC solve, its re-solves included
    solver_failures: int = 0
    recoveries: int = 0  # infeasible solves accepted because they reduce the violation
    heading_reference_solves: int = 0  # solves with the heading reference on
    bridge_polygon_solves: int = 0  # solves whose box constraint was a bridge polygon
    bridge_ms: list[float] = field(default_factory=list)  # time to build each bridge polygon (not in solve_ms)
    servo_amplitude_reductions: int = 0  # commands scaled down by send_within_limits
    safety: SafetyCounts = field(default_factory=SafetyCounts)

    def metrics(self, reached: bool, final_distance_m: float, violation_m: float, wall_s: float,
                traverse_s: float, bridge: bool = True) -> dict:
        """The plan.json metrics, in their order (``bridge``: with the bridge polygon entries)."""
        sm = np.asarray(self.solve_ms, float)
        m = {
            "reached": bool(reached),
            "final_distance_m": float(final_distance_m),
            "corridor_violation_max_m": float(violation_m),
            "nmpc_solve_ms": solve_ms_summary(sm),
            "nmpc_solves": int(sm.size),
            "solver_failures": int(self.solver_failures),
            "nmpc_recoveries": int(self.recoveries),
        }
        if bridge:
            bm = self.bridge_ms
            m |= {
                "heading_reference_solves": int(self.heading_reference_solves),
                "bridge_polygon_solves": int(self.bridge_polygon_solves),
                "bridge_polygon_ms": {"median": float(np.median(bm)) if bm else 0.0,
                                      "max": float(np.max(bm)) if bm else 0.0},
            }
        return m | {
            "servo_amplitude_reductions": int(self.servo_amplitude_reductions),
            "safety_check": self.safety.as_dict(),
            "plan_wall_s": float(wall_s),
            "traverse_time_s": float(traverse_s),
        }


class SampleLog:
    """The plant's samples of a run (t, com, heading, Delta, box centre, q) and the active polygon of each."""

    def __init__(self, pl: Plant):
        self.logs = {"t": [pl.t], "com": [[*pl.com, pl.height]], "heading": [pl.heading], "Delta": [pl.Delta],
                     "bc": [np.zeros(3)], "q": [pl.q.copy()], "idx": []}

    def extend(self, samples, keep: int, idx: int) -> None:
        for key, arr in zip(("t", "com", "heading", "Delta", "bc", "q"), samples, strict=True):
            self.logs[key].extend(arr[:keep])
        self.logs["idx"].extend([idx] * keep)


def log_arrays(logs: dict) -> tuple[np.ndarray, ...]:
    """(t, com, heading, Delta, box centre, corridor index) of a loop's per-sample logs as arrays (the
    corridor index of the first sample repeats the first logged one)."""
    idx = np.asarray([logs["idx"][0] if logs["idx"] else 0] + logs["idx"], int)
    return (np.asarray(logs["t"]), np.asarray(logs["com"]), np.asarray(logs["heading"]),
            np.asarray(logs["Delta"]), np.asarray(logs["bc"]), idx)


def solve_ms_summary(sm: np.ndarray) -> dict:
    """Median, p95 and max of the solve times sm (ms); zeros when there were none."""
    if not sm.size:
        return {"median": 0.0, "p95": 0.0, "max": 0.0}
    return {"median": float(np.median(sm)), "p95": float(np.percentile(sm, 95)), "max": float(np.max(sm))}


def decimation_index(n: int, k: int) -> np.ndarray:
    """Indices of every k-th of n samples and of the last one (the state the metrics score)."""
    idx = np.arange(0, n, max(1, int(k)))
    return idx if idx.size and idx[-1] == n - 1 else np.append(idx, n - 1)


def loop_result(status: str, reason: str, logs: dict, sched: CPGSchedule | None, u: np.ndarray, gait_log: list,
                solve_ms, metrics: dict, desc: RobotDescription, traj_decimation: int) -> GaitPlanResult:
    """The GaitPlanResult of a finished run from its logs."""
    T, com, hd, De, bc, idx_all = log_arrays(logs)
    if sched is None:
        sched = CPGSchedule(np.array([0.0]), u[None, :])
    sl = decimation_index(len(T), traj_decimation)
    return GaitPlanResult(
        status=status, reason=reason, t=T[sl], com=com[sl], heading=hd[sl], box_half_extents=De[sl],
        box_center=bc[sl, :2], corridor_index=idx_all[sl], schedule=sched, joints_t=T,
        joints_q=np.asarray(logs["q"]), joint_names=desc.joint_names, solve_ms=np.asarray(solve_ms, float),
        gait_numbers=np.asarray(gait_log).reshape(-1, N_GAIT), metrics=metrics)


def loop_time_limit(s: NMPCSettings, path: np.ndarray) -> float:
    """Simulated-time budget of one run (s): time_limit_s, or time_limit_per_m_s per metre of the nominal
    path (M, 2) where that is more."""
    from cobra_cli.planning.geometry import path_length

    return max(float(s.time_limit_s), float(s.time_limit_per_m_s) * path_length(np.asarray(path, float).reshape(-1, 2)))


# ---- the loop -------------------------------------------------------------------------------------------
@dataclass
class Task:
    """What a run is given and does not change: the corridor, the nominal path, the goal, the solver."""

    polys: list[Polygon]
    path: np.ndarray
    goal: np.ndarray
    tol: float
    goal_heading: float | None
    bounds: object
    T_lim: float
    s: NMPCSettings
    desc: RobotDescription
    cs: CPGSettings
    mpc: NMPC
    model: BodyModel
    union: object = None  # the corridor's union (bridge polygons), or None
    planning: object = None  # PlanningSettings of the bridge polygons


@dataclass
class LoopState:
    """What the loop changes from one update to the next."""

    g_last: np.ndarray  # the command in force (gait numbers)
    u: np.ndarray  # the CPG input row in force
    good: bool = False  # a solve has succeeded
    consecutive: int = 0  # failed solves in a row
    sched: CPGSchedule | None = None  # what is actually sent: each update as a rate-limited ramp
    gait_log: list = field(default_factory=list)
    counters: LoopCounters = field(default_factory=LoopCounters)
    status: str = "failed"
    reason: str = "time limit"


@dataclass
class Solve:
    """One update's solve: the active polygon, the bridge polygon used (or None), the solution, and what a
    re-solve of the safety check needs."""

    idx: int
    active: Polygon | None
    sol: object
    corners: np.ndarray
    obs: tuple
    kw: dict
    starts: list
    g_prev: np.ndarray
    psi: float


def _finished(task: Task, st: LoopState, pl: Plant) -> bool:
    """Set the status and return True when the goal is reached or the time limit spent."""
    dist = float(np.linalg.norm(task.goal - pl.com))
    if dist <= task.tol:
        st.status, st.reason = "reached", ""
        return True
    if pl.t >= task.T_lim - 1e-9:
        st.status, st.reason = "failed", f"time limit {task.T_lim:.1f} s reached, {dist:.2f} m from the goal"
        return True
    return False


def _solve_in(task: Task, i: int, corners: np.ndarray, obs: tuple, g_prev: np.ndarray, starts: list,
              margin_extra: float = 0.0, active: Polygon | None = None, **kw):
    """The NMPC solve with polygon i active (the next one for its next-polygon term) from the observed
    ``obs`` = (CPG state, CoM, level heading, P_des); v0 = the present box's excess over the active
    polygon. ``active``: constrain the box by this polygon instead of polygon i (a bridge polygon)."""
    polys = task.polys
    Pn = polys[min(i + 1, len(polys) - 1)]
    P = polys[i] if active is None else active
    v0 = float(np.max(corner_excess(P, corners)))
    return task.mpc.solve(*obs, P.A, P.b, g_prev, starts, A_next=Pn.A, b_next=Pn.b, v0=v0,
                          margin_extra=margin_extra, **kw)


def _solve(task: Task, st: LoopState, pl: Plant) -> Solve:
    """The NMPC solve from the observed state: starts, references, active polygon (bridge polygon first)."""
    s, polys, c = task.s, task.polys, st.counters
    dist = float(np.linalg.norm(task.goal - pl.com))
    half = np.asarray(pl.Delta[:2]) + task.desc.radius  # the box the corridor holds (body_box_corners)
    corners = observed_corners(pl)
    cands = holding_polygons(polys, corners, pl.com)
    p_des = (task.goal if dist <= s.lookahead_m or len(task.path) < 2
             else lookahead_point(task.path, pl.com, s.lookahead_m))
    nsol = len(c.solve_ms)
    starts = [st.g_last] if st.good else []
    if not st.good or st.consecutive > 0 or (s.multistart_every > 0 and nsol % s.multistart_every == 0):
        starts += [np.asarray(v, float) for v in s.presets.values()]
    if not starts:
        starts = [np.asarray(s.hold, float)]
    psi = pl.level_psi(st.u)
    psi_ref = None if s.w_heading <= 0 else reference_heading(
        polys, task.goal, half, pl.heading, s.corridor_margin_m, task.goal_heading, task.tol)
    if psi_ref is None and s.transition_heading:
        psi_ref = transition_heading(polys, cands[0], task.path, half, pl.heading, s.corridor_margin_m)
    c.heading_reference_solves += psi_ref is not None
    g_prev = st.g_last  # the command in force
    obs, kw = (pl.x, pl.com, psi, p_des), {"u_cur": st.u, "psi_des": psi_ref}
    tries = [(cands[0], None)]
    if task.union is not None:
        t_b = time.perf_counter()
        B = bridge_for(task.union, corners, p_des, task.bounds, task.planning, task.mpc.K, s.bridge_grow_m)
        c.bridge_ms.append(1e3 * (time.perf_counter() - t_b))
        if B is not None:  # then the static polygon only if it holds the box (else its v0 is large)
            tries = [(cands[0], B)] + [(i, None) for i, _ in tries
                                       if np.max(corner_excess(polys[i], corners)) <= 1e-3][:1]
    first, ms = None, 0.0
    for idx, act in tries:
        sol = _solve_in(task, idx, corners, obs, g_prev, starts, active=act, **kw)
        ms += sol.solve_ms
        if sol.ok and not sol.status.startswith("recovery"):
            break
        first = first or (idx, act, sol)
    else:
        idx, act, sol = first
    c.bridge_polygon_solves += act is not None
    c.solve_ms.append(ms)
    return Solve(idx, act, sol, corners, obs, kw, starts, g_prev, psi)


def _accept(task: Task, st: LoopState, sv: Solve) -> bool:
    """Take the solution or count its failure; False when the run stops (too many failures in a row)."""
    sol, c = sv.sol, st.counters
    if sol.ok:
        st.g_last, st.good, st.consecutive = hold_idle_yaw_phases(sol.g, st.g_last, task.s.yaw_idle_rad), True, 0
        c.recoveries += sol.status.startswith("recovery")
        return True
    st.consecutive += 1
    c.solver_failures += 1
    log.info("NMPC solve %d failed (%s); keeping the last good parameters", len(c.solve_ms) - 1, sol.status)
    if st.consecutive >= task.s.max_failures:
        st.status, st.reason = "failed", f"{st.consecutive} consecutive NMPC failures: {sol.status}"
        return False
    return True


def _send(task: Task, st: LoopState, pl: Plant, sv: Solve) -> None:
    """Shape the command in force, check it (control/safety.py) and make it the schedule in force."""
    s, c = task.s, st.counters

    def shape(g):
        return shape_command(g, pl, st.sched, st.u, task.cs, task.desc, s)

    def resolve(extra, g_first):
        sol = _solve_in(task, sv.idx, sv.corners, sv.obs, sv.g_prev, [g_first, *sv.starts], extra, sv.active, **sv.kw)
        c.solve_ms[-1] += sol.solve_ms
        return sol

    cmd = shape(st.g_last)
    if s.safety_check_s > 0:
        cmd = safety_check(cmd, pl, task.model, st.sched, sv.g_prev, sv.psi, task.polys, sv.corners, s, resolve,
                           shape, c.safety, s.safety_resolves)
    st.g_last, st.sched, pl.x = cmd.g, cmd.schedule, cmd.x0
    c.servo_amplitude_reductions += cmd.reductions
    st.gait_log.append(np.asarray(st.g_last, float))


def _advance(task: Task, st: LoopState, pl: Plant, log_: SampleLog, idx: int) -> None:
    """Advance the plant one update under the schedule in force (stopping at the goal or the time limit)."""
    steps = max(1, int(round(task.s.update_s / pl.dt)))
    n_adv = min(steps, max(1, int(round((task.T_lim - pl.t) / pl.dt))))
    k0 = int(round(pl.t / pl.dt))
    U = st.sched.step_inputs(k0 + n_adv, pl.dt)[k0:]
    st.u = U[-1]
    samples = pl.advance(U)
    log_.extend(samples, stop_at_goal(pl, samples, task.goal, task.tol), idx)


def run_closed_loop(
    world,
    path,
    corridor,
    settings: NMPCSettings,
    desc: RobotDescription,
    cpg_settings: CPGSettings,
    plant: str = "model",
    progress: bool = True,
    time_limit_s: float | None = None,
    nmpc: NMPC | None = None,
    traj_decimation: int = 10,
    planning=None,
    rom_settings=None,
    mujoco_settings=None,
) -> GaitPlanResult:
    """Run the receding-horizon loop from ``world.start`` to ``world.goal``.

    path (M, 2): nominal CoM path; corridor: convex polygons in path order (see ``as_polygons``).
    plant: a name of control/plant.py PLANTS. planning: PlanningSettings of the bridge polygons (needed
    with settings.bridge_polygon and more than one polygon); rom_settings, mujoco_settings: the MuJoCo
    plant's."""
    wall0 = time.perf_counter()
    s = settings
    polys = as_polygons(corridor)
    path = np.asarray(path, float)
    model = BodyModel.from_settings(desc, s, rom_settings, cpg_settings.dt)
    task = Task(polys, path, np.asarray(world.goal, float), float(world.goal_tolerance),
                getattr(world, "goal_heading", None), getattr(world, "bounds", None),
                loop_time_limit(s, path) if time_limit_s is None else time_limit_s, s, desc, cpg_settings,
                nmpc or NMPC(desc, cpg_settings, s), model)
    pl = make_plant(plant, desc, cpg_settings, model, tuple(world.start), world, rom_settings, mujoco_settings)
    if s.bridge_polygon and len(polys) > 1:
        from cobra_cli.planning.containment import union_of

        if planning is None:
            raise ValueError("run_closed_loop: bridge polygons need the planning settings")
        task.union, task.planning = union_of([P.vertices for P in polys]), planning
    g_hold = np.asarray(s.hold, float)
    st = LoopState(g_last=g_hold.copy(), u=gait_vectors(g_hold, desc))
    samples = SampleLog(pl)
    bar = _ProgressBar(progress, task.T_lim, float(np.linalg.norm(task.goal - pl.com)))
    try:
        while not _finished(task, st, pl):
            sv = _solve(task, st, pl)
            if not _accept(task, st, sv):
                break
            _send(task, st, pl, sv)
            _advance(task, st, pl, samples, sv.idx)
            bar.update(pl.t, float(np.linalg.norm(task.goal - pl.com)))
    finally:
        bar.stop()
    T, com, hd, De, bc, _ = log_arrays(samples.logs)
    # the robot's box (eq. 6 about its centre, plus the link radius) at every plant sample, against the
    # union of the corridor polygons
    viol = box_violation_max(body_box_corners(com, hd, De, bc, desc.radius), polys)
    metrics = st.counters.metrics(st.status == "reached", float(np.linalg.norm(task.goal - com[-1, :2])), viol,
                                  time.perf_counter() - wall0, float(T[-1])) | pl.metrics()
    return loop_result(st.status, st.reason, samples.logs, st.sched, st.u, st.gait_log, st.counters.solve_ms,
                       metrics, desc, traj_decimation)


class _ProgressBar:
    """The run's progress on stderr (simulated time, distance to the goal), or nothing."""

    def __init__(self, on: bool, total: float, dist: float):
        self.prog = self.task = None
        if on:
            from rich.progress import BarColumn, TextColumn

            from cobra_cli.io import stderr_progress

            self.prog = stderr_progress(
                TextColumn("gait"), BarColumn(), TextColumn("t={task.fields[t]:.1f}s  d={task.fields[d]:.2f}m"))
            self.prog.start()
            self.task = self.prog.add_task("nmpc", total=total, t=0.0, d=dist)
        self.total = total

    def update(self, t: float, dist: float, total: float | None = None) -> None:
        if self.prog is not None:
            if total is not None:
                self.total = total
                self.prog.update(self.task, total=total)
            self.prog.update(self.task, completed=min(t, self.total), t=t, d=dist)

    def stop(self) -> None:
        if self.prog is not None:
            self.prog.stop()
