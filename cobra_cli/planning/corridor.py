"""Safety corridor: a chain of convex obstacle-free polygons along the nominal CoM path.

Ellipse decomposition after Liu et al. 2017 ("safe flight corridors", cited by the paper for the corridor
that bounds the footprint box of eq. (6)), but on the exact obstacle geometry (convex polygon pieces and
exact discs) instead of sampled points:

1. The path is split into segments no longer than ``corridor_max_segment_m``; one polygon per segment.
2. A local box around the segment (``corridor_box_margin_m`` beyond its ends and to its sides), clipped
   by the map bounds, bounds the polygon; polygon pieces are clipped to it.
3. Ellipse: semi-major axis a = half the segment along it, starting as the circle of radius a; its minor
   axis shrinks until the ellipse touches the nearest obstacle (closed form per polygon edge/vertex).
4. Half-planes: repeatedly take the obstacle piece closest to the segment in the ellipse metric among
   those not yet cut off, and add the half-plane tangent to the ellipse's level set at that closest
   point, moved to touch the piece exactly (its support value: min over vertices, or n.c - r for a
   disc), so that the piece lies entirely outside. Pieces already outside an earlier half-plane are
   dropped. Each piece is either dropped or gets its own half-plane, so no obstacle is left inside.
5. Keep set: if a tangent half-plane would cut into the "keep set" (the segment buffered by
   ``corridor_keep_radius_m``; for the first segment, where possible, the hull of the segment and the
   robot's initial straight body), the half-plane is replaced by the Euclidean separating one between
   the keep set and the piece (the body only needs a 1 mm gap). So every polygon contains its segment
   with a margin, and consecutive
   polygons share a disc around their common waypoint (a non-empty interior overlap); Liu's points
   version only guarantees the shared waypoint.

Circle obstacles use a circumscribed polygon (``corridor_circle_sides``) only to shrink the ellipse and to
pick the half-plane direction; the offsets use the exact circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPoint, Point, Polygon

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.settings import PlanningSettings

_EPS_OFFSET = 1e-9  # half-planes stop this far short of an obstacle (m), so touching is not overlap
_BODY_GAP = 1e-3  # the initial body is kept in the first polygon if it stays this far from obstacles (m)


@dataclass(frozen=True)
class CorridorPolygon:
    """One convex polygon {x : A x <= b} of the corridor.

    A: (K, 2) outward unit normals; b: (K,) offsets; vertices: (V, 2) counter-clockwise, no repeat;
    segment_index: index of the path segment (path[i] -> path[i+1]) it was grown from.
    """

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray
    segment_index: int

    def contains(self, p: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(self.A @ np.asarray(p, dtype=float) <= self.b + tol))

    def violation(self, p: np.ndarray) -> float:
        """Largest A p - b (<= 0 inside), m."""
        return float(np.max(self.A @ np.asarray(p, dtype=float) - self.b))

    @property
    def shape(self) -> Polygon:
        return Polygon(self.vertices)

    @property
    def area(self) -> float:
        x, y = self.vertices.T
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass(frozen=True)
class Corridor:
    """The safety corridor: polygons in path order, and the (split) path they were grown along.

    path: (N + 1, 2) waypoints; polygons[i] belongs to segment ``polygons[i].segment_index`` (= i here).
    prescribed: True when the polygons came from the map's ``corridor`` (then ``path`` chains the start,
    the centroids of consecutive overlaps and the goal).
    """

    polygons: tuple[CorridorPolygon, ...]
    path: np.ndarray
    prescribed: bool = False

    def __len__(self) -> int:
        return len(self.polygons)

    def containing(self, p: np.ndarray, tol: float = 1e-9) -> list[int]:
        """Indices of the polygons containing point p."""
        return [i for i, poly in enumerate(self.polygons) if poly.contains(p, tol)]

    def active_index(self, p: np.ndarray, hint: int = 0, tol: float = 1e-9) -> int:
        """Polygon to use at point p when progressing along the path.

        If p is in polygon ``hint``, the furthest polygon of the chain hint, hint+1, ... that still
        contains p; otherwise the containing polygon nearest to ``hint`` (ties: the later one); if no
        polygon contains p, the one it violates least.
        """
        hint = int(min(max(hint, 0), len(self.polygons) - 1))
        if self.polygons[hint].contains(p, tol):
            j = hint
            while j + 1 < len(self.polygons) and self.polygons[j + 1].contains(p, tol):
                j += 1
            return j
        inside = self.containing(p, tol)
        if inside:
            return min(inside, key=lambda i: (abs(i - hint), -i))
        return int(np.argmin([poly.violation(p) for poly in self.polygons]))

    def padded(self, k_max: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """All half-planes as fixed-size arrays: A (N, K, 2), b (N, K); unused rows are 0 x <= 1."""
        k = max(len(p.b) for p in self.polygons) if k_max is None else int(k_max)
        A = np.zeros((len(self.polygons), k, 2))
        b = np.ones((len(self.polygons), k))
        for i, p in enumerate(self.polygons):
            if len(p.b) > k:
                raise ValueError(f"polygon {i} has {len(p.b)} half-planes > k_max {k}")
            A[i, : len(p.b)] = p.A
            b[i, : len(p.b)] = p.b
        return A, b


# ------------------------------------------------------------------------------------------------------
# geometry helpers


def split_path(path: np.ndarray, max_len: float) -> np.ndarray:
    """Split every segment longer than max_len into equal pieces; drop repeated points. (M,2)->(N+1,2)."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    out = [path[0]]
    for q in path[1:]:
        p = out[-1]
        L = float(np.hypot(*(q - p)))
        if L <= 1e-12:
            continue
        n = max(1, math.ceil(L / max_len - 1e-9))
        for k in range(1, n + 1):
            out.append(p + (q - p) * (k / n))
    if len(out) == 1:
        out.append(out[0].copy())
    return np.asarray(out)


