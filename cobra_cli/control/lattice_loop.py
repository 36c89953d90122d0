"""Closed loop that executes a lattice plan (a sequence of gait primitives with the poses they reach,
planning/lattice), with receding replanning.

Two executors (``lattice_tracker`` in configs/tracking.yaml):

* ``nmpc`` -- the NMPC (nmpc.py) tracks the plan: at each solve the progress tau along the plan is the
  plan time whose pose is nearest the robot's (position, plus heading at ``progress_heading_m`` per
  radian, period pi), searched only forward from the last progress, so the reference waits when the
  robot falls behind instead of running ahead with wall time; step k of the horizon tracks the plan's
  pose at tau + r (k + 1) h (position) and tau + r (k + 1/2) h (box heading, the NMPC's sin^2 term;
  r = ``reference_rate``: above 1 the reference asks for more than the plan's pace, and the progress
  follows the robot wherever it gets), and
  the gait numbers of the primitive at tau and of the one after it (configs/gaits.yaml presets as the
  NMPC's six numbers, :func:`preset_numbers`) join the multi-start. The paper's box-in-polygon
  constraint stays: the active polygon is one holding the present primitive's footprint (the one of
  those holding the box now, if any), and the steps from the first one at which the warm start's box
  fits the next primitive's polygon use that one (NMPC.switch_step); the exact-model safety check
  (control/safety.py) runs as in the A* loop, with one re-solve.
* ``primitives`` -- a labelled alternative: the plan's gaits are played on the plant one primitive at a
  time (each a CPGSchedule.then ramp to the preset, held for the primitive's duration) with no
  feedback inside a primitive; the pose after each is compared with the plan's. The box is still
  measured against the corridor (corridor_violation_max_m), but nothing keeps it inside.

Replanning (both): when the robot is further than ``replan_distance_m`` from the plan's pose at its
progress, or its heading further than ``replan_heading_rad``, or ``replan_failures`` NMPC solves failed
in a row, or its progress stood still for ``stall_s``, the lattice is planned again from the present
pose (the caller's ``replan`` function: plan_lattice from the pose, or from a pose nearby when no start
is free there (lattice_stage.lattice_replanner), and the corridor grown around the new footprints), at
most ``max_replans`` times; the run continues along the new plan.

Final approach (NMPC tracker): within ``finish_distance_m`` of the goal with the progress still for
``finish_stall_s``, the lattice is planned again from the present pose and that plan is played open loop
(:func:`_play_plan`), each primitive only if the exact model keeps the box inside the corridor over it.

Time budget (:func:`lattice_time_limit`): max(the A* loop's rule, loop_time_limit, along the plan's
positions, ``budget_factor`` x the plan's predicted traverse time).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.control.closed_loop import (
    GaitPlanResult,
    LoopCounters,
    log_arrays,
    loop_result,
    loop_time_limit,
)
from cobra_cli.control.command import hold_idle_yaw_phases, send_within_limits, shape_command
from cobra_cli.control.nmpc import NMPC, NMPCSettings, gait_vectors
from cobra_cli.control.plant import check_plant, make_plant, observed_corners, stop_at_goal
from cobra_cli.control.safety import predicted_excess, safety_check
from cobra_cli.planning.corridor_queries import Polygon, as_polygons, box_violation_max, corner_excess
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule, CPGSettings
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import body_box_corners

log = logging.getLogger("cobra.control")

TRACKERS = ("nmpc", "primitives")


@dataclass(frozen=True)
class TrackingSettings:
    """configs/tracking.yaml (documented there)."""

    lattice_tracker: str = "nmpc"
    budget_factor: float = 1.5
    replan_distance_m: float = 0.3
    replan_heading_rad: float = 0.6
    replan_failures: int = 3
    stall_s: float = 15.0
    max_replans: int = 8
    replan_retry_s: float = 3.0
    progress_heading_m: float = 0.3
    progress_window_s: float = 3.0
    w_heading: float = 1.0
    multistart_keep: int = 3
    widen_gait_bounds: bool = True
    reference_rate: float = 1.5
    heading_min_aspect: float = 2.0
    finish_distance_m: float = 0.5
    replan_fewer_sides: bool = False
    finish_stall_s: float = 5.0
    replan_start_shift_m: float = 0.0
    replan_start_turn_rad: float = 0.0
    replan_start_searches: int = 4


def load_tracking_settings(path=None) -> TrackingSettings:
    from cobra_cli.errors import InvalidInput

    s = load_settings(TrackingSettings, "tracking", path)
    if s.lattice_tracker not in TRACKERS:
        raise InvalidInput(f"tracking: lattice_tracker: must be one of {', '.join(TRACKERS)}, got {s.lattice_tracker!r}")
    if min(s.budget_factor, s.replan_distance_m, s.replan_heading_rad, s.reference_rate) <= 0:
        raise InvalidInput("tracking: budget_factor, replan_distance_m, replan_heading_rad, reference_rate: must be > 0")
    if min(s.replan_start_shift_m, s.replan_start_turn_rad, s.replan_start_searches) < 0:
        raise InvalidInput("tracking: replan_start_shift_m, replan_start_turn_rad, replan_start_searches: must be >= 0")
    if s.max_replans < 0 or s.replan_failures < 1:
        raise InvalidInput("tracking: max_replans must be >= 0 and replan_failures >= 1")
    return s


# ---- the plan as a reference --------------------------------------------------------------------------
def preset_numbers(name: str, gaits) -> np.ndarray:
    """The NMPC's six gait numbers (nmpc.GAIT_NAMES) of preset ``name`` of configs/gaits.yaml (``gaits``:
    robot.gaits.load_gaits): pitch and yaw amplitude, spatial phase, offset, frequency, offset gradient
    (the presets' amplitude taper is 0; the NMPC has no such number). "<preset>@<fraction>" (the
    lattice's reduced-amplitude gaits): both amplitudes scaled by the fraction."""
    base, _, frac = name.partition("@")
    n = gaits[base].numbers
    a = float(frac) if frac else 1.0
    return np.array([a * n.pitch_amplitude, a * n.yaw_amplitude, n.spatial_phase, n.offset, n.frequency_hz,
                     n.offset_gradient], float)


def wrap_pi(a):
    """Angle(s) to [-pi, pi)."""
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


def plan_pose(plan, tau) -> np.ndarray:
    """The plan's pose (..., 3) at plan time(s) ``tau``: linear between primitive boundaries (heading
    unwrapped along the plan), the last pose after the end."""
    t = np.asarray(plan.t, float)
    P = np.asarray(plan.poses, float)
    hd = np.unwrap(P[:, 2])
    tau = np.clip(np.asarray(tau, float), t[0], t[-1])
    return np.stack([np.interp(tau, t, P[:, 0]), np.interp(tau, t, P[:, 1]), np.interp(tau, t, hd)], -1)


def primitive_at(plan, tau: float) -> int:
    """Index of the primitive running at plan time tau (the last one after the end)."""
    k = int(np.searchsorted(np.asarray(plan.t, float), tau, side="right") - 1)
    return int(np.clip(k, 0, len(plan.gaits) - 1))


def pose_error(plan, tau, com, heading, heading_m: float) -> np.ndarray:
    """Distance (m) of the pose (com (2,), box heading) from the plan's poses at ``tau`` (...): position,
    plus ``heading_m`` per unit of |sin| of the heading difference (period pi: the box is symmetric)."""
    P = plan_pose(plan, tau)
    d = np.linalg.norm(P[..., :2] - np.asarray(com, float)[:2], axis=-1)
    return d + heading_m * np.abs(np.sin(P[..., 2] - heading))


def progress(plan, tau0: float, com, heading, window_s: float, heading_m: float, step_s: float = 0.05,
             tie_m: float = 0.005) -> float:
    """The plan time in [tau0, tau0 + window_s] whose pose is nearest (com, heading) (:func:`pose_error`):
    the progress never goes back and waits while the robot is behind. Where the plan stands still (a
    gait change in place) the poses are equal: the latest of the run of near-equals (within ``tie_m``)
    that starts at the nearest is taken, so that the progress passes a stationary stretch the robot is
    at instead of stopping at its start."""
    t_end = float(np.asarray(plan.t)[-1])
    taus = np.arange(tau0, min(tau0 + window_s, t_end) + 1e-9, step_s)
    if taus.size == 0:
        return float(min(tau0, t_end))
    e = pose_error(plan, taus, com, heading, heading_m)
    i = int(np.argmin(e))
    while i + 1 < len(e) and e[i + 1] <= e[i] + tie_m and e[i + 1] <= e.min() + tie_m:
        i += 1
    return float(taus[i])


def heading_error(plan, tau: float, heading: float) -> float:
    """|heading difference| (rad, period pi, in [0, pi/2]) between the box and the plan's at tau."""
    d = wrap_pi(2 * (heading - plan_pose(plan, tau)[2])) / 2
    return float(abs(d))


def primitive_polygons(plan, polys: list[Polygon], tol: float = 1e-3) -> list[list[int]]:
    """Per primitive, the corridor polygons holding its footprint (every vertex within ``tol``), or, when
    none does, the one holding most of it: [indices, ...]."""
    import shapely
    from shapely.geometry import Polygon as SP

    shapes = [SP(P.vertices) for P in polys]
    out = []
    for fp in plan.footprints:
        pts = shapely.get_coordinates(fp) if hasattr(fp, "geom_type") else np.asarray(fp, float).reshape(-1, 2)
        if pts.size == 0:
            out.append(list(range(len(polys))))
            continue
        inside = [i for i, P in enumerate(polys) if np.max(pts @ P.A.T - P.b) <= tol]
        if not inside:
            inside = [int(np.argmax([sh.intersection(fp).area for sh in shapes]))]
        out.append(inside)
    return out


def lattice_time_limit(s: NMPCSettings, plan, factor: float) -> float:
    """Simulated-time budget of a lattice-tracked run (s): the A* loop's rule (:func:`loop_time_limit`
    along the plan's positions) or ``factor`` x the plan's predicted traverse time, whichever is more
    (threading a gap by axial crawling at a few cm/s can need more than 150 s)."""
    return max(loop_time_limit(s, np.asarray(plan.poses, float)[:, :2]), float(factor) * float(plan.predicted_time_s))


def fewer_sides(polys: list[Polygon], k: int) -> list[Polygon]:
    """The polygons with more than ``k`` sides cut down to ``k`` (at least 3) by dropping, one at a time,
    the vertex whose triangle with its neighbours is smallest: each result lies inside its polygon, so it
    stays obstacle-free (the NMPC's constraint rows are fixed at ``k``; a replanned corridor's footprint
    hulls have up to ~25 sides)."""
    k = max(3, int(k))
    out = []
    for P in polys:
        V = np.asarray(P.vertices, float)
        if len(P.b) <= k or len(V) <= k:
            out.append(P)
            continue
        c = V.mean(axis=0)
        V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
        while len(V) > k:
            a, b = np.roll(V, 1, axis=0) - V, np.roll(V, -1, axis=0) - V
            V = np.delete(V, int(np.argmin(np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))), axis=0)
        out.append(as_polygons([V])[0])
    return out


