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
from shapely.geometry import MultiPoint, Point, Polygon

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


# ------------------------------------------------------------------------------------------------------
# the decomposition, vectorised over all segments of the path
#
# Obstacle pieces are kept as "edge soups": the boundary of (piece ∩ region R) as a padded set of
# directed segments (slots) per (path segment, piece) pair, R = local box ∩ map bounds. For a convex
# polygon piece, boundary(P ∩ R) = (edges of P clipped to R) ∪ (edges of R clipped to P), both by
# Cyrus-Beck, so the clipped piece is exact without ordering its vertices; its support min n.x is the
# min over the slot end points. Discs keep their exact (cx, cy, r) for supports and a circumscribed
# polygon (unclipped) for the ellipse metric.

_A_BND = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])  # map bounds: left, right, bottom, top
_BOX_SU = np.array([-1.0, 1.0, 1.0, -1.0])  # box corner k = c + su_k hx u + sw_k hy w (CCW)
_BOX_SW = np.array([-1.0, -1.0, 1.0, 1.0])
_T_EMPTY = 1e-12  # a clipped slot shorter than this (in its parameter) is dropped
_VERT_TOL = 1e-9  # vertex enumeration: feasibility, merge distance and edge tightness (m)


def _clip_t(X0: np.ndarray, D: np.ndarray, N: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cyrus-Beck: the part X0 + t D, t in [t0, t1] of the segments (..., 2) inside every {N_k x <= c_k}
    (N (..., K, 2), c (..., K), broadcast against X0[..., None, :]); ok (...) False when that part is
    empty or shorter than _T_EMPTY in t (then t0 = t1 = 0)."""
    x0, y0 = X0[..., 0, None], X0[..., 1, None]
    dx, dy = D[..., 0, None], D[..., 1, None]
    nx, ny = N[..., 0], N[..., 1]
    num = c - (nx * x0 + ny * y0)
    den = nx * dx + ny * dy
    par = np.abs(den) <= 1e-12 * (np.abs(dx) + np.abs(dy))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
    t1 = np.minimum(np.min(np.where(~par & (den > 0), r, np.inf), axis=-1), 1.0)
    t0 = np.maximum(np.max(np.where(~par & (den < 0), r, -np.inf), axis=-1), 0.0)
    ok = (t1 > t0 + _T_EMPTY) & ~np.any(par & (num < -_VERT_TOL), axis=-1)
    return np.where(ok, t0, 0.0), np.where(ok, t1, 0.0), ok


def _unit_circumscribed(sides: int) -> np.ndarray:
    """Vertices (sides, 2) of the regular polygon circumscribing the unit circle."""
    ang = 2 * np.pi * np.arange(sides) / sides
    return np.column_stack([np.cos(ang), np.sin(ang)]) / math.cos(math.pi / sides)


def _shrink_b2(x0, y0, x1, y1, ok, a):  # noqa: ANN001, ANN202
    """Per row, the smallest b^2 <= a^2 at which the ellipse x^2/a^2 + y^2/b^2 = 1 (segment frame)
    touches the slots (x0, y0) -> (x1, y1) (rows of slots, mask ok; a (rows, 1)): closed form, a vertex
    on the ellipse or an edge at its point of tangency (a^2 nx^2 + b^2 ny^2 = d^2). (rows,), inf if none."""
    with np.errstate(divide="ignore", invalid="ignore"):
        xa = x0 / a
        vb = np.where(ok & (np.abs(x0) < a), y0 * y0 / (1.0 - xa * xa), np.inf)
        ex, ey = x1 - x0, y1 - y0
        ll = ex * ex + ey * ey
        ln = np.sqrt(ll)
        nx, ny = ey / ln, -ex / ln
        d = nx * x0 + ny * y0
        b2 = (d * d - a * a * nx * nx) / (ny * ny)
        tx = a * a * nx / d
        ty = b2 * ny / d
        s = ((tx - x0) * ex + (ty - y0) * ey) / ll
        good = ok & (ln > 1e-15) & (np.abs(ny) > 1e-12) & (np.abs(d) > 1e-15) & (b2 > 0) & (s >= 0) & (s <= 1)
    tb = np.where(good, b2, np.inf)
    return np.minimum(vb.min(axis=1), tb.min(axis=1))


def _closest_to_origin(x0, y0, x1, y1, ok):  # noqa: ANN001, ANN202
    """Per row, the point of the slots closest to the origin: distances (rows,), points (rows, 2)."""
    ex, ey = x1 - x0, y1 - y0
    ee = ex * ex + ey * ey
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(ee > 0, -(x0 * ex + y0 * ey) / ee, 0.0), 0.0, 1.0)
    cx, cy = x0 + t * ex, y0 + t * ey
    d = np.where(ok, np.hypot(cx, cy), np.inf)
    j = np.argmin(d, axis=1)
    r = np.arange(len(d))
    return d[r, j], np.column_stack([cx[r, j], cy[r, j]])


def _point_segment_closest(P: np.ndarray, S0: np.ndarray, S1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on segments S0 -> S1 (..., 2) to points P (..., 2) (broadcast): distances, points."""
    e = S1 - S0
    ee = np.einsum("...i,...i->...", e, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(ee > 0, np.einsum("...i,...i->...", P - S0, e) / ee, 0.0), 0.0, 1.0)
    C = S0 + t[..., None] * e
    return np.hypot(*np.moveaxis(P - C, -1, 0)), C


def _keep_separating(
    keep: np.ndarray, pts: np.ndarray, s0: np.ndarray, s1: np.ndarray, disc: np.ndarray | None
) -> tuple[np.ndarray, float] | None:
    """Euclidean separating half-plane between the convex keep set (hull of the points keep (k, 2)) and
    a piece (its points pts (m, 2) and boundary slots s0 -> s1 (e, 2)) or a disc (cx, cy, r): unit
    normal n pointing to the piece and offset = min over the piece of n.x; None if they meet."""
    ii, jj = np.triu_indices(len(keep), 1) if len(keep) > 1 else (np.zeros(1, int), np.zeros(1, int))
    k0, k1 = keep[ii], keep[jj]  # all point pairs: the hull's edges and (farther) diagonals
    if disc is not None:
        c = disc[:2]
        dist, C = _point_segment_closest(c[None], k0, k1)
        i = int(np.argmin(dist))
        k_pt, o_pt = C[i], c
    else:
        d1, C1 = _point_segment_closest(keep[:, None], s0[None], s1[None])  # keep points to piece slots
        d2, C2 = _point_segment_closest(pts[:, None], k0[None], k1[None])  # piece points to keep edges
        i1, i2 = np.unravel_index(np.argmin(d1), d1.shape), np.unravel_index(np.argmin(d2), d2.shape)
        if d1[i1] <= d2[i2]:
            k_pt, o_pt = keep[i1[0]], C1[i1]
        else:
            k_pt, o_pt = C2[i2], pts[i2[0]]
    dvec = o_pt - k_pt
    dist = float(np.hypot(*dvec))
    if dist <= 1e-12:
        return None
    n = dvec / dist
    off = float(n @ disc[:2] - disc[2]) if disc is not None else float(np.min(pts @ n))
    if off - float(np.max(keep @ n)) <= 1e-12:  # no separation: the sets meet
        return None
    return n, off


def _polygons_from_halfplanes(A: np.ndarray, b: np.ndarray) -> list[tuple[np.ndarray, list[int]] | None]:
    """Vertices of the bounded convex polygons {x : A_s x <= b_s}, A (S, K, 2), b (S, K) (rows 0 x <= 1
    unused), by enumerating all line pairs at once: per polygon, (CCW vertices (V, 2), the row of each
    edge in order) or None when the enumeration is not exact to _VERT_TOL (the caller then clips)."""
    S, K = b.shape
    iu, ju = np.triu_indices(K, 1)
    ax, ay = A[..., 0], A[..., 1]
    aix, aiy, ajx, ajy, bi, bj = ax[:, iu], ay[:, iu], ax[:, ju], ay[:, ju], b[:, iu], b[:, ju]
    det = aix * ajy - aiy * ajx
    ok = np.abs(det) > 1e-10
    det = np.where(ok, det, 1.0)
    x = (bi * ajy - bj * aiy) / det
    y = (aix * bj - ajx * bi) / det
    res = ax[:, :, None] * x[:, None, :] + ay[:, :, None] * y[:, None, :] - b[:, :, None]  # (S, K, pairs)
    feas = ok & (res.max(axis=1) <= _VERT_TOL)
    nf = np.maximum(feas.sum(axis=1), 1)
    mx = np.where(feas, x, 0.0).sum(axis=1) / nf
    my = np.where(feas, y, 0.0).sum(axis=1) / nf
    order = np.argsort(np.where(feas, np.arctan2(y - my[:, None], x - mx[:, None]), np.inf), axis=1)
    xs, ys, fs = (np.take_along_axis(z, order, axis=1) for z in (x, y, feas))
    keep = fs.copy()
    keep[:, 1:] &= np.hypot(np.diff(xs, axis=1), np.diff(ys, axis=1)) > _VERT_TOL  # merge repeats
    pos = np.argsort(~keep, axis=1, kind="stable")
    nv = keep.sum(axis=1)
    vm = int(nv.max())
    vx = np.take_along_axis(xs, pos[:, :vm], axis=1)
    vy = np.take_along_axis(ys, pos[:, :vm], axis=1)
    rows = np.arange(S)
    last = np.maximum(nv - 1, 0)
    nv = nv - ((nv > 1) & (np.hypot(vx[rows, last] - vx[:, 0], vy[rows, last] - vy[:, 0]) <= _VERT_TOL))
    nxt = (np.arange(vm)[None, :] + 1) % np.maximum(nv, 1)[:, None]
    wx, wy = np.take_along_axis(vx, nxt, axis=1), np.take_along_axis(vy, nxt, axis=1)
    r0 = np.abs(ax[:, :, None] * vx[:, None, :] + ay[:, :, None] * vy[:, None, :] - b[:, :, None])
    r1 = np.abs(ax[:, :, None] * wx[:, None, :] + ay[:, :, None] * wy[:, None, :] - b[:, :, None])
    er = np.maximum(r0, r1)  # (S, K, V): row k is tight along edge v
    lab = np.argmin(er, axis=1)
    lres = np.take_along_axis(er, lab[:, None, :], axis=1)[:, 0, :]
    out: list[tuple[np.ndarray, list[int]] | None] = []
    for s in range(S):
        n = int(nv[s])
        if n < 3 or float(lres[s, :n].max()) > _VERT_TOL:
            out.append(None)
            continue
        out.append((np.column_stack([vx[s, :n], vy[s, :n]]), list(dict.fromkeys(lab[s, :n].tolist()))))
    return out


def _clip_polygon(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Fallback of _polygons_from_halfplanes for one polygon: A (K, 2), b (K,) with rows 0-3 the local
    box (a bounded start), by sequential Sutherland-Hodgman clipping."""
    v = _polygon_of_box(A[:4], b[:4])
    lab = [0, 1, 2, 3]
    for k in range(4, len(b)):
        if np.any(A[k] != 0):
            v, lab = clip_convex(v, lab, A[k], float(b[k]), k)
    return v, list(dict.fromkeys(lab))


def _polygon_of_box(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Corners (4, 2) of the box whose edge half-planes are A (4, 2), b (4,) (edge k from corner k)."""
    out = []
    for k in range(4):
        i, j = (k - 1) % 4, k
        M = np.array([A[i], A[j]])
        out.append(np.linalg.solve(M, np.array([b[i], b[j]])))
    return np.asarray(out)


def _decompose_segments(
    wp: np.ndarray,
    obs: ObstacleSet,
    bounds: tuple[float, float, float, float],
    st: PlanningSettings,
    start_body: np.ndarray | None,
) -> list[CorridorPolygon]:
    """One polygon per segment wp[i] -> wp[i + 1] (wp (S + 1, 2)); start_body (2, 2) or None is kept in
    polygon 0 where it stays clear (see the module docstring)."""
    p, q = wp[:-1], wp[1:]
    S = len(p)
    rows = np.arange(S)
    d = q - p
    L = np.hypot(d[:, 0], d[:, 1])
    long_ = L > 1e-12
    u = np.where(long_[:, None], d / np.where(long_, L, 1.0)[:, None], np.array([1.0, 0.0]))
    w = np.column_stack([-u[:, 1], u[:, 0]])
    c = 0.5 * (p + q)
    a = np.maximum(0.5 * L, 1e-6)  # semi-major axis: half the segment
    m = st.corridor_box_margin_m
    hx, hy = 0.5 * L + m, m
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)

    # region R = local box ∩ bounds: A_reg x <= b_reg, rows: box (-w, u, w, -u), bounds (l, r, b, t)
    A_reg = np.empty((S, 8, 2))
    A_reg[:, 0], A_reg[:, 1], A_reg[:, 2], A_reg[:, 3] = -w, u, w, -u
    A_reg[:, 4:] = _A_BND
    cu, cw = np.einsum("ij,ij->i", c, u), np.einsum("ij,ij->i", c, w)
    b_reg = np.column_stack([hy - cw, cu + hx, cw + hy, hx - cu, np.broadcast_to([-xmin, xmax, -ymin, ymax], (S, 4))])
    corners = c[:, None] + (_BOX_SU[None] * hx[:, None])[..., None] * u[:, None] + (_BOX_SW * hy)[None, :, None] * w[:, None]
    # R's edges: box sides and bounds sides, each clipped to R
    bc = np.array([[xmin, ymax], [xmax, ymin], [xmin, ymin], [xmax, ymax]])
    bd = np.array([[xmin, ymin], [xmax, ymax], [xmax, ymin], [xmin, ymax]])
    E0 = np.concatenate([corners, np.broadcast_to(bc, (S, 4, 2))], axis=1)
    E1 = np.concatenate([np.roll(corners, -1, axis=1), np.broadcast_to(bd, (S, 4, 2))], axis=1)
    ED = E1 - E0
    t0, t1, R_ok = _clip_t(E0, ED, A_reg[:, None], b_reg[:, None])
    R0, R1 = E0 + t0[..., None] * ED, E0 + t1[..., None] * ED
    lo = np.maximum(corners.min(axis=1), [xmin, ymin])
    hi = np.minimum(corners.max(axis=1), [xmax, ymax])

    # keep sets: the segment (+ r_keep); for segment 0 the start body too (+ r_body) when it is clear
    r_keep = min(st.corridor_keep_radius_m, 0.5 * st.clearance_m) if st.clearance_m > 0 else st.corridor_keep_radius_m
    r_body = min(_BODY_GAP, r_keep)
    body = None
    if start_body is not None:
        cand = np.vstack([wp[:2], start_body])
        if np.all(cand @ A_reg[0].T <= b_reg[0] - r_body) and _hull_clear(cand, obs, bounds, r_body):
            body = np.asarray(start_body, dtype=float)

    # ---- obstacle pieces meeting R, per segment: polygon pairs (edge soups) and disc pairs
    seg_p = np.zeros(0, dtype=int)
    PA = obs.arrays
    if len(PA.V):
        bb = PA.aabb
        ov = (bb[None, :, 0] <= hi[:, None, 0]) & (bb[None, :, 2] >= lo[:, None, 0])
        ov &= (bb[None, :, 1] <= hi[:, None, 1]) & (bb[None, :, 3] >= lo[:, None, 1])
        ps, pj = np.nonzero(ov)
        if len(ps):  # separating axes: R's sides
            Ar = A_reg[ps]
            proj = np.einsum("gwd,gkd->gkw", PA.V[pj], Ar).min(axis=2)
            sel = ~np.any(proj > b_reg[ps], axis=1)
            ps, pj, Ar = ps[sel], pj[sel], Ar[sel]
        if len(ps):
            X0a = PA.V[pj]
            Da = PA.V1[pj] - X0a
            ta0, ta1, oka = _clip_t(X0a, Da, Ar[:, None], b_reg[ps][:, None])
            oka &= PA.mask[pj]
            Rb0 = R0[ps]
            Db = R1[ps] - Rb0
            tb0, tb1, okb = _clip_t(Rb0, Db, PA.N[pj][:, None], PA.c[pj][:, None])
            okb &= R_ok[ps]
            okb &= np.hypot(Db[..., 0], Db[..., 1]) * (tb1 - tb0) > 1e-12
            X0 = np.concatenate([X0a + ta0[..., None] * Da, Rb0 + tb0[..., None] * Db], axis=1)
            X1 = np.concatenate([X0a + ta1[..., None] * Da, Rb0 + tb1[..., None] * Db], axis=1)
            okp = np.concatenate([oka, okb], axis=1)
            Q0, Q1 = X0 - c[ps][:, None], X1 - c[ps][:, None]
            area = 0.5 * np.where(okp, Q0[..., 0] * Q1[..., 1] - Q0[..., 1] * Q1[..., 0], 0.0).sum(axis=1)
            sel = area > 1e-14  # pieces that only touch R are not obstacles inside it
            ps, X0, X1, Q0, Q1, okp = ps[sel], X0[sel], X1[sel], Q0[sel], Q1[sel], okp[sel]
            seg_p = ps
    seg_d = np.zeros(0, dtype=int)
    D = obs.discs
    if len(D):
        near = (D[None, :, 0] + D[None, :, 2] >= lo[:, None, 0]) & (D[None, :, 0] - D[None, :, 2] <= hi[:, None, 0])
        near &= (D[None, :, 1] + D[None, :, 2] >= lo[:, None, 1]) & (D[None, :, 1] - D[None, :, 2] <= hi[:, None, 1])
        ds, dj = np.nonzero(near)
        if len(ds):
            Dc, Dr = D[dj, :2], D[dj, 2]
            inside = np.all(np.einsum("gkd,gd->gk", A_reg[ds], Dc) <= b_reg[ds], axis=1)
            dist, _ = _point_segment_closest(Dc[:, None], R0[ds], R1[ds])
            meet = inside | (np.where(R_ok[ds], dist, np.inf).min(axis=1) < Dr)  # the disc meets R
            ds, Dc, Dr, dj = ds[meet], Dc[meet], Dr[meet], dj[meet]
            seg_d = ds
    Gp, Gd = len(seg_p), len(seg_d)
    G = Gp + Gd

    # ---- ellipse: shrink the minor axis until it touches the nearest piece (closed form)
    b2 = a * a
    if Gp:
        ua, wa = u[seg_p][:, None], w[seg_p][:, None]
        lx0 = Q0[..., 0] * ua[..., 0] + Q0[..., 1] * ua[..., 1]
        ly0 = Q0[..., 0] * wa[..., 0] + Q0[..., 1] * wa[..., 1]
        lx1 = Q1[..., 0] * ua[..., 0] + Q1[..., 1] * ua[..., 1]
        ly1 = Q1[..., 0] * wa[..., 0] + Q1[..., 1] * wa[..., 1]
        np.minimum.at(b2, seg_p, _shrink_b2(lx0, ly0, lx1, ly1, okp, a[seg_p][:, None]))
    if Gd:
        U = _unit_circumscribed(st.corridor_circle_sides)
        rel = Dc - c[seg_d]
        cxl = np.einsum("ij,ij->i", rel, u[seg_d])[:, None]
        cyl = np.einsum("ij,ij->i", rel, w[seg_d])[:, None]
        # the circumscribed polygon in the segment frame (rotate U by the frame: local = R^T (world))
        ux, uy = u[seg_d][:, 0:1], u[seg_d][:, 1:2]
        dx0 = cxl + Dr[:, None] * (U[None, :, 0] * ux + U[None, :, 1] * uy)
        dy0 = cyl + Dr[:, None] * (-U[None, :, 0] * uy + U[None, :, 1] * ux)
        dx1, dy1 = np.roll(dx0, -1, axis=1), np.roll(dy0, -1, axis=1)
        okd = np.ones(dx0.shape, dtype=bool)
        np.minimum.at(b2, seg_d, _shrink_b2(dx0, dy0, dx1, dy1, okd, a[seg_d][:, None]))
    bm = np.maximum(np.sqrt(np.maximum(b2, 0.0)), 1e-9)

    # ---- tangent half-planes, in Liu's order (ellipse-metric distance), all segments in lockstep
    kcount = np.zeros(S, dtype=int)
    HA = np.zeros((S, max(G, 1), 2))
    Hb = np.ones((S, max(G, 1)))
    if G:
        dist_all = np.empty(G)
        close = np.empty((G, 2))  # closest point, scaled segment frame
        if Gp:
            ia, ib = a[seg_p][:, None], bm[seg_p][:, None]
            dist_all[:Gp], close[:Gp] = _closest_to_origin(lx0 / ia, ly0 / ib, lx1 / ia, ly1 / ib, okp)
            # support points: the slot ends, unused slots filled with a used one (exact minima)
            first = np.argmax(okp, axis=1)
            g = np.arange(Gp)
            okp2 = np.concatenate([okp, okp], axis=1)
            SPx = np.concatenate([X0[..., 0], X1[..., 0]], axis=1)
            SPy = np.concatenate([X0[..., 1], X1[..., 1]], axis=1)
            SPx = np.where(okp2, SPx, X0[g, first, 0][:, None])
            SPy = np.where(okp2, SPy, X0[g, first, 1][:, None])
        if Gd:
            ia, ib = a[seg_d][:, None], bm[seg_d][:, None]
            dist_all[Gp:], close[Gp:] = _closest_to_origin(dx0 / ia, dy0 / ib, dx1 / ia, dy1 / ib, okd)
        seg = np.concatenate([seg_p, seg_d])
        order = np.lexsort((dist_all, seg))
        cnt = np.bincount(seg, minlength=S)
        starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        ss = seg[order]
        ord2d = np.full((S, int(cnt.max())), G)
        ord2d[ss, np.arange(G) - starts[ss]] = order
        alive = ord2d < G
        nseg = np.zeros((S, 2))

        def supports() -> np.ndarray:
            """min n.x over each piece for its segment's current normal nseg, exact for discs; (G + 1,)."""
            out = np.empty(G + 1)
            if Gp:
                n_ = nseg[seg_p]
                out[:Gp] = (SPx * n_[:, 0:1] + SPy * n_[:, 1:2]).min(axis=1)
            if Gd:
                n_ = nseg[seg_d]
                out[Gp:G] = Dc[:, 0] * n_[:, 0] + Dc[:, 1] * n_[:, 1] - Dr
            out[G] = np.inf
            return out

        while True:
            act = np.flatnonzero(alive.any(axis=1))
            if not len(act):
                break
            col = alive[act].argmax(axis=1)
            k = ord2d[act, col]
            sa, sb = a[act], bm[act]
            gx, gy = close[k, 0] / sa, close[k, 1] / sb  # gradient of the ellipse's quadratic form (/2)
            n = gx[:, None] * u[act] + gy[:, None] * w[act]
            nn = np.hypot(n[:, 0], n[:, 1])
            tiny = nn < 1e-15
            n = np.where(tiny[:, None], w[act] * np.where(close[k, 1] >= 0, 1.0, -1.0)[:, None], n / np.where(tiny, 1.0, nn)[:, None])
            nseg[act] = n
            sup = supports()
            off = sup[k]
            # a tangent half-plane cutting into the keep set is replaced by the Euclidean separating one
            need = np.maximum(np.einsum("ij,ij->i", p[act], n), np.einsum("ij,ij->i", q[act], n)) + r_keep > off
            if body is not None and act[0] == 0:
                need[0] |= float(np.max(body @ n[0])) + r_body > off[0]
            if np.any(need):
                for i in np.flatnonzero(need):
                    s, kk = int(act[i]), int(k[i])
                    keep = np.vstack([wp[s : s + 2], body]) if (s == 0 and body is not None) else wp[s : s + 2]
                    if kk < Gp:
                        sl = okp[kk]
                        sep = _keep_separating(keep, np.vstack([X0[kk][sl], X1[kk][sl]]), X0[kk][sl], X1[kk][sl], None)
                    else:
                        j = kk - Gp
                        sep = _keep_separating(keep, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.array([*Dc[j], Dr[j]]))
                    if sep is not None:
                        n[i], off[i] = sep
                nseg[act] = n
                sup = supports()
            off = off - _EPS_OFFSET
            HA[act, kcount[act]] = n
            Hb[act, kcount[act]] = off
            kcount[act] += 1
            alive[act, col] = False
            alive[act] &= sup[ord2d[act]] < off[:, None]  # drop the pieces entirely outside the new half-plane

    # ---- polygons: R ∩ the tangent half-planes
    kmax = int(kcount.max())
    A = np.concatenate([A_reg, HA[:, :kmax]], axis=1)
    b = np.concatenate([b_reg, Hb[:, :kmax]], axis=1)
    polys = _polygons_from_halfplanes(A, b)
    out = []
    for s in rows:
        res = polys[s]
        if res is None:
            res = _clip_polygon(A[s], b[s])
        v, idx = res
        out.append(CorridorPolygon(A[s, idx].copy(), b[s, idx].copy(), v, int(s)))
    return out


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
    body = None
    if start_body is not None and settings.corridor_contain_start_body:
        body = np.asarray(start_body, dtype=float)
        wp = _fit_first_segment(wp, obstacles, bounds, body)
    return Corridor(tuple(_decompose_segments(wp, obstacles, bounds, settings, body)), wp)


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