def clip_convex(verts: np.ndarray, labels: list[int], n: np.ndarray, off: float, label: int):
    """Clip a CCW convex polygon (V, 2) by {x : n.x <= off}; edge i (v_i -> v_i+1) carries labels[i].

    Returns (vertices, labels) of the clipped polygon (possibly empty).
    """
    m = len(verts)
    if m == 0:
        return verts, labels
    s = verts @ n - off
    if np.all(s <= 0):
        return verts, labels
    if np.all(s > 0):
        return np.zeros((0, 2)), []
    out: list[np.ndarray] = []
    lab: list[int] = []
    for i in range(m):
        j = (i + 1) % m
        si, sj = s[i], s[j]
        if si <= 0:
            out.append(verts[i])
            lab.append(labels[i])
            if sj > 0:  # leaving: the crossing point starts the new edge
                t = si / (si - sj)
                out.append(verts[i] + t * (verts[j] - verts[i]))
                lab.append(label)
        elif sj <= 0:  # entering
            t = si / (si - sj)
            out.append(verts[i] + t * (verts[j] - verts[i]))
            lab.append(labels[i])
    v = np.asarray(out)
    # drop repeated vertices (a clip through a vertex)
    keep = np.hypot(*(v - np.roll(v, -1, axis=0)).T) > 1e-12
    if keep.sum() < len(v):
        v = v[keep]
        lab = [x for x, k in zip(lab, keep, strict=True) if k]
    return v, lab