# ---- a plan built by playing gaits (tests, and a reference when no lattice is at hand) ----------------
@dataclass(frozen=True)
class ScriptedPlan:
    """A plan with LatticePlan's fields, made by playing a gait sequence on the kinematic plant
    (:func:`scripted_plan`); poses (K+1, 3), gaits (K,), durations (K,), t (K+1,), footprints (K,)."""

    poses: np.ndarray
    gaits: tuple
    durations: np.ndarray
    t: np.ndarray
    footprints: tuple
    predicted_time_s: float
    expansions: int = 0
    search_s: float = 0.0


def _footprint(corners: np.ndarray):
    """Swept footprint of the boxes (T, 4, 2): the union of their polygons."""
    from shapely.geometry import Polygon as SP
    from shapely.ops import unary_union

    return unary_union([SP(c) for c in corners]).buffer(0)


def scripted_plan(start, steps, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, gaits,
                  plant: str = "model") -> ScriptedPlan:
    """Play ``steps`` [(preset name, duration s), ...] from ``start`` (x, y, heading) on the plant, each
    gait ramped in as the executor does (:func:`play_primitive`), and record the pose after each step and
    its swept footprint."""
    pl = make_plant(plant, desc, cpg_settings, model, tuple(start))
    sched, u, poses, fps = None, None, [(*pl.com, pl.heading)], []
    for name, dur in steps:
        sched, u, corners, _ = play_primitive(pl, sched, u, preset_numbers(name, gaits), float(dur), cpg_settings,
                                              desc)
        poses.append((*pl.com, pl.heading))
        fps.append(_footprint(corners[::10]))
    d = np.array([float(dd) for _, dd in steps])
    return ScriptedPlan(np.asarray(poses, float), tuple(n for n, _ in steps), d, np.concatenate([[0.0], np.cumsum(d)]),
                        tuple(fps), float(d.sum()))


