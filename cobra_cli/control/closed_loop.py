"""Receding-horizon closed loop: read the plant state, solve the NMPC, send the parameters to the CPG,
advance the plant, repeat until the CoM is within the goal tolerance or the time limit.

The default plant is the kinematic motion model at the CPG rate (200 Hz) with the exact contact
threshold of eq. (7) (:class:`KinematicPlant`); the optimiser uses the same model with smoothed
contacts. A solver failure keeps the last good parameters (or the hold gait before any), is logged and
counted; after ``max_failures`` consecutive failures the run stops with status "failed".

Active polygon: the furthest corridor polygon holding the whole box; with ``polygon_fallback``, unless
no start of the solve is feasible in it (the box only just fits, or the gait in force is too wide for
it): then the previous polygon holding the box too; the NMPC's next-polygon term (nmpc.py) steers the box toward the polygon
after the active one. With the yaw wave idle its phase numbers are held (:func:`hold_idle_yaw_phases`).
Heading reference (:func:`reference_heading`): when the box at its present heading would fit no
polygon with the CoM anywhere within the goal tolerance, the NMPC is given the heading at which it fits
best there (or the map's goal heading), and its w_heading term turns the body toward it; otherwise,
with ``transition_heading``, when the box at its present heading fits the next polygon nowhere along
the nominal path, the heading at which it fits there best (:func:`transition_heading`). The box's
present excess over the active polygon goes to the NMPC (``v0``), whose first steps allow it
(nmpc.margin_schedule).

Each new parameter set is sent as the rate-limited ramp of :meth:`CPGSchedule.then` (configs/cpg.yaml
``ramp``), so the servo velocity limit holds; the NMPC predicts as if the new inputs applied at once
and the NMPC predicts that ramp (linear, from the input in force, see nmpc.py).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from cobra_cli.control.motion_plant import RobotMotionPlant
from cobra_cli.control.nmpc import N_GAIT, NMPC, NMPCSettings, gait_vectors
from cobra_cli.robot.body_model import BodyModel, integrate_planar
from cobra_cli.robot.cpg import CPG, CPGSchedule, CPGSettings, start_state
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import body_box_corners, box_corners

log = logging.getLogger("cobra.control")


# ---- corridor helpers ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Polygon:
    """A convex corridor polygon: A (K, 2), b (K,) with A p <= b inside; vertices (V, 2)."""

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray


def as_polygons(corridor) -> list[Polygon]:
    """Accept planning's Corridor (``.polygons`` with A, b, vertices), a list of such objects, or a list of
    (A, b) / vertex arrays. Rows of A are normalised so that A p - b is a distance in metres."""
    items = getattr(corridor, "polygons", corridor)
    out = []
    for it in items:
        if hasattr(it, "A"):
            A, b, V = np.asarray(it.A, float), np.asarray(it.b, float), getattr(it, "vertices", None)
        elif isinstance(it, tuple) and len(it) == 2:
            A, b, V = np.asarray(it[0], float), np.asarray(it[1], float), None
        else:
            A, b, V = _halfplanes(np.asarray(it, float)) + (np.asarray(it, float),)
        nrm = np.linalg.norm(A, axis=1)
        A, b = A / nrm[:, None], b / nrm
        if V is None:
            V = _vertices(A, b)
        out.append(Polygon(A, b, np.asarray(V, float)))
    return out


def _halfplanes(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygon vertices (V, 2), either orientation -> (A, b)."""
    c = V.mean(axis=0)
    A, b = [], []
    for i in range(len(V)):
        p, q = V[i], V[(i + 1) % len(V)]
        nrm = np.array([q[1] - p[1], p[0] - q[0]])
        if np.dot(nrm, c - p) > 0:
            nrm = -nrm
        A.append(nrm)
        b.append(np.dot(nrm, p))
    return np.array(A), np.array(b)


def _vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    from shapely.geometry import Polygon as SP
    from shapely.geometry import box

    poly = box(-1e3, -1e3, 1e3, 1e3)
    for a, bb in zip(A, b, strict=True):  # clip by the half-plane a.p <= bb
        d = np.array([-a[1], a[0]])
        p0 = a * bb
        half = SP([p0 - 1e4 * d, p0 + 1e4 * d, p0 + 1e4 * d - 1e4 * a, p0 - 1e4 * d - 1e4 * a])
        poly = poly.intersection(half)
    return np.asarray(poly.exterior.coords)[:-1]


def corner_excess(P: Polygon, corners: np.ndarray) -> np.ndarray:
    """(..., 4): how far (m) each corner (..., 4, 2) lies outside polygon P (its largest row A c - b;
    <= 0: inside)."""
    return np.max(corners @ P.A.T - P.b, axis=-1)