def _box_halfplanes(c: np.ndarray, u: np.ndarray, hx: float, hy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Oriented box centred at c, axis u, half sizes (hx, hy): CCW corners and the 4 edge half-planes
    (row i is the edge corner i -> corner i+1)."""
    w = np.array([-u[1], u[0]])
    corners = np.array([c - hx * u - hy * w, c + hx * u - hy * w, c + hx * u + hy * w, c - hx * u + hy * w])
    A = np.array([-w, u, w, -u])
    b = np.einsum("ij,ij->i", A, corners)
    return corners, A, b


def _support_min(verts: np.ndarray, n: np.ndarray) -> float:
    return float(np.min(verts @ n))


def _halfplanes_to_polygon(A: np.ndarray, b: np.ndarray, v: np.ndarray, lab: list[int], seg: int) -> CorridorPolygon:
    idx = []
    for x in lab:
        if x not in idx:
            idx.append(x)
    return CorridorPolygon(A[idx].copy(), b[idx].copy(), np.asarray(v, dtype=float), seg)


# ------------------------------------------------------------------------------------------------------
# the decomposition


@dataclass(frozen=True)
class _Pieces:
    """Obstacle pieces for one segment, concatenated: proxy polygons (clipped polygon pieces, or
    circumscribed polygons of discs) for the ellipse metric, and the exact discs for the supports.

    V: (T, 2) all vertices (world), piece k owns V[starts[k]:starts[k + 1]] (CCW); nxt: (T,) index of
    the next vertex of the same piece; disc: (P, 3) exact (cx, cy, r) rows, NaN for polygon pieces.
    """

    V: np.ndarray
    starts: np.ndarray
    nxt: np.ndarray
    disc: np.ndarray

    def __len__(self) -> int:
        return len(self.starts)

    def piece(self, k: int) -> np.ndarray:
        end = self.starts[k + 1] if k + 1 < len(self.starts) else len(self.V)
        return self.V[self.starts[k] : end]

    def supports(self, n: np.ndarray) -> np.ndarray:
        """min over each piece of n.x, exact for discs (n.c - r |n|), (P,)."""
        sup = np.minimum.reduceat(self.V @ n, self.starts)
        d = ~np.isnan(self.disc[:, 0])
        if np.any(d):
            sup[d] = self.disc[d, :2] @ n - self.disc[d, 2] * float(np.hypot(*n))
        return sup


def _circumscribed(cx: float, cy: float, r: float, sides: int) -> np.ndarray:
    ang = 2 * np.pi * np.arange(sides) / sides
    R = r / math.cos(math.pi / sides)
    return np.column_stack([cx + R * np.cos(ang), cy + R * np.sin(ang)])


def _gather(obs: ObstacleSet, box_v: np.ndarray, box_A: np.ndarray, box_b: np.ndarray, sides: int) -> _Pieces:
    """Pieces meeting the convex region {A x <= b} (vertices box_v), polygon pieces clipped to it."""
    verts: list[np.ndarray] = []
    disc: list = []
    lo, hi = box_v.min(axis=0), box_v.max(axis=0)
    if obs.polys:
        bb = obs.aabb
        cand = np.nonzero((bb[:, 0] <= hi[0]) & (bb[:, 2] >= lo[0]) & (bb[:, 1] <= hi[1]) & (bb[:, 3] >= lo[1]))[0]
        Vall, starts = obs.vertices
        side = Vall @ box_A.T - box_b <= 0  # (T, sides): vertex inside each side's half-plane
        inside = np.logical_and.reduceat(side.all(axis=1), starts)
        cut = np.logical_or.reduceat(side, starts, axis=0)  # piece has a vertex inside that side
        to_clip = []
        for k in cand:
            if inside[k]:
                verts.append(obs.polys[k])  # entirely inside: no clipping needed
                disc.append((np.nan, np.nan, np.nan))
            elif cut[k].all():  # not cut off by a single side: clip it
                to_clip.append(k)
        if to_clip:
            region = Polygon(box_v)
            clipped = shapely.intersection(np.asarray(obs.shapes, dtype=object)[to_clip], region)
            for g in clipped:
                for part in shapely.get_parts(g):
                    if isinstance(part, Polygon) and part.area > 1e-14:
                        c = np.asarray(part.exterior.coords[:-1], dtype=float)
                        if shapely.is_ccw(part.exterior) is False:
                            c = c[::-1]
                        verts.append(c)
                        disc.append((np.nan, np.nan, np.nan))
    D = obs.discs
    if len(D):
        near = (D[:, 0] + D[:, 2] >= lo[0]) & (D[:, 0] - D[:, 2] <= hi[0])
        near &= (D[:, 1] + D[:, 2] >= lo[1]) & (D[:, 1] - D[:, 2] <= hi[1])
        near &= np.all(D[:, :2] @ box_A.T - box_b < D[:, 2:3], axis=1)  # within r of every side's line
        if np.any(near):
            dist = shapely.distance(Polygon(box_v), shapely.points(D[near, :2]))
            for (cx, cy, r), dd in zip(D[near], dist, strict=True):
                if dd < r:  # the disc meets the region
                    verts.append(_circumscribed(cx, cy, r, sides))
                    disc.append((float(cx), float(cy), float(r)))
    if not verts:
        return _Pieces(np.zeros((0, 2)), np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros((0, 3)))
    sizes = np.array([len(v) for v in verts])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    idx = np.arange(sizes.sum())
    nxt = idx + 1
    ends = starts + sizes - 1
    nxt[ends] = starts
    return _Pieces(np.vstack(verts), starts, nxt, np.asarray(disc, dtype=float))


def _shrink_minor_axis(L: np.ndarray, nxt: np.ndarray, a: float) -> float:
    """Largest b <= a such that the ellipse x^2/a^2 + y^2/b^2 < 1 contains no point of the convex
    pieces (vertices L in the segment frame, centred; nxt the next vertex of each). Closed form: the
    smallest b that touches a vertex, or an edge at its point of tangency (a^2 nx^2 + b^2 ny^2 = d^2)."""
    best = a * a
    if not len(L):
        return a
    x, y = L[:, 0], L[:, 1]
    inside = np.abs(x) < a
    if np.any(inside):
        best = min(best, float((y[inside] ** 2 / (1.0 - (x[inside] / a) ** 2)).min()))
    P, Q = L, L[nxt]
    e = Q - P
    Ln = np.hypot(e[:, 0], e[:, 1])
    ok = Ln > 1e-15
    Ls = np.where(ok, Ln, 1.0)
    nx, ny = e[:, 1] / Ls, -e[:, 0] / Ls
    d = nx * P[:, 0] + ny * P[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        b2 = (d * d - a * a * nx * nx) / (ny * ny)
        tx = a * a * nx / d
        ty = b2 * ny / d
        s = ((tx - P[:, 0]) * e[:, 0] + (ty - P[:, 1]) * e[:, 1]) / (Ls * Ls)
    good = ok & (np.abs(ny) > 1e-12) & (np.abs(d) > 1e-15) & (b2 > 0) & (s >= 0) & (s <= 1)
    if np.any(good):
        best = min(best, float(b2[good].min()))
    return math.sqrt(max(best, 0.0))


def _closest_in_metric(S: np.ndarray, nxt: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per piece, the closest point to the origin (scaled frame): distances (P,), points (P, 2)."""
    P, Q = S, S[nxt]
    e = Q - P
    ee = np.einsum("ij,ij->i", e, e)
    t = np.clip(np.where(ee > 0, -np.einsum("ij,ij->i", P, e) / np.where(ee > 0, ee, 1), 0.0), 0.0, 1.0)
    C = P + t[:, None] * e
    d = np.hypot(C[:, 0], C[:, 1])
    pid = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(S))))
    order = np.lexsort((d, pid))
    first = order[np.concatenate([[0], np.flatnonzero(np.diff(pid[order])) + 1])]
    return d[first], C[first]


