"""Receding-horizon closed loop: read the plant state, solve the NMPC, send the parameters to the CPG,
advance the plant, repeat until the CoM is within the goal tolerance or the time limit.

The default plant is the kinematic motion model at the CPG rate (200 Hz) with the exact contact
threshold of eq. (7) (:class:`KinematicPlant`); the optimiser uses the same model with smoothed
contacts. A solver failure keeps the last good parameters (or the hold gait before any), is logged and
counted; after ``max_failures`` consecutive failures the run stops with status "failed".
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from cobra_cli.control.body_model import BodyModel
from cobra_cli.control.nmpc import NMPC, NMPCSettings, gait_vectors
from cobra_cli.robot.cpg import CPG, CPGSchedule, CPGSettings
from cobra_cli.robot.description import RobotDescription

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


def box_corners(com: np.ndarray, heading: float, half: np.ndarray) -> np.ndarray:
    """(4, 2) corners of the rotated bounding box (eq. 6) at ``com`` with ``heading``."""
    c, s = np.cos(heading), np.sin(heading)
    R = np.array([[c, -s], [s, c]])
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], float)
    return com[None, :] + (signs * half[None, :2]) @ R.T


def active_polygon(polys: list[Polygon], corners: np.ndarray, com: np.ndarray, tol: float = 1e-3) -> int:
    """Furthest polygon (path order) that holds the whole box; else the furthest holding the CoM; else
    the polygon the CoM is least outside of."""
    inside_box = [i for i, P in enumerate(polys) if np.all(corners @ P.A.T - P.b <= tol)]
    if inside_box:
        return inside_box[-1]
    out = [float(np.max(P.A @ com - P.b)) for P in polys]
    inside = [i for i, o in enumerate(out) if o <= 0]
    return inside[-1] if inside else int(np.argmin(out))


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
class KinematicPlant:
    """Kinematic motion model (eq. 9, exact eq. 7 contacts) stepped at the CPG rate.

    State: com (2,), psi (level-frame heading), CPG state x (3n,). Inputs: CPG u (3n-1,)."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel,
                 com0, psi0: float):
        self.desc, self.model = desc, model
        self.cpg = CPG(desc.n_joints, cpg_settings)
        self.dt = self.cpg.dt
        self.x = self.cpg.initial_state()
        self.com = np.asarray(com0, float).copy()
        self.psi = float(psi0)
        self.t = 0.0
        self._last = None

    def observe(self, u: np.ndarray):
        """(q, twist, theta_p, half (3,), contacts (N,), height) at the current state."""
        q, qd, _ = self.cpg.joints(self.x, u)
        tw, th, half, C, z = self.model.evaluate(q, qd)
        return q, tw, th, half, C, z

    def step(self, u: np.ndarray):
        q, tw, th, half, C, z = self.observe(u)
        pm = self.psi + 0.5 * self.dt * tw[2]
        c, s = np.cos(pm), np.sin(pm)
        self.com = self.com + self.dt * np.array([c * tw[0] - s * tw[1], s * tw[0] + c * tw[1]])
        self.psi += self.dt * tw[2]
        self.x = self.cpg.step(self.x, u)
        self.t += self.dt
        return q, th, half, C, z


# ---- result ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitPlanResult:
    """Closed-loop gait plan.

    t (T,), com (T, 3), heading (T,), box_half_extents (T, 3), corridor_index (T,) at the plant rate
    decimated by ``traj_decimation``; schedule: the CPG inputs actually sent; joints_t (J,), joints_q (J, n)
    at the CPG rate; solve_ms (S,) per NMPC solve; gait_numbers (S, 5) chosen; metrics dict."""

    status: str
    reason: str
    t: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    box_half_extents: np.ndarray
    corridor_index: np.ndarray
    schedule: CPGSchedule
    joints_t: np.ndarray
    joints_q: np.ndarray
    joint_names: list[str]
    solve_ms: np.ndarray
    gait_numbers: np.ndarray
    metrics: dict = field(default_factory=dict)