def holding_polygons(polys: list[Polygon], corners: np.ndarray, com: np.ndarray, tol: float = 1e-3) -> list[int]:
    """Candidate active polygons, best first: the polygons (path order, furthest first) that hold the whole
    box (corners (4, 2)); if none, the furthest holding the CoM (2,); else the polygon the CoM is least
    outside of. (Choosing instead the polygon the box is least outside of, alone or among those the box
    is at most 0.1 m out of, left the loop behind against the wall of the previous polygon more often:
    on generated clutter maps seeds 0-11 either reached 5 (4 with the box inside throughout) against 10
    (6) with this rule, issue-7 report.)"""
    inside_box = [i for i, P in enumerate(polys) if np.all(corner_excess(P, corners) <= tol)]
    if inside_box:
        return inside_box[::-1]
    out = [float(np.max(P.A @ com - P.b)) for P in polys]
    inside = [i for i, o in enumerate(out) if o <= 0]
    return [inside[-1] if inside else int(np.argmin(out))]


def union_excess(polys: list[Polygon], i: int, corners: np.ndarray) -> float:
    """How far (m) the corners (4, 2) lie outside the union of polygon i and the next one (the last
    polygon alone for the last); <= 0: inside."""
    P, Q = polys[i], polys[min(i + 1, len(polys) - 1)]
    return float(np.max(np.minimum(corner_excess(P, corners), corner_excess(Q, corners))))


def union_polygons(polys: list[Polygon], corners: np.ndarray, com: np.ndarray, tol: float = 1e-3) -> list[int]:
    """corridor_union: the active polygon i is the furthest whose union with the next one holds every
    corner (4, 2) of the box; if none, the one whose union the box is least outside of (furthest of
    equals; the furthest polygon holding the CoM, :func:`holding_polygons`, jumped a box 0.15 m out of
    a union two polygons ahead). ``com`` is unused (the signature of holding_polygons)."""
    ex = np.array([union_excess(polys, i, corners) for i in range(len(polys))])
    inside = np.nonzero(ex <= tol)[0]
    if inside.size:
        return [int(inside[-1])]
    return [int(len(ex) - 1 - np.argmin(ex[::-1]))]


def corridor_excess(polys: list[Polygon], corners: np.ndarray) -> float:
    """How far (m, the largest row A c - b) the points (..., M, 2) lie outside every corridor polygon at
    worst; <= 0: each point inside some polygon (the union of the corridor, which is obstacle-free).
    For box corners this is a lower bound on how far the box is out: the union is not convex (the
    metric, containment.box_violation, measures the whole box). The safety check uses the corners:
    on the 50 clutter maps, points over the whole box (5 cm, 3 lines) gave 23 reached / 16 inside
    against 28 / 18 with the corners (issue-7 report)."""
    if corners.size == 0:
        return -np.inf
    return float(np.max(np.min([corner_excess(P, corners) for P in polys], axis=0)))