def _keep_separating(keep: np.ndarray, piece: np.ndarray, disc: np.ndarray | None) -> tuple[np.ndarray, float, float] | None:
    """Euclidean separating half-plane between the convex keep set (points) and a piece:
    (unit normal n pointing to the piece, offset = min over the piece of n.x, gap); None if they meet."""
    K = MultiPoint(keep).convex_hull if len(keep) > 2 else LineString(keep) if len(keep) == 2 else Point(keep[0])
    if disc is not None:
        cx, cy, r = disc
        c = np.array([cx, cy])
        k_pt = np.asarray(shapely.shortest_line(K, Point(c)).coords[0])
        dvec = c - k_pt
        dist = float(np.hypot(*dvec))
        if dist <= r:
            return None
        n = dvec / dist
        return n, float(n @ c - r), dist - r
    line = shapely.shortest_line(K, Polygon(piece))
    k_pt, o_pt = (np.asarray(x) for x in line.coords)
    dvec = o_pt - k_pt
    dist = float(np.hypot(*dvec))
    if dist <= 1e-12:
        return None
    n = dvec / dist
    return n, _support_min(piece, n), dist


def _decompose_segment(
    p: np.ndarray,
    q: np.ndarray,
    seg_index: int,
    obs: ObstacleSet,
    bounds: tuple[float, float, float, float],
    st: PlanningSettings,
    extra_keep: np.ndarray | None,
) -> CorridorPolygon:
    d = q - p
    L = float(np.hypot(*d))
    u = d / L if L > 1e-12 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    c = 0.5 * (p + q)
    a = max(0.5 * L, 1e-6)
    m = st.corridor_box_margin_m
    corners, A_box, b_box = _box_halfplanes(c, u, 0.5 * L + m, m)
    xmin, ymin, xmax, ymax = bounds
    A_bnd = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    b_bnd = np.array([-xmin, xmax, -ymin, ymax])
    box_v, box_lab = corners, [0, 1, 2, 3]
    for k in range(4):
        box_v, box_lab = clip_convex(box_v, box_lab, A_bnd[k], b_bnd[k], 4 + k)
    A_reg = np.vstack([A_box, A_bnd])
    b_reg = np.concatenate([b_box, b_bnd])
    pieces = _gather(obs, box_v, A_reg, b_reg, st.corridor_circle_sides)

    R = np.column_stack([u, w])  # world = c + R @ local
    Lc = (pieces.V - c) @ R
    b_minor = max(_shrink_minor_axis(Lc, pieces.nxt, a), 1e-9)
    scale = np.array([1.0 / a, 1.0 / b_minor])

    seg_pts = np.array([p, q])
    r_keep = min(st.corridor_keep_radius_m, 0.5 * st.clearance_m) if st.clearance_m > 0 else st.corridor_keep_radius_m
    r_body = min(_BODY_GAP, r_keep)
    keep = seg_pts  # the convex keep set is the hull of these points
    body = np.zeros((0, 2))
    if extra_keep is not None:
        cand = np.vstack([seg_pts, extra_keep])
        if _hull_clear(cand, obs, bounds, r_body) and np.all(cand @ A_reg.T <= b_reg - r_body):
            keep = cand
            body = np.asarray(extra_keep, dtype=float)

    A_list = [*A_reg]
    b_list = [*b_reg]
    if len(pieces):
        # Liu's ordering: ellipse-metric distance of every piece
        dist, close = _closest_in_metric(Lc * scale, pieces.nxt, pieces.starts)
        alive = np.ones(len(pieces), dtype=bool)
        for k in np.argsort(dist, kind="stable"):
            if not alive[k]:
                continue
            dsc = None if np.isnan(pieces.disc[k, 0]) else pieces.disc[k]
            p_loc = close[k] / scale  # closest point, segment frame
            g = np.array([p_loc[0] / a**2, p_loc[1] / b_minor**2])  # gradient of the ellipse's quadratic form
            n = R @ g
            nn = float(np.hypot(*n))
            n = R @ np.array([0.0, 1.0 if p_loc[1] >= 0 else -1.0]) if nn < 1e-15 else n / nn
            V = pieces.piece(k)
            off = (float(n @ dsc[:2]) - dsc[2]) if dsc is not None else _support_min(V, n)
            if float(np.max(seg_pts @ n)) + r_keep > off or (len(body) and float(np.max(body @ n)) + r_body > off):
                sep = _keep_separating(keep, V, dsc)
                if sep is not None:
                    n, off, _ = sep
            off -= _EPS_OFFSET
            A_list.append(n)
            b_list.append(off)
            alive[k] = False
            alive &= pieces.supports(n) < off  # drop the pieces entirely outside the new half-plane

    A = np.asarray(A_list)
    b = np.asarray(b_list)
    v, lab = box_v, box_lab
    for k in range(8, len(b)):
        v, lab = clip_convex(v, lab, A[k], b[k], k)
    return _halfplanes_to_polygon(A, b, v, lab, seg_index)