def send_gait(pl, sched, u, g, cpg_settings: CPGSettings, desc: RobotDescription, check_s: float = 3.0):
    """Schedule gait numbers g from the plant's present time on, ramped in from the input in force ``u``
    (None: from the straight body at rest), within the servo limits (command.send_within_limits);
    sets the plant's CPG state. Returns the new schedule."""
    if u is None:  # from the straight body at rest, the phases of the gait
        u = gait_vectors(np.asarray(g, float), desc).copy()
        u[: desc.n_joints] = 0.0
    _, sched, x0, _ = send_within_limits(np.asarray(g, float), pl, sched, u, cpg_settings, desc, check_s)
    pl.x = x0
    return sched


def advance_plant(pl, sched, duration: float, desc: RobotDescription, goal=None, tol: float = 0.0):
    """Advance the plant ``duration`` s under ``sched`` (stopping at the goal disc when ``goal`` is given).
    Returns (input row in force, box corners (T, 4, 2), the plant's samples (t, com, heading, Delta, bc,
    q))."""
    n = max(1, int(round(duration / pl.dt)))
    k0 = int(round(pl.t / pl.dt))
    U = sched.step_inputs(k0 + n, pl.dt)[k0:]
    samples = pl.advance(U)
    t, com, hd, De, bc, q = samples
    keep = len(t) if goal is None else stop_at_goal(pl, samples, goal, tol)
    corners = body_box_corners(com[:keep], hd[:keep], De[:keep], bc[:keep], desc.radius)
    return U[keep - 1], corners, (t[:keep], com[:keep], hd[:keep], De[:keep], bc[:keep], q[:keep])


