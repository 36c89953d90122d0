"""Queries of a corridor (convex polygons in path order) that the closed loops ask at each solve: which
polygon holds the box, how far a box lies outside, at which heading it fits best, the look-ahead point
along the nominal path, the bridge polygon between two polygons."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobra_cli.robot.rom import box_corners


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
    outside of (docs/MEASUREMENTS.md: why not the polygon the box is least outside of)."""
    inside_box = [i for i, P in enumerate(polys) if np.all(corner_excess(P, corners) <= tol)]
    if inside_box:
        return inside_box[::-1]
    out = [float(np.max(P.A @ com - P.b)) for P in polys]
    inside = [i for i, o in enumerate(out) if o <= 0]
    return [inside[-1] if inside else int(np.argmin(out))]


def corridor_excess(polys: list[Polygon], corners: np.ndarray) -> float:
    """How far (m, the largest row A c - b) the points (..., M, 2) lie outside every corridor polygon at
    worst; <= 0: each point inside some polygon (the union of the corridor, which is obstacle-free).
    For box corners this is a lower bound on how far the box is out: the union is not convex (the
    metric, containment.box_violation, measures the whole box); the safety check uses the corners."""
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


def box_violation_max(corners: np.ndarray, polys: list[Polygon]) -> float:
    """Max distance (m) any point of the boxes (corners (T, 4, 2)) lies outside the union of the corridor
    polygons (:func:`cobra_cli.planning.containment.box_violation`)."""
    from cobra_cli.planning.containment import box_violation

    return box_violation(corners, [P.vertices for P in polys])