def start_body_segment(start: tuple[float, float, float], front: float, back: float) -> np.ndarray:
    """Head and tail points (2, 2) of the straight body with CoM at start[:2], heading start[2]."""
    x, y, yaw = start
    e = np.array([math.cos(yaw), math.sin(yaw)])
    return np.array([np.array([x, y]) + front * e, np.array([x, y]) - back * e])


def _hull_clear(pts: np.ndarray, obs: ObstacleSet, bounds: tuple[float, float, float, float], gap: float) -> bool:
    """Whether the convex hull of pts stays more than gap from every obstacle and inside the bounds."""
    hull = MultiPoint(pts).convex_hull
    xmin, ymin, xmax, ymax = bounds
    if pts[:, 0].min() < xmin + gap or pts[:, 0].max() > xmax - gap:
        return False
    if pts[:, 1].min() < ymin + gap or pts[:, 1].max() > ymax - gap:
        return False
    if obs.shapes and float(shapely.distance(hull, np.asarray(obs.shapes, dtype=object)).min()) <= gap:
        return False
    return all(hull.distance(Point(cx, cy)) > r + gap for cx, cy, r in obs.discs)


def _fit_first_segment(wp: np.ndarray, obs: ObstacleSet, bounds, body: np.ndarray) -> np.ndarray:
    """If the hull of the first segment and the initial body touches an obstacle, split the first
    segment so that a shorter first piece fits together with the body (when any does)."""
    if _hull_clear(np.vstack([wp[:2], body]), obs, bounds, _BODY_GAP):
        return wp
    if not _hull_clear(np.vstack([wp[:1], body]), obs, bounds, _BODY_GAP):
        return wp  # the body itself is not clear: nothing to gain
    for frac in (0.5, 0.25, 0.125, 0.0625):
        mid = wp[0] + frac * (wp[1] - wp[0])
        if _hull_clear(np.vstack([wp[:1], mid[None], body]), obs, bounds, _BODY_GAP):
            return np.vstack([wp[:1], mid[None], wp[1:]])
    return wp