def play_primitive(pl, sched, u, g, duration: float, cpg_settings: CPGSettings, desc: RobotDescription,
                   goal=None, tol: float = 0.0):
    """:func:`send_gait` g, then :func:`advance_plant` ``duration`` s. Returns (schedule, input row in
    force, box corners (T, 4, 2), samples)."""
    sched = send_gait(pl, sched, u, g, cpg_settings, desc, min(duration, 3.0))
    u, corners, samples = advance_plant(pl, sched, duration, desc, goal, tol)
    return sched, u, corners, samples


# ---- the loop ------------------------------------------------------------------------------------------
#: replan(pose (x, y, heading), gait in force (the plan's at the progress)) -> (plan, corridor) or None
Replan = Callable[[tuple, str], "tuple[object, list] | None"]


def run_lattice_loop(world, plan, corridor, settings: NMPCSettings, tracking: TrackingSettings,
                     desc: RobotDescription, cpg_settings: CPGSettings, gaits, plant: str = "model",
                     replan: Replan | None = None, nmpc: NMPC | None = None, progress_bar: bool = False,
                     time_limit_s: float | None = None, traj_decimation: int = 10, start=None, rom_settings=None,
                     mujoco_settings=None) -> GaitPlanResult:
    """Execute ``plan`` (LatticePlan or :class:`ScriptedPlan`) inside ``corridor`` from ``start`` (default
    world.start) to world.goal with ``tracking.lattice_tracker``; ``replan(pose) -> (plan, corridor) or
    None`` plans again from a pose with the plan's gait at the progress in force (None: no replanning). Returns a GaitPlanResult whose metrics carry a
    "lattice" entry (predicted time, replans, search time, ...)."""
    check_plant(plant)
    wall0 = time.perf_counter()
    ts, s = tracking, settings
    goal = np.asarray(world.goal, float)
    tol = float(world.goal_tolerance)
    model = BodyModel.from_settings(desc, s, rom_settings, cpg_settings.dt)
    start = tuple(world.start) if start is None else tuple(start)
    pl = make_plant(plant, desc, cpg_settings, model, start, world, rom_settings, mujoco_settings)
    T_lim = lattice_time_limit(s, plan, ts.budget_factor) if time_limit_s is None else float(time_limit_s)
    mpc = None
    if ts.lattice_tracker == "nmpc":
        mpc = nmpc or NMPC(desc, cpg_settings, replace(s, multistart_keep=ts.multistart_keep))
    st = _LoopState(plan, as_polygons(corridor), replan is not None)
    st.T_lim = T_lim
    predicted0, search_total = float(plan.predicted_time_s), float(getattr(plan, "search_s", 0.0))
    logs = {"t": [pl.t], "com": [[*pl.com, pl.height]], "heading": [pl.heading], "Delta": [pl.Delta],
            "bc": [np.zeros(3)], "q": [pl.q.copy()], "idx": [], "seg": []}
    events: list[dict] = []
    status, reason = "failed", "time limit"
    prog = task = None
    if progress_bar:
        from rich.progress import BarColumn, TextColumn

        from cobra_cli.io import stderr_progress

        prog = stderr_progress(TextColumn("gait"), BarColumn(),
                               TextColumn("t={task.fields[t]:.1f}s  d={task.fields[d]:.2f}m  replans={task.fields[r]}"))
        prog.start()
        task = prog.add_task("lattice", total=T_lim, t=0.0, d=float(np.linalg.norm(goal - pl.com)), r=0)

    def record(samples, idx: int) -> bool:
        t, com, hd, De, bc, q = samples
        for key, arr in (("t", t), ("com", com), ("heading", hd), ("Delta", De), ("bc", bc), ("q", q)):
            logs[key].extend(arr)
        logs["idx"].extend([idx] * len(t))
        logs["seg"].extend([len(st.segments) - 1] * len(t))
        if prog is not None:
            prog.update(task, completed=min(pl.t, st.T_lim), t=pl.t, d=float(np.linalg.norm(goal - pl.com)),
                        r=st.replans)
        return bool(np.linalg.norm(goal - pl.com) <= tol)

    def maybe_replan(why: str) -> bool:
        """Plan again from the present pose; False when that is not possible (no function, the limit, or
        no plan from here): the run goes on along the plan it has."""
        nonlocal search_total
        if replan is None or st.replans >= ts.max_replans or pl.t < st.retry_at:
            return False
        pose = (float(pl.com[0]), float(pl.com[1]), float(pl.heading))
        t0 = time.perf_counter()
        out = replan(pose, st.plan.gaits[primitive_at(st.plan, st.tau)])
        dt = time.perf_counter() - t0
        events.append({"t": pl.t, "pose": list(pose), "why": why, "ok": out is not None, "wall_s": dt})
        st.replans += 1
        if out is not None and len(out[0].gaits) == 0:  # a plan of no primitives has nothing to track
            out = None
            events[-1]["ok"] = False
        if out is None:
            log.info("lattice replan at t=%.1f s (%s): no plan from the present pose", pl.t, why)
            st.retry_at = pl.t + ts.replan_retry_s
            return False
        new_plan, new_cor = out
        events[-1]["start"] = [float(v) for v in np.asarray(new_plan.poses, float)[0]]  # a nearby start differs from the pose
        new_polys = as_polygons(new_cor)
        if mpc is not None and max(len(P.b) for P in new_polys) > mpc.K:
            if not ts.replan_fewer_sides:
                log.info("lattice replan at t=%.1f s: a corridor polygon has more than %d sides; not used", pl.t,
                         mpc.K)
                events[-1]["ok"] = False
                return False
            new_polys = fewer_sides(new_polys, mpc.K)
        search_total += float(getattr(new_plan, "search_s", 0.0))
        log.info("lattice replan at t=%.1f s (%s): %d primitives, %.1f s predicted", pl.t, why,
                 len(new_plan.gaits), new_plan.predicted_time_s)
        st.set_plan(new_plan, new_polys, pl.t)
        if time_limit_s is None:  # the budget follows the plan in force: a replan brings its own time
            st.T_lim = max(st.T_lim, pl.t + float(ts.budget_factor) * float(new_plan.predicted_time_s))
            if prog is not None:
                prog.update(task, total=st.T_lim)
        return True

    try:
        if ts.lattice_tracker == "primitives":
            status, reason = _run_primitives(st, pl, goal, tol, ts, cpg_settings, desc, model, gaits,
                                             record, maybe_replan)
        else:
            status, reason = _run_nmpc(st, pl, mpc, goal, tol, s, ts, cpg_settings, desc, model, gaits,
                                       record, maybe_replan)
    finally:
        if prog is not None:
            prog.stop()
    T, com, hd, De, bc, _ = log_arrays(logs)
    seg = np.asarray([0] + logs["seg"], int)
    corners = body_box_corners(com, hd, De, bc, desc.radius)
    # the box against the corridor in force at each sample (a replan brings its own corridor)
    seg_viol = [(k, box_violation_max(corners[seg == k], polys)) for k, polys in enumerate(st.segments)
                if np.any(seg == k)]
    viol = max(v for _, v in seg_viol)
    wall = time.perf_counter() - wall0
    lattice = {
        "tracker": ts.lattice_tracker,
        "predicted_time_s": predicted0,
        "final_plan_predicted_time_s": float(st.plan.predicted_time_s),
        "primitives": int(len(plan.gaits)),
        "gaits": list(plan.gaits),
        "replans": int(st.replans),
        "replan_events": events,
        "search_s": search_total,
        "expansions": int(getattr(plan, "expansions", 0)),
        "time_budget_s": st.T_lim,
        "progress_s": float(st.tau),
        "reference_error_max_m": float(st.err_max),
        "open_loop_s": float(st.open_loop_s),
        # per plan in force (the first, then each replan's): when it began and the box's violation under it
        "segments": [{"t": float(T[seg == k][0]), "violation_m": float(v)} for k, v in seg_viol],
    }
    metrics = st.counters.metrics(status == "reached", float(np.linalg.norm(goal - com[-1, :2])), viol, wall,
                                  float(T[-1]), bridge=False) | {"lattice": lattice} | pl.metrics()
    return loop_result(status, reason, logs, st.sched, st.u, st.gait_log, st.counters.solve_ms, metrics, desc,
                       traj_decimation)