def _violation(corners: np.ndarray, polys: list[Polygon]) -> float:
    """Max distance (m) any corner (T, 4, 2) lies outside the union of the corridor polygons."""
    import shapely
    from shapely.geometry import Polygon as SP
    from shapely.ops import unary_union

    U = unary_union([SP(P.vertices) for P in polys])
    pts = shapely.points(corners.reshape(-1, 2))
    d = shapely.distance(U, pts)
    return float(np.max(d, initial=0.0))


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
) -> GaitPlanResult:
    """Run the receding-horizon loop from ``world.start`` to ``world.goal``.

    path (M, 2): nominal CoM path; corridor: convex polygons in path order (see :func:`as_polygons`)."""
    if plant != "kinematic":
        from cobra_cli.errors import InvalidInput

        raise InvalidInput(f"--plant {plant}: not wired to the NMPC loop (only 'kinematic' is)")
    wall0 = time.perf_counter()
    s = settings
    polys = as_polygons(corridor)
    path = np.asarray(path, float)
    goal = np.asarray(world.goal, float)
    tol = float(world.goal_tolerance)
    T_lim = s.time_limit_s if time_limit_s is None else time_limit_s
    model = BodyModel(desc, s.model)
    mpc = nmpc or NMPC(desc, cpg_settings, s)
    x0, y0, yaw0 = world.start
    pl = KinematicPlant(desc, cpg_settings, model, (x0, y0), 0.0)
    # the level frame's heading psi for a straight body equals the start yaw (theta_p = 0)
    pl.psi = float(yaw0)
    steps_per_update = max(1, int(round(s.update_s / pl.dt)))
    presets = [np.asarray(v, float) for v in s.presets.values()]
    g_hold = np.asarray(s.hold, float)
    g_last, good = g_hold.copy(), False
    u = gait_vectors(g_last, desc)
    sched_t, sched_U = [], []
    T_log, C_log, H_log, B_log, I_log, corners_all, q_log, qt_log = [], [], [], [], [], [], [], []
    solve_ms, gait_log = [], []
    failures, consecutive, total_fail = 0, 0, 0
    status, reason = "failed", "time limit"
    k_plant = 0
    prog = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn

        prog = Progress(TextColumn("gait"), BarColumn(), TextColumn("t={task.fields[t]:.1f}s  d={task.fields[d]:.2f}m"),
                        transient=True)
        prog.start()
        task = prog.add_task("nmpc", total=T_lim, t=0.0, d=float(np.linalg.norm(goal - pl.com)))
    try:
        while True:
            q, tw, th, half, C, z = pl.observe(u)
            heading = pl.psi + th
            corners = box_corners(pl.com, heading, half)
            dist = float(np.linalg.norm(goal - pl.com))
            if dist <= tol:
                status, reason = "reached", ""
                break
            if pl.t >= T_lim - 1e-9:
                status, reason = "failed", f"time limit {T_lim:.1f} s reached, {dist:.2f} m from the goal"
                break
            # ---- NMPC solve
            idx = active_polygon(polys, corners, pl.com)
            P = polys[idx]
            p_des = lookahead_point(path, pl.com, s.lookahead_m) if len(path) > 1 else goal
            if np.linalg.norm(goal - pl.com) <= s.lookahead_m:
                p_des = goal
            starts = [g_last] if good else []
            nsol = len(solve_ms)
            if not good or consecutive > 0 or (s.multistart_every > 0 and nsol % s.multistart_every == 0):
                starts += presets
            if not starts:
                starts = presets or [g_hold]
            sol = mpc.solve(pl.x, pl.com, pl.psi, p_des, P.A, P.b, g_last, starts)
            solve_ms.append(sol.solve_ms)
            if sol.ok:
                g_last, good, consecutive = sol.g, True, 0
            else:
                consecutive += 1
                total_fail += 1
                log.warning("NMPC solve %d failed (%s); keeping the last good parameters", nsol, sol.status)
                if consecutive >= s.max_failures:
                    status, reason = "failed", f"{consecutive} consecutive NMPC failures: {sol.status}"
                    break
            gait_log.append(np.asarray(g_last, float))
            u = gait_vectors(g_last, desc)
            sched_t.append(pl.t)
            sched_U.append(u.copy())
            # ---- advance the plant
            for _ in range(steps_per_update):
                q, th, half, C, z = pl.step(u)
                heading_k = pl.psi + th  # heading after the step uses the pre-step shape (within 5 ms)
                qt_log.append(pl.t - pl.dt)
                q_log.append(q)
                corners_all.append(box_corners(pl.com, heading_k, half))
                if k_plant % traj_decimation == 0:
                    T_log.append(pl.t - pl.dt)
                    C_log.append([pl.com[0], pl.com[1], z])
                    H_log.append(heading_k)
                    B_log.append(half)
                    I_log.append(idx)
                k_plant += 1
                if np.linalg.norm(goal - pl.com) <= tol or pl.t >= T_lim - 1e-9:
                    break
            if prog is not None:
                prog.update(task, completed=min(pl.t, T_lim), t=pl.t, d=float(np.linalg.norm(goal - pl.com)))
    finally:
        if prog is not None:
            prog.stop()
    failures = total_fail
    # final sample
    q, tw, th, half, C, z = pl.observe(u)
    T_log.append(pl.t)
    C_log.append([pl.com[0], pl.com[1], z])
    H_log.append(pl.psi + th)
    B_log.append(half)
    I_log.append(active_polygon(polys, box_corners(pl.com, pl.psi + th, half), pl.com))
    qt_log.append(pl.t)
    q_log.append(q)
    corners_all.append(box_corners(pl.com, pl.psi + th, half))
    viol = _violation(np.asarray(corners_all), polys)
    sm = np.asarray(solve_ms, float)
    wall = time.perf_counter() - wall0
    if not sched_t:
        sched_t, sched_U = [0.0], [u]
    metrics = {
        "reached": status == "reached",
        "final_distance_m": float(np.linalg.norm(goal - pl.com)),
        "corridor_violation_max_m": viol,
        "nmpc_solve_ms": {
            "median": float(np.median(sm)) if sm.size else 0.0,
            "p95": float(np.percentile(sm, 95)) if sm.size else 0.0,
            "max": float(np.max(sm)) if sm.size else 0.0,
        },
        "nmpc_solves": int(sm.size),
        "solver_failures": int(failures),
        "plan_wall_s": wall,
        "traverse_time_s": float(pl.t),
    }
    return GaitPlanResult(
        status=status,
        reason=reason,
        t=np.asarray(T_log),
        com=np.asarray(C_log),
        heading=np.asarray(H_log),
        box_half_extents=np.asarray(B_log),
        corridor_index=np.asarray(I_log, int),
        schedule=CPGSchedule(np.asarray(sched_t) - 0.0, np.asarray(sched_U)),
        joints_t=np.asarray(qt_log),
        joints_q=np.asarray(q_log),
        joint_names=desc.joint_names,
        solve_ms=sm,
        gait_numbers=np.asarray(gait_log).reshape(-1, 5),
        metrics=metrics,
    )


def open_polygon(world, margin: float = 0.0) -> list[np.ndarray]:
    """The map bounds as one polygon (a corridor for maps without obstacles), vertices (4, 2)."""
    x0, y0, x1, y1 = world.bounds
    return [np.array([[x0 + margin, y0 + margin], [x1 - margin, y0 + margin], [x1 - margin, y1 - margin],
                      [x0 + margin, y1 - margin]])]