def decompose(
    path: np.ndarray,
    obstacles: ObstacleSet,
    bounds: tuple[float, float, float, float],
    settings: PlanningSettings,
    start_body: np.ndarray | None = None,
) -> Corridor:
    """Safety corridor along ``path`` (M, 2): one polygon per (split) segment, in path order.

    start_body: optional (2, 2) head/tail points of the initial straight body, kept inside the first
    polygon where the obstacles allow (see the module docstring); if the hull of the body and the first
    segment touches an obstacle, the first segment is split so that a shorter first piece fits.
    """
    wp = split_path(path, settings.corridor_max_segment_m)
    if start_body is not None and settings.corridor_contain_start_body:
        wp = _fit_first_segment(wp, obstacles, bounds, np.asarray(start_body, dtype=float))
    polys = []
    for i in range(len(wp) - 1):
        extra = start_body if (i == 0 and settings.corridor_contain_start_body) else None
        polys.append(_decompose_segment(wp[i], wp[i + 1], i, obstacles, bounds, settings, extra))
    return Corridor(tuple(polys), wp)


def polygon_from_vertices(verts: np.ndarray, index: int) -> CorridorPolygon:
    """CorridorPolygon of a convex vertex list (any orientation)."""
    v = np.asarray(verts, dtype=float)
    x, y = v.T
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:
        v = v[::-1]
    e = np.roll(v, -1, axis=0) - v
    L = np.hypot(*e.T)
    keep = L > 1e-12
    v, e, L = v[keep], e[keep], L[keep]
    A = np.column_stack([e[:, 1], -e[:, 0]]) / L[:, None]
    b = np.einsum("ij,ij->i", A, v)
    return CorridorPolygon(A, b, v, index)


def prescribed_corridor(
    polygons: tuple[np.ndarray, ...] | list[np.ndarray], start: np.ndarray, goal: np.ndarray, file: str = "map"
) -> Corridor:
    """Corridor from a map's prescribed polygons (path and corridor generation are skipped).

    The nominal path chains the start, the centroid of each consecutive overlap and the goal, so segment
    i lies in polygon i (both its ends do and the polygon is convex). Refuses (InvalidInput) polygons
    whose consecutive overlaps are empty, or a start/goal outside the first/last polygon.
    """
    polys = [polygon_from_vertices(v, i) for i, v in enumerate(polygons)]
    start = np.asarray(start, dtype=float)[:2]
    goal = np.asarray(goal, dtype=float)[:2]
    if not polys[0].contains(start, 1e-9):
        raise InvalidInput(f"{file}: corridor: the start is not inside the first corridor polygon")
    if not polys[-1].contains(goal, 1e-9):
        raise InvalidInput(f"{file}: corridor: the goal is not inside the last corridor polygon")
    pts = [start]
    for i in range(len(polys) - 1):
        inter = polys[i].shape.intersection(polys[i + 1].shape)
        if inter.is_empty or inter.area <= 0:
            raise InvalidInput(f"{file}: corridor: polygons {i} and {i + 1} do not overlap")
        cen = inter.centroid
        pts.append(np.array([cen.x, cen.y]))
    pts.append(goal)
    return Corridor(tuple(polys), np.asarray(pts), prescribed=True)


def check_corridor(corridor: Corridor, obstacles: ObstacleSet, tol_area: float = 1e-12) -> list[str]:
    """The guarantees, checked with shapely: returns a list of violations (empty when all hold)."""
    problems = []
    shapes = [Polygon(V) for V in obstacles.polys]
    for i, poly in enumerate(corridor.polygons):
        sh = poly.shape
        s = poly.segment_index
        for pt in corridor.path[s : s + 2]:
            if not poly.contains(pt, 1e-9):
                problems.append(f"polygon {i} does not contain its segment point {pt}")
        for j, o in enumerate(shapes):
            a = sh.intersection(o).area
            if a > tol_area:
                problems.append(f"polygon {i} overlaps obstacle piece {j} by {a:.3g} m^2")
        for cx, cy, r in obstacles.discs:
            if sh.contains(Point(cx, cy)) or sh.exterior.distance(Point(cx, cy)) < r - 1e-9:
                problems.append(f"polygon {i} cuts into the circle at ({cx:g}, {cy:g}) r={r:g}")
    for i in range(len(corridor.polygons) - 1):
        inter = corridor.polygons[i].shape.intersection(corridor.polygons[i + 1].shape)
        if inter.area <= 1e-12:
            problems.append(f"polygons {i} and {i + 1} do not overlap with a non-empty interior")
    return problems