class _LoopState:
    """What the executors share: the plan in force and its corridor, the progress along it, the command
    in force, counters."""

    def __init__(self, plan, polys, replan_on: bool):
        self.replan_on = replan_on
        self.segments: list[list[Polygon]] = []
        self.replans = 0
        self.sched: CPGSchedule | None = None
        self.u = None
        self.g_last = None
        self.counters = LoopCounters()
        self.gait_log: list[np.ndarray] = []
        self.err_max = 0.0
        self.retry_at = 0.0  # no replan before this plant time (after a replan that found no plan)
        self.open_loop_s = 0.0  # plant time played open loop on the final approach
        self.set_plan(plan, polys, 0.0)

    def set_plan(self, plan, polys, t: float):
        """Follow ``plan`` inside ``polys`` from plant time t on (its progress 0)."""
        self.plan, self.polys, self.t_plan = plan, polys, float(t)
        self.prim_polys = primitive_polygons(plan, polys)
        self.tau, self.tau_moved_at = 0.0, None
        self.segments.append(polys)

    def can_replan(self, ts: TrackingSettings) -> bool:
        return self.replan_on and self.replans < ts.max_replans


def _deviation(st, pl, ts) -> str | None:
    """Why the robot is off the plan at its progress (a replan trigger), or None."""
    ref = plan_pose(st.plan, st.tau)
    d = float(np.linalg.norm(ref[:2] - pl.com))
    h = heading_error(st.plan, st.tau, pl.heading)
    st.err_max = max(st.err_max, d)
    if d > ts.replan_distance_m:
        return f"{d:.2f} m from the plan's pose"
    De = np.asarray(pl.Delta, float)
    # a curled body (compact) has a nearly square box whose principal axis (eq. 4) spins: no heading then
    if h > ts.replan_heading_rad and De[0] + pl.desc.radius >= ts.heading_min_aspect * (De[1] + pl.desc.radius):
        return f"heading {np.degrees(h):.0f} deg off the plan's"
    return None