def box_slack(polys: list[Polygon], centre: np.ndarray, headings: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(..., H): for each box centre (..., 2) and heading (H,), how far (m) the box (half extents ``half``
    (2,)) stays inside the best polygon holding it (the largest over polygons of the smallest corner
    slack b - A c; negative: it fits in none)."""
    headings = np.atleast_1d(np.asarray(headings, float))
    corners = box_corners(np.asarray(centre, float)[..., None, :], headings, half)  # (..., H, 4, 2)
    best = np.full(corners.shape[:-2], -np.inf)
    for P in polys:
        best = np.maximum(best, np.min(P.b - corners @ P.A.T, axis=(-2, -1)))
    return best


def goal_poses(goal: np.ndarray, tol: float) -> np.ndarray:
    """(17, 2) CoM positions that count as at the goal: the goal and 8 points on each of the circles of
    radius 0.5 and 0.9 goal_tolerance around it."""
    a = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], -1)
    return np.concatenate([goal[None, :], goal + 0.5 * tol * ring, goal + 0.9 * tol * ring])


def best_fit_heading(polys: list[Polygon], pts: np.ndarray, half: np.ndarray, heading: float, margin: float,
                     samples: int) -> float | None:
    """None if the box (half extents ``half``) at ``heading`` fits one of ``polys`` with ``margin`` to
    spare with its centre at one of the points ``pts`` (P, 2); else the heading in [0, pi) (``samples``
    of them) at which it fits best at one of them."""
    if np.max(box_slack(polys, pts, np.array([heading]), half)) >= margin:
        return None
    hs = np.linspace(0.0, np.pi, samples, endpoint=False)
    fits = box_slack(polys, pts, hs, half)  # (points, headings)
    return float(hs[int(np.argmax(fits.max(axis=0)))])


def reference_heading(polys: list[Polygon], goal: np.ndarray, half: np.ndarray, heading: float, margin: float,
                      goal_heading: float | None = None, tol: float = 0.0, samples: int = 180) -> float | None:
    """The box heading the NMPC is pulled toward (its w_heading term), or None for no pull: the map's goal
    heading if it has one; else, if the box at its present ``heading`` would not fit any corridor polygon
    with ``margin`` to spare at any CoM position within the goal tolerance (:func:`goal_poses`), the
    heading in [0, pi) at which it fits best at one of them."""
    if goal_heading is not None:
        return float(goal_heading)
    pts = goal_poses(np.asarray(goal, float), float(tol)) if tol > 0 else np.asarray(goal, float)[None, :]
    return best_fit_heading(polys, pts, half, heading, margin, samples)


def transition_heading(polys: list[Polygon], idx: int, path: np.ndarray, half: np.ndarray, heading: float,
                       margin: float, step_m: float = 0.05,
                       samples: int = 90) -> float | None:
    """The box heading that lets the box enter the corridor polygon after the active one ``idx``, or None
    (no pull): None if ``idx`` is the last polygon or if the box at its present ``heading`` fits the next
    polygon with ``margin`` to spare with the CoM at some point of the nominal ``path`` (M, 2) inside it;
    else the heading in [0, pi) at which it fits best at one of those points. (The loop switches polygon
    only once the whole box is inside the next one, so a body wider than the passage must turn first.)"""
    if idx >= len(polys) - 1:
        return None
    from cobra_cli.planning.geometry import subdivide

    Pn = polys[idx + 1]
    pts = subdivide(np.asarray(path, float), step_m)
    pts = pts[np.all(pts @ Pn.A.T - Pn.b <= 0.0, axis=1)]
    return best_fit_heading([Pn], pts, half, heading, margin, samples) if len(pts) else None


def lookahead_point(path: np.ndarray, p: np.ndarray, dist: float) -> np.ndarray:
    """Point ``dist`` metres along the polyline ``path`` (M, 2) beyond the projection of ``p``."""
    path = np.asarray(path, float)
    if len(path) < 2:
        return path[-1]
    seg = np.diff(path, axis=0)
    L = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0], np.cumsum(L)])
    best, s_best = np.inf, 0.0
    for i in range(len(seg)):
        if L[i] == 0:
            continue
        t = np.clip(np.dot(p - path[i], seg[i]) / L[i] ** 2, 0, 1)
        d = np.linalg.norm(path[i] + t * seg[i] - p)
        if d < best:
            best, s_best = d, cum[i] + t * L[i]
    s = min(s_best + dist, cum[-1])
    i = int(np.clip(np.searchsorted(cum, s) - 1, 0, len(seg) - 1))
    t = (s - cum[i]) / L[i] if L[i] > 0 else 0.0
    return path[i] + t * seg[i]


# ---- plant ----------------------------------------------------------------------------------------------
def kinematic_chunk(model: BodyModel, cpg: CPG, x: np.ndarray, q: np.ndarray, com: np.ndarray, psi: float,
                    t: float, U: np.ndarray) -> dict:
    """The optimiser's motion model with the exact eq. (7) threshold over the inputs U (T, 3n-1), one row
    per CPG step, from CPG state x (3n,), joints q (n,), CoM com (2,), level heading psi and time t.

    Step k: the twist at the joint state before the step, (q_k, qd_k) = eq. (8) of (x_k, u_k), moves the
    CoM by dt R(psi + dt wz / 2) v (eq. 9, midpoint heading); the box after it is that of q_{k+1}. The
    body model is evaluated for the whole chunk in one mapped call (the shape quantities depend on the
    joints only); only the CoM and heading integration runs step by step.

    Returns, after each step: t (T,), com (T, 2), psi (T,), heading (T,) (box heading = psi + theta_p),
    Delta (T, 3) (half extents without the link radius), bc (T, 2) (box centre, CoM frame), z (T,) (CoM
    height), q (T, n); and x (3n,), the CPG state after the last step."""
    U = np.atleast_2d(np.asarray(U, float))
    T = U.shape[0]
    X, Q, Qd = cpg.rollout(x, U)  # eq. (8) at every step (q' of step k: state k, input k)
    Qd = Qd[:-1]
    Q[0] = q
    tw, th, half, _, z, bc = model.hard_map(T + 1)(Q.T, np.vstack([Qd, Qd[-1:]]).T)
    tw, half, bc = np.asarray(tw).T, np.asarray(half).T, np.asarray(bc).T
    th, z = np.asarray(th).ravel(), np.asarray(z).ravel()
    out_t, out_com, out_psi = integrate_planar(tw[:T], com, psi, t, cpg.dt)
    return {"t": out_t, "com": out_com, "psi": out_psi, "heading": out_psi + th[1:],
            "Delta": half[1:] - model.desc.radius, "bc": bc[1:], "z": z[1:], "q": Q[1:].copy(), "x": X[-1].copy()}


class KinematicPlant:
    """The optimiser's own motion model (:mod:`cobra_cli.robot.body_model`) as the plant: eq. (9)
    with the exact eq. (7) threshold (not the smoothed weights), stepped at the CPG rate.

    State: com (2,), psi (level-frame heading), CPG state x (3n,); same observed quantities as
    :class:`RobotMotionPlant`."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start):
        self.desc, self.model = desc, model
        self.cpg = CPG(desc.n_joints, cpg_settings)
        self.dt = self.cpg.dt
        self.x = self.cpg.initial_state()
        self.com = np.asarray(start[:2], float).copy()
        self.psi = float(start[2])  # straight body: the principal axis is the head's axis
        self.t = 0.0
        self.q = np.zeros(desc.n_joints)
        _, th, half, _, z, self.bc = model.evaluate(self.q, self.q)
        self.heading, self.height = self.psi + th, z
        self.Delta = half - desc.radius

    def advance(self, U: np.ndarray):
        """Apply the inputs U (n, 3n-1), one row per CPG step (:func:`kinematic_chunk`); returns (t, com
        (n, 3), heading, Delta (n, 3), box_center (n, 3), q (n, n_joints)) after each step."""
        r = kinematic_chunk(self.model, self.cpg, self.x, self.q, self.com, self.psi, self.t, U)
        self.x, self.q, self.t = r["x"], r["q"][-1].copy(), float(r["t"][-1])
        self.com, self.psi = r["com"][-1].copy(), float(r["psi"][-1])
        self.bc, self.height = r["bc"][-1].copy(), float(r["z"][-1])
        self.heading, self.Delta = float(r["heading"][-1]), r["Delta"][-1].copy()
        T = len(r["t"])
        return (r["t"], np.column_stack([r["com"], r["z"]]), r["heading"], r["Delta"],
                np.column_stack([r["bc"], np.zeros(T)]), r["q"])

    def level_psi(self, u: np.ndarray) -> float:
        return self.psi


def hold_idle_yaw_phases(g: np.ndarray, g_prev: np.ndarray, yaw_idle_rad: float) -> np.ndarray:
    """With the yaw wave idle (amplitude g[1] below ``yaw_idle_rad``), its phase numbers (yaw offset g[3],
    offset gradient g[5]) do not move any joint, so keep the values in force (g_prev) instead of sending
    the optimiser's arbitrary ones: a change of them still changes the CPG's phase inputs phi, and the
    phase-locking transient (slowest mode ~2.5 s) then disturbs the pitch wave's relative phases, and the
    shared ramp (CPGSchedule.then) lengthens every other change of the command."""
    g = np.array(g, float)
    if g[1] < yaw_idle_rad and g_prev is not None:
        g[3], g[5] = g_prev[3], g_prev[5]
    return g


def limit_servo_speed(g: np.ndarray, desc: RobotDescription, fraction: float) -> np.ndarray:
    """Saturate the command before it is sent: scale the pitch (g[0]) and yaw (g[1]) wave amplitudes so
    that their steady joint speed a * 2 pi f (g[4] in Hz) stays below ``fraction`` of the servos'
    velocity limit; the remaining headroom absorbs the CPG's ramp transients. (As an NMPC constraint
    the same bound made the narrow-corridor run fail, so it acts on the output, like any actuator
    saturation; the optimiser sees the saturated gait as its warm start and current input.)"""
    g = np.array(g, float)
    w = 2 * np.pi * g[4]
    for i, joints in ((0, desc.pitch_joints), (1, desc.yaw_joints)):
        if len(joints) and w > 0:
            a_max = fraction * float(np.min(desc.velocity_limit[joints])) / w
            g[i] = min(g[i], a_max)
    return g


def send_within_limits(g, pl, sched, u_cur, cpg_settings: CPGSettings, desc: RobotDescription, check_s: float,
                       shrink: float = 0.9, tries: int = 12):
    """Schedule the gait numbers g after ``sched`` (None: from rest, phase-locked, :func:`start_state`) so
    that the CPG's joint speeds over the next ``check_s`` (the ramp transients included) stay within the
    servos' velocity limit: both wave amplitudes are scaled by ``shrink`` until they do (a steady-speed
    bound alone, :func:`limit_servo_speed`, let a ramp overshoot to 3.106 rad/s against 3.1).

    Returns (g as sent, the new schedule, the CPG state to continue from, number of reductions)."""
    dt = pl.cpg.dt
    k0 = int(round(pl.t / dt))
    n = max(1, int(round(check_s / dt)))
    g = np.array(g, float)
    for i in range(tries + 1):
        u_new = gait_vectors(g, desc)
        if sched is None:
            trial = CPGSchedule(np.array([0.0]), np.asarray(u_cur, float)[None, :]).then(0.0, u_new, cpg_settings)
            x0 = start_state(pl.cpg, trial)
        else:
            trial, x0 = sched.then(pl.t, u_new, cpg_settings), pl.x
        _, _, qd = pl.cpg.rollout(x0, trial.step_inputs(k0 + n, dt)[k0:])
        if i == tries or np.all(np.abs(qd) <= 0.995 * desc.velocity_limit):
            return g, trial, x0, i
        g[0] *= shrink
        g[1] *= shrink
    raise AssertionError("unreachable")


# ---- result ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitPlanResult:
    """Closed-loop gait plan.

    t (T,), com (T, 3), heading (T,), box_half_extents (T, 3), box_center (T, 2) (the box's centre in
    CoM-frame coordinates: the box is not centred on the CoM), corridor_index (T,) at the plant rate
    decimated by ``traj_decimation`` (:func:`decimation_index`: the last sample, the state scored by
    the metrics, is always kept); schedule: the CPG inputs actually sent; joints_t (J,), joints_q (J, n)
    at the CPG rate; solve_ms (S,) per NMPC solve; gait_numbers (S, 6) chosen (nmpc.GAIT_NAMES); metrics dict."""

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


def _violation(corners: np.ndarray, polys: list[Polygon]) -> float:
    """Max distance (m) any point of the boxes (corners (T, 4, 2)) lies outside the union of the corridor
    polygons (:func:`cobra_cli.planning.containment.box_violation`)."""
    from cobra_cli.planning.containment import box_violation

    return box_violation(corners, [P.vertices for P in polys])


def _mujoco_plant(desc, cpg_settings, model, start, world=None, **kw):
    from cobra_cli.control.mujoco_plant import MujocoPlant  # MuJoCo is imported only when used

    return MujocoPlant(desc, cpg_settings, model, start, world=world, **kw)


PLANTS = {"kinematic": KinematicPlant, "motion": RobotMotionPlant, "mujoco": _mujoco_plant}


def predicted_excess(pl, model: BodyModel, sched: CPGSchedule, x0: np.ndarray, psi: float, seconds: float,
                     polys: list[Polygon]) -> float:
    """Safety check of a command: the box over the next ``seconds`` under the schedule ``sched`` from CPG
    state x0, predicted with the exact motion model (:func:`kinematic_chunk`: eq. 9 with the exact eq. 7
    threshold, not the optimiser's smoothed one) from the plant's observed CoM, level heading psi and
    joints; returns :func:`corridor_excess` of its corners (<= 0: inside the corridor throughout).
    For the kinematic plant the prediction is the plant's own motion; for the others it is the model."""
    dt = pl.cpg.dt
    k0 = int(round(pl.t / dt))
    n = max(1, int(round(seconds / dt)))
    r = kinematic_chunk(model, pl.cpg, x0, pl.q, pl.com, psi, pl.t, sched.step_inputs(k0 + n, dt)[k0:])
    return corridor_excess(polys, body_box_corners(r["com"], r["heading"], r["Delta"], r["bc"], pl.desc.radius))


def _solve_in(mpc: NMPC, polys: list[Polygon], i: int, corners: np.ndarray, s: NMPCSettings, obs: tuple,
              g_prev: np.ndarray, starts: list[np.ndarray], margin_extra: float = 0.0,
              active: Polygon | None = None, **kw):
    """The NMPC solve with polygon i active (the next one for its next-polygon term) from the observed
    ``obs`` = (CPG state, CoM, level heading, P_des); v0 = the present box's excess over polygon i (or,
    with corridor_union, over its union with the next). ``active``: constrain the box by this polygon
    instead of polygon i (a bridge polygon inside the corridor, :func:`bridge_for`)."""
    Pn = polys[min(i + 1, len(polys) - 1)]
    P = polys[i] if active is None else active
    if s.corridor_union and active is None:
        v0 = union_excess(polys, i, corners)
    else:
        v0 = float(np.max(corner_excess(P, corners)))
    return mpc.solve(*obs, P.A, P.b, g_prev, starts, A_next=Pn.A, b_next=Pn.b, v0=v0,
                     margin_extra=margin_extra, **kw)


def bridge_for(union, corners: np.ndarray, target: np.ndarray, bounds, planning, max_sides: int,
               grow_m: float = 0.0) -> Polygon | None:
    """The bridge polygon (planning/bridge.py: convex, inside the corridor's ``union``, holding the box
    ``corners`` (4, 2), grown toward ``target`` (2,)) as a :class:`Polygon`, or None when there is none or it
    has more sides than the NMPC's padded rows ``max_sides``; ``grow_m``: the margin the polygon should leave
    around the box where the union has room (bridge_polygon)."""
    from cobra_cli.planning.bridge import bridge_polygon

    B = bridge_polygon(union, corners, target, bounds, planning, grow_m=grow_m)
    if B is None or len(B.b) > max_sides:
        return None
    return as_polygons([B])[0]


def _command(g, pl, sched, u, cpg_settings: CPGSettings, desc: RobotDescription, s: NMPCSettings):
    """Gait numbers g as they will be sent: saturated (:func:`limit_servo_speed`) and scheduled within the
    servo limits over the horizon (:func:`send_within_limits`) -> (g, schedule, CPG state, reductions)."""
    return send_within_limits(limit_servo_speed(g, desc, s.servo_velocity_fraction), pl, sched, u, cpg_settings,
                              desc, s.horizon_steps * s.step_s)


def loop_time_limit(s: NMPCSettings, path: np.ndarray) -> float:
    """Simulated-time budget of one run (s): time_limit_s, or time_limit_per_m_s per metre of the nominal
    path (M, 2) where that is more (a 16 m path on a 20 m map took 117 s of the 150)."""
    from cobra_cli.planning.geometry import path_length

    return max(float(s.time_limit_s), float(s.time_limit_per_m_s) * path_length(np.asarray(path, float).reshape(-1, 2)))


def make_plant(plant: str, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start, world,
               rom_settings=None, mujoco_settings=None):
    """The closed loop's plant named ``plant`` (PLANTS) at the pose ``start`` (x, y, heading); the motion
    and MuJoCo plants take the ROM settings, the MuJoCo plant also the map and its settings."""
    kw = {}
    if plant in ("motion", "mujoco") and rom_settings is not None:
        kw["rom_settings"] = rom_settings
    if plant == "mujoco":
        kw["world"] = world
        if mujoco_settings is not None:
            kw["settings"] = mujoco_settings
    return PLANTS[plant](desc, cpg_settings, model, tuple(start), **kw)


def run_closed_loop(
    world,
    path,
    corridor,
    settings: NMPCSettings,
    desc: RobotDescription,
    cpg_settings: CPGSettings,
    plant: str = "kinematic",
    progress: bool = True,
    time_limit_s: float | None = None,
    nmpc: NMPC | None = None,
    traj_decimation: int = 10,
    planning=None,
    rom_settings=None,
    mujoco_settings=None,
) -> GaitPlanResult:
    """Run the receding-horizon loop from ``world.start`` to ``world.goal``.

    path (M, 2): nominal CoM path; corridor: convex polygons in path order (see :func:`as_polygons`).
    plant: "kinematic" (the optimiser's motion model with the exact contact threshold, 200 Hz) or
    "motion" (robot/motion.py's MotionModel: exact ground rule and rolling contacts, 200 Hz).
    planning: PlanningSettings of the bridge polygons (settings.bridge_polygon; default configs/planning.yaml);
    rom_settings: ROMSettings of the motion and MuJoCo plants, mujoco_settings: MujocoSettings of the MuJoCo
    plant (None: configs/)."""
    if plant not in PLANTS:
        from cobra_cli.errors import InvalidInput

        raise InvalidInput(f"plant {plant!r}: not wired to the NMPC loop (one of {', '.join(PLANTS)})")
    wall0 = time.perf_counter()
    s = settings
    polys = as_polygons(corridor)
    path = np.asarray(path, float)
    goal = np.asarray(world.goal, float)
    tol = float(world.goal_tolerance)
    T_lim = loop_time_limit(s, path) if time_limit_s is None else time_limit_s
    model = BodyModel.from_settings(desc, s)
    mpc = nmpc or NMPC(desc, cpg_settings, s)
    pl = make_plant(plant, desc, cpg_settings, model, tuple(world.start), world, rom_settings, mujoco_settings)
    steps_per_update = max(1, int(round(s.update_s / pl.dt)))
    check_on = s.safety_check_s > 0 and plant in s.safety_check_plants
    union = None
    if s.bridge_polygon and len(polys) > 1:
        from cobra_cli.planning.containment import union_of
        from cobra_cli.planning.settings import load_planning_settings

        union = union_of([P.vertices for P in polys])
        planning = planning or load_planning_settings()
    n_bridge, bridge_ms = 0, []  # bridge polygons used, and the time to build each (not in solve_ms)
    presets = [np.asarray(v, float) for v in s.presets.values()]
    g_hold = np.asarray(s.hold, float)
    g_last, good = g_hold.copy(), False
    tail = np.zeros(0)  # the last solution's later pieces (gait_pieces > 1): warm start with g_last
    u = gait_vectors(g_last, desc)  # the input row in force
    sched: CPGSchedule | None = None  # what is actually sent: each update as a rate-limited ramp
    solve_ms, gait_log = [], []
    logs = {"t": [pl.t], "com": [[*pl.com, pl.height]], "heading": [pl.heading], "Delta": [pl.Delta],
            "bc": [np.zeros(3)], "q": [pl.q.copy()], "idx": []}
    consecutive, total_fail, recoveries, shrinks, n_href = 0, 0, 0, 0, 0
    safety_flagged = safety_resolved = safety_kept = 0
    status, reason = "failed", "time limit"
    prog = task = None
    if progress:
        from rich.progress import BarColumn, TextColumn

        from cobra_cli.io import stderr_progress

        prog = stderr_progress(
            TextColumn("gait"), BarColumn(), TextColumn("t={task.fields[t]:.1f}s  d={task.fields[d]:.2f}m")
        )
        prog.start()
        task = prog.add_task("nmpc", total=T_lim, t=0.0, d=float(np.linalg.norm(goal - pl.com)))
    try:
        while True:
            dist = float(np.linalg.norm(goal - pl.com))
            if dist <= tol:
                status, reason = "reached", ""
                break
            if pl.t >= T_lim - 1e-9:
                status, reason = "failed", f"time limit {T_lim:.1f} s reached, {dist:.2f} m from the goal"
                break
            # ---- NMPC solve from the observed state
            half = np.asarray(pl.Delta[:2]) + desc.radius  # the box the corridor holds (body_box_corners)
            bc0 = np.asarray(pl.bc[:2]) if hasattr(pl, "bc") else np.zeros(2)
            corners = box_corners(pl.com, pl.heading, half, bc0)
            cands = (union_polygons if s.corridor_union else holding_polygons)(polys, corners, pl.com)
            p_des = goal if dist <= s.lookahead_m or len(path) < 2 else lookahead_point(path, pl.com, s.lookahead_m)
            nsol = len(solve_ms)
            starts = [np.concatenate([g_last, tail])] if good else []
            if not good or consecutive > 0 or (s.multistart_every > 0 and nsol % s.multistart_every == 0):
                starts += presets
            if not starts:
                starts = [g_hold]
            psi = pl.level_psi(u)
            psi_ref = None if s.w_heading <= 0 else reference_heading(
                polys, goal, half, pl.heading, s.corridor_margin_m, getattr(world, "goal_heading", None), tol)
            if psi_ref is None and s.transition_heading:
                psi_ref = transition_heading(polys, cands[0], path, half, pl.heading, s.corridor_margin_m)
            n_href += psi_ref is not None
            # The active polygon: the furthest one holding the box, unless the box cannot stay in it over the
            # horizon (no feasible solve: it only just fits, or the gait in force is too wide for it); then
            # the previous one holding the box as well (at most 2 tries; solve time = their sum), while the
            # next-polygon term (nmpc.py) steers the box into the other.
            # With bridge_polygon, first a convex polygon inside the corridor's union that holds the box
            # now, grown toward P_des: the box can then cross into the next polygon where the overlap of
            # the two is too small for it (planning/bridge.py).
            first, ms, g_prev = None, 0.0, g_last  # g_last: the command in force
            obs, kw = (pl.x, pl.com, psi, p_des), {"u_cur": u, "psi_des": psi_ref}
            tries = [(i, None) for i in cands[: 2 if s.polygon_fallback else 1]]
            if union is not None:
                t_b = time.perf_counter()
                B = bridge_for(union, corners, p_des, world.bounds, planning, mpc.K, s.bridge_grow_m)
                bridge_ms.append(1e3 * (time.perf_counter() - t_b))
                if B is not None:  # then a static polygon only if it holds the box (else its v0 is large)
                    tries = [(cands[0], B)] + [(i, None) for i, _ in tries
                                               if np.max(corner_excess(polys[i], corners)) <= 1e-3][:1]
            for idx, act in tries:
                sol = _solve_in(mpc, polys, idx, corners, s, obs, g_prev, starts, active=act, **kw)
                ms += sol.solve_ms
                if sol.ok and not sol.status.startswith("recovery"):
                    break
                first = first or (idx, act, sol)
            else:
                idx, act, sol = first
            n_bridge += act is not None
            solve_ms.append(ms)
            if sol.ok:
                g_last, good, consecutive = hold_idle_yaw_phases(sol.g, g_last, s.yaw_idle_rad), True, 0
                tail = sol.w[N_GAIT:]
                recoveries += sol.status.startswith("recovery")
            else:
                consecutive += 1
                total_fail += 1
                log.info("NMPC solve %d failed (%s); keeping the last good parameters", nsol, sol.status)  # counted: metrics.solver_failures
                if consecutive >= s.max_failures:
                    status, reason = "failed", f"{consecutive} consecutive NMPC failures: {sol.status}"
                    break
            g_try, trial, x0, n_shr = _command(g_last, pl, sched, u, cpg_settings, desc, s)
            if check_on:
                # safety check (exact model): a command predicted to take the box further out of the
                # corridor than it is now is re-solved with a larger margin, else the schedule in force
                # is kept if it is predicted to do better
                e_now = max(corridor_excess(polys, corners), 0.0)
                ex = predicted_excess(pl, model, trial, x0, psi, s.safety_check_s, polys)
                extra, n_try = 0.0, 0
                while ex > e_now + 1e-4 and n_try < s.safety_resolves:
                    n_try += 1
                    extra += ex - e_now + s.corridor_margin_m
                    sol2 = _solve_in(mpc, polys, idx, corners, s, obs, g_prev, [g_try, *starts], extra, act, **kw)
                    solve_ms[-1] += sol2.solve_ms
                    if not sol2.ok:
                        continue
                    c2 = _command(hold_idle_yaw_phases(sol2.g, g_prev, s.yaw_idle_rad), pl, sched, u, cpg_settings,
                                  desc, s)
                    ex2 = predicted_excess(pl, model, c2[1], c2[2], psi, s.safety_check_s, polys)
                    if ex2 < ex:
                        (g_try, trial, x0, n_shr), ex = c2, ex2
                        safety_resolved += 1
                if (ex > e_now + 1e-4 and sched is not None
                        and predicted_excess(pl, model, sched, pl.x, psi, s.safety_check_s, polys) < ex):
                    g_try, trial, x0, n_shr = g_prev, sched, pl.x, 0
                    safety_kept += 1
                safety_flagged += n_try > 0
            g_last, sched, pl.x = g_try, trial, x0
            shrinks += n_shr
            gait_log.append(np.asarray(g_last, float))
            # ---- advance the plant (stop at the goal or the time limit inside the chunk)
            n_adv = min(steps_per_update, max(1, int(round((T_lim - pl.t) / pl.dt))))
            k0 = int(round(pl.t / pl.dt))
            U_steps = sched.step_inputs(k0 + n_adv, pl.dt)[k0:]
            u = U_steps[-1]
            t, com, hd, De, bc, q = pl.advance(U_steps)
            d = np.linalg.norm(com[:, :2] - goal[None, :], axis=1)
            hit = np.nonzero(d <= tol)[0]
            keep = int(hit[0]) + 1 if hit.size else len(t)
            for key, arr in (("t", t), ("com", com), ("heading", hd), ("Delta", De), ("bc", bc), ("q", q)):
                logs[key].extend(arr[:keep])
            logs["idx"].extend([idx] * keep)
            if hit.size:
                pl.com = com[keep - 1, :2].copy()
                pl.t = float(t[keep - 1])
            if prog is not None:
                prog.update(task, completed=min(pl.t, T_lim), t=pl.t, d=float(np.linalg.norm(goal - pl.com)))
    finally:
        if prog is not None:
            prog.stop()
    T, com, hd, De, bc, idx_all = log_arrays(logs)
    # the robot's box (eq. 6 about its centre, plus the link radius) at every plant sample, against the
    # union of the corridor polygons
    viol = _violation(body_box_corners(com, hd, De, bc, desc.radius), polys)
    sm = np.asarray(solve_ms, float)
    wall = time.perf_counter() - wall0
    if sched is None:
        sched = CPGSchedule(np.array([0.0]), u[None, :])
    metrics = {
        "reached": status == "reached",
        "final_distance_m": float(np.linalg.norm(goal - com[-1, :2])),
        "corridor_violation_max_m": viol,
        "nmpc_solve_ms": solve_ms_summary(sm),
        "nmpc_solves": int(sm.size),
        "solver_failures": int(total_fail),
        "nmpc_recoveries": int(recoveries),  # infeasible solves accepted because they reduce the violation
        "heading_reference_solves": int(n_href),  # solves with the heading reference on
        "bridge_polygon_solves": int(n_bridge),  # solves whose box constraint was a bridge polygon
        "bridge_polygon_ms": {"median": float(np.median(bridge_ms)) if bridge_ms else 0.0,
                              "max": float(np.max(bridge_ms)) if bridge_ms else 0.0},
        "servo_amplitude_reductions": int(shrinks),  # commands scaled down by send_within_limits
        "safety_check": {"flagged": int(safety_flagged), "resolved": int(safety_resolved), "kept": int(safety_kept)},
        "plan_wall_s": wall,
        "traverse_time_s": float(T[-1]),
        **(pl.metrics() if hasattr(pl, "metrics") else {}),  # plant-specific (MuJoCo: wall contacts)
    }
    sl = decimation_index(len(T), traj_decimation)
    return GaitPlanResult(
        status=status,
        reason=reason,
        t=T[sl],
        com=com[sl],
        heading=hd[sl],
        box_half_extents=De[sl],
        box_center=bc[sl, :2],
        corridor_index=idx_all[sl],
        schedule=sched,
        joints_t=T,
        joints_q=np.asarray(logs["q"]),
        joint_names=desc.joint_names,
        solve_ms=sm,
        gait_numbers=np.asarray(gait_log).reshape(-1, N_GAIT),
        metrics=metrics,
    )