def _active_polygon(st, corners, k: int) -> tuple[int, int]:
    """(active polygon, next polygon) for primitive k: of the polygons holding k's footprint, one holding
    the box now (least excess); the next: one holding the first later footprint not in the active one."""
    polys = st.polys
    cand = st.prim_polys[k]
    ex = [float(np.max(corner_excess(polys[i], corners))) for i in cand]
    act = cand[int(np.argmin(ex))]
    if min(ex) > 1e-3:  # the box is in none of them: a polygon that holds it, if one does
        holding = [i for i, P in enumerate(polys) if np.max(corner_excess(P, corners)) <= 1e-3]
        if holding:
            act = min(holding, key=lambda i: min(abs(i - c) for c in cand))
    nxt = act
    for j in range(k, len(st.prim_polys)):
        if act not in st.prim_polys[j]:
            nxt = st.prim_polys[j][0]
            break
    return act, nxt


def _finished(st, pl, goal, tol) -> tuple[str, str] | None:
    """(status, reason) when the run is over (the goal reached, or the time budget spent), else None."""
    dist = float(np.linalg.norm(goal - pl.com))
    if dist <= tol:
        return "reached", ""
    if pl.t >= st.T_lim - 1e-9:
        return "failed", f"time limit {st.T_lim:.1f} s reached, {dist:.2f} m from the goal"
    return None


def _resolver(mpc: NMPC, c: LoopCounters, args: tuple, starts: list, v0: float, kw: dict):
    """The safety check's re-solve (control/safety.py): the same solve with a larger margin, its time
    added to the update's."""

    def resolve(extra, g_first):
        sol = mpc.solve(*args, [g_first, *starts], v0=v0, margin_extra=extra, **kw)
        c.solve_ms[-1] += sol.solve_ms
        return sol

    return resolve


def _run_nmpc(st, pl, mpc: NMPC, goal, tol, s: NMPCSettings, ts: TrackingSettings, cs, desc,
              model, gaits, record, maybe_replan) -> tuple[str, str]:
    """The NMPC tracker (module docstring): one solve every update_s from the observed state, the
    references from the plan at the progress; returns (status, reason)."""
    steps_per_update = max(1, int(round(s.update_s / pl.dt)))
    presets = [np.asarray(v, float) for v in s.presets.values()]
    N, h = mpc.N, mpc.h
    g_hold = np.asarray(s.hold, float)
    st.g_last, good = g_hold.copy(), False
    st.u = gait_vectors(st.g_last, desc)
    consecutive, nsol = 0, 0
    c = st.counters
    while True:
        end = _finished(st, pl, goal, tol)
        if end is not None:
            return end
        tau = progress(st.plan, st.tau, pl.com, pl.heading, ts.progress_window_s, ts.progress_heading_m)
        if st.tau_moved_at is None or tau > st.tau + 1e-9:
            st.tau_moved_at = pl.t
        st.tau = tau
        why = _deviation(st, pl, ts)
        if why is None and consecutive >= ts.replan_failures:
            why = f"{consecutive} NMPC failures in a row"
        if why is None and pl.t - st.tau_moved_at > ts.stall_s and st.tau < float(st.plan.t[-1]):
            why = f"no progress along the plan for {pl.t - st.tau_moved_at:.0f} s"
        if why is not None and pl.t > st.t_plan and maybe_replan(why):
            consecutive = 0
            continue
        if _finish_due(st, pl, goal, ts) and maybe_replan(f"stalled {np.linalg.norm(goal - pl.com):.2f} m from the goal"):
            t_play = pl.t
            end = _play_plan(st, pl, goal, tol, cs, desc, gaits, record, model)
            st.open_loop_s += pl.t - t_play
            if end is not None:
                return end
            consecutive = 0
            continue
        # ---- references over the horizon from the plan at the progress
        k = primitive_at(st.plan, st.tau)
        kn = min(k + 1, len(st.plan.gaits) - 1)
        r = ts.reference_rate
        ref_p = plan_pose(st.plan, st.tau + r * (np.arange(N) + 1) * h)[:, :2]
        ref_h = plan_pose(st.plan, st.tau + r * (np.arange(N) + 0.5) * h)[:, 2]
        if st.tau >= float(st.plan.t[-1]) - 1e-9:
            ref_p = np.tile(goal, (N, 1))  # after the plan: the goal itself
        corners = observed_corners(pl)
        act, nxt = _active_polygon(st, corners, k)
        P, Pn = st.polys[act], st.polys[nxt]
        starts = [st.g_last] if good else []
        starts += [preset_numbers(st.plan.gaits[k], gaits), preset_numbers(st.plan.gaits[kn], gaits)]
        if not good or consecutive > 0 or (s.multistart_every > 0 and nsol % s.multistart_every == 0):
            starts += presets
        psi = pl.level_psi(st.u)
        v0 = float(np.max(corner_excess(P, corners)))
        g_prev = st.g_last
        # the steps from the first one at which the warm start's box fits the next polygon use that one
        kw = {"u_cur": st.u, "A_next": Pn.A, "b_next": Pn.b, "psi_des": ref_h, "w_heading": ts.w_heading,
              "switch_polygon": True}
        sol = mpc.solve(pl.x, pl.com, psi, ref_p, P.A, P.b, g_prev, starts, v0=v0, **kw)
        c.solve_ms.append(sol.solve_ms)
        nsol += 1
        if sol.ok:
            st.g_last, good, consecutive = hold_idle_yaw_phases(sol.g, st.g_last, s.yaw_idle_rad), True, 0
            c.recoveries += sol.status.startswith("recovery")
        else:
            consecutive += 1
            c.solver_failures += 1
            log.info("NMPC solve %d failed (%s); keeping the last good parameters", nsol, sol.status)
            if consecutive >= s.max_failures and not st.can_replan(ts):
                return "failed", f"{consecutive} consecutive NMPC failures: {sol.status}"
        shape = partial(shape_command, pl=pl, sched=st.sched, u=st.u, cpg_settings=cs, desc=desc, s=s)
        resolve = _resolver(mpc, c, (pl.x, pl.com, psi, ref_p, P.A, P.b, g_prev), starts, v0, kw)
        cmd = shape(st.g_last)
        if s.safety_check_s > 0:
            cmd = safety_check(cmd, pl, model, st.sched, g_prev, psi, st.polys, corners, s, resolve, shape,
                               c.safety, 1)
        st.g_last, st.sched, pl.x = cmd.g, cmd.schedule, cmd.x0
        c.servo_amplitude_reductions += cmd.reductions
        st.gait_log.append(np.asarray(st.g_last, float))
        # ---- advance the plant (stop at the goal or the time limit inside the chunk)
        n_adv = min(steps_per_update, max(1, int(round((st.T_lim - pl.t) / pl.dt))))
        k0 = int(round(pl.t / pl.dt))
        U = st.sched.step_inputs(k0 + n_adv, pl.dt)[k0:]
        st.u = U[-1]
        samples = pl.advance(U)
        keep = stop_at_goal(pl, samples, goal, tol)
        record(tuple(a[:keep] for a in samples), act)


def _finish_due(st, pl, goal, ts: TrackingSettings) -> bool:
    """The final approach: the robot within ``finish_distance_m`` of the goal and its progress still for
    ``finish_stall_s`` (the NMPC from the straight body at rest holds it there: the gait numbers' gradient
    vanishes at zero amplitude, and the last few cm of a sidestep are a gait start it will not make)."""
    return (ts.finish_distance_m > 0 and st.tau_moved_at is not None and pl.t > st.t_plan
            and pl.t - st.tau_moved_at > ts.finish_stall_s
            and float(np.linalg.norm(goal - pl.com)) <= ts.finish_distance_m)


def _play_plan(st, pl, goal, tol, cs, desc, gaits, record, model) -> tuple[str, str] | None:
    """Play the plan in force open loop, one primitive after another (as the primitives executor does),
    stopping at the goal or the time budget; ("reached", "") at the goal, else None (the NMPC resumes).
    A primitive is played only when the exact model (closed_loop.predicted_excess) keeps the box inside
    the corridor over it, and the play stops when a primitive took the robot further from the goal (the
    plan starts from rest or a steady gait; the robot's CPG state is neither)."""
    for k, name in enumerate(st.plan.gaits):
        dur = min(float(st.plan.durations[k]), st.T_lim - pl.t)
        if dur <= 0:
            return None
        g = preset_numbers(name, gaits)
        u0 = st.u
        if u0 is None:
            u0 = gait_vectors(np.asarray(g, float), desc).copy()
            u0[: desc.n_joints] = 0.0
        _, sched, x0, _ = send_within_limits(g, pl, st.sched, u0, cs, desc, min(dur, 3.0))
        if predicted_excess(pl, model, sched, x0, pl.level_psi(u0), dur, st.polys) > 0.0:
            return None
        d0 = float(np.linalg.norm(goal - pl.com))
        st.sched, pl.x = sched, x0
        st.u, _, samples = advance_plant(pl, st.sched, dur, desc, goal, tol)
        st.g_last = g
        if record(samples, st.prim_polys[k][0]):
            return "reached", ""
        if float(np.linalg.norm(goal - pl.com)) > d0:
            break
    st.tau, st.tau_moved_at = float(st.plan.t[-1]), pl.t
    return None


def _run_primitives(st, pl, goal, tol, ts: TrackingSettings, cs, desc, model, gaits, record,
                    maybe_replan) -> tuple[str, str]:
    """Play the plan's primitives in turn (each gait sent once, at the primitive's start), comparing the
    pose with the plan's every ``check_s`` of plan time (open loop: the progress is the time since the
    plan started); a deviation replans from the present pose."""
    k, check_s = 0, 0.5
    while True:
        end = _finished(st, pl, goal, tol)
        if end is not None:
            return end
        if k >= len(st.plan.gaits):
            dist = float(np.linalg.norm(goal - pl.com))
            # the plan is played out short of the goal: from here, a new plan or the end
            if maybe_replan(f"plan played out {dist:.2f} m from the goal"):
                k = 0
                continue
            return "failed", f"the plan's primitives played out {dist:.2f} m from the goal"
        g = preset_numbers(st.plan.gaits[k], gaits)
        st.sched = send_gait(pl, st.sched, st.u, g, cs, desc, min(float(st.plan.durations[k]), 3.0))
        st.gait_log.append(g)
        t_end = st.t_plan + float(st.plan.t[k + 1])
        replanned = False
        while pl.t < min(t_end, st.T_lim) - 1e-9:
            dur = min(check_s, t_end - pl.t, st.T_lim - pl.t)
            st.u, _, samples = advance_plant(pl, st.sched, dur, desc, goal, tol)
            if record(samples, st.prim_polys[k][0]):
                return "reached", ""
            st.tau = pl.t - st.t_plan
            why = _deviation(st, pl, ts)
            if why is not None and maybe_replan(why):
                replanned = True
                break
        k = 0 if replanned else k + 1
