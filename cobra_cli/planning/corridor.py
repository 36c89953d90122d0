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

Implementation: all segments and pieces are processed together in array operations (see the section
"the decomposition" below); the only per-segment Python work is the region R (a few vertices), Liu's
greedy scan over precomputed bitmasks and the final clipping of a few vertices. The polygon pieces'
padded arrays are built once per map (:class:`~cobra_cli.planning.geometry.PieceArrays`). The calls are
small (a few segments, tens of pieces), so the code keeps the number of array operations low: one
gather per table, the slots of all pairs as one flat list for the ellipse, plain floats per segment.
"""

from __future__ import annotations

import functools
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

    path: (N + 1, 2) waypoints; polygons[i] belongs to segment ``polygons[i].segment_index`` (= i here; a
    goal-pose polygon, :mod:`cobra_cli.planning.goal_pose`, belongs to a last zero-length segment at the
    goal).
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
    pts = np.asarray(path, dtype=float).reshape(-1, 2).tolist()  # plain floats: a few points
    out = [pts[0]]
    for qx, qy in pts[1:]:
        px, py = out[-1]
        dx, dy = qx - px, qy - py
        L = math.hypot(dx, dy)
        if L <= 1e-12:
            continue
        n = max(1, math.ceil(L / max_len - 1e-9))
        out.extend([px + dx * (k / n), py + dy * (k / n)] for k in range(1, n + 1))
    if len(out) == 1:
        out.append(out[0])
    return np.array(out)


def clip_convex(verts: np.ndarray, labels: list[int], n: np.ndarray, off: float, label: int):
    """Clip a CCW convex polygon (V, 2) by {x : n.x <= off}; edge i (v_i -> v_i+1) carries labels[i].

    Returns (vertices (V', 2), labels) of the clipped polygon (possibly empty); the numpy face of
    :func:`_clip_list`, which the decomposition calls on plain lists."""
    verts = np.asarray(verts, dtype=float)
    if len(verts) == 0:
        return verts, labels
    V, lab = _clip_list([tuple(v) for v in verts], list(labels), float(n[0]), float(n[1]), float(off), label)
    return np.asarray(V, dtype=float).reshape(-1, 2), lab


# ------------------------------------------------------------------------------------------------------
# the decomposition, vectorised over all segments of the path and all pieces
#
# Each (path segment, obstacle piece) pair is an "edge soup": the boundary of piece ∩ R (R = local box ∩
# map bounds) as a padded set of directed slots. For a convex polygon piece P, boundary(P ∩ R) =
# (edges of P clipped to R) ∪ (edges of R clipped to P): one Cyrus-Beck clip of all those slots
# against the half-planes of both, so the clipped piece is exact without ordering its vertices, and its
# support min n.x is the min over the slot ends. A disc keeps its exact (cx, cy, r) for supports and a
# circumscribed polygon (unclipped) for the ellipse metric.
# A piece's tangent half-plane depends only on that piece (its closest point in the ellipse metric and
# its own support), so all candidate half-planes and which pieces each one cuts off are computed at
# once; Liu's greedy order is then a scan over bitmasks (kill rows packed into Python ints).

_T_EMPTY = 1e-12  # a clipped slot shorter than this (in its parameter) is dropped
_PAR_TOL = 1e-9  # a slot parallel to a half-plane's line is kept if at most this far outside (m)


def _clip_t(X0: np.ndarray, D: np.ndarray, N: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cyrus-Beck: the part X0 + t D, t in [t0, t1] (finite, within [0, 1]) of the segments X0, D
    (..., M, 2) inside every {N_k x <= c_k} (N (..., K, 2) unit normals, c (..., K)); ok (..., M) False
    when that part is empty or shorter than _T_EMPTY in t. A segment parallel to a line (|N D| <= 1e-13
    m) is kept if it lies at most _PAR_TOL outside it."""
    Nt = np.swapaxes(N, -1, -2)
    num = c[..., None, :] - X0 @ Nt  # (..., M, K)
    den = D @ Nt
    r = num / den
    t1 = np.where(den > 1e-13, r, np.inf).min(axis=-1, initial=1.0)
    t0 = np.where(den < -1e-13, r, -np.inf).max(axis=-1, initial=0.0)
    ok = (t1 > t0 + _T_EMPTY) & ((np.abs(den) > 1e-13) | (num >= -_PAR_TOL)).all(axis=-1)
    return t0, t1, ok


_UNIT_POLY: dict[int, np.ndarray] = {}


def _unit_circumscribed(sides: int) -> np.ndarray:
    """Edges (sides, 2 ends, 2) of the regular polygon circumscribing the unit circle (edge k from vertex
    k to vertex k + 1)."""
    if sides not in _UNIT_POLY:
        ang = 2 * np.pi * np.arange(sides + 1) / sides
        U = np.column_stack([np.cos(ang), np.sin(ang)]) / math.cos(math.pi / sides)
        _UNIT_POLY[sides] = np.stack([U[:-1], U[1:]], axis=1)
    return _UNIT_POLY[sides]


def _shrink_b2(x0, y0, x1, y1, a):  # noqa: ANN001, ANN202
    """Per slot, the smallest b^2 at which the ellipse x^2/a^2 + y^2/b^2 = 1 (segment frame) touches
    the slot (x0, y0) -> (x1, y1) (all (n,); a (n,) the slot's semi-major axis): closed form, a vertex on
    the ellipse or an edge at its point of tangency (a^2 nx^2 + b^2 ny^2 = d^2). (n,), inf if neither."""
    xa = x0 / a
    vb = np.where(np.abs(x0) < a, y0 * y0 / (1.0 - xa * xa), np.inf)
    ex, ey = x1 - x0, y1 - y0
    ll = ex * ex + ey * ey
    ln = np.sqrt(ll)
    nx, ny = ey / ln, -ex / ln
    d = nx * x0 + ny * y0
    aanx = a * a * nx
    b2 = (d * d - aanx * nx) / (ny * ny)
    s = ((aanx / d - x0) * ex + (b2 * ny / d - y0) * ey) / ll  # where the tangency point lies
    good = (b2 > 0) & (np.abs(s - 0.5) <= 0.5)  # degenerate edges give NaN here, never True
    return np.minimum(vb, np.where(good, b2, np.inf))


def _closest_to_origin(x0, y0, x1, y1, pair, first):  # noqa: ANN001, ANN202
    """Per pair, the point of its slots closest to the origin: distances (G,), points x, y (G,). Slots
    (x0, y0) -> (x1, y1) (n,) of pair ``pair`` (n,) (ascending, each pair's slots contiguous from
    ``first`` (G,), every pair has one at least); ties: the first slot."""
    ex, ey = x1 - x0, y1 - y0
    ee = ex * ex + ey * ey
    t = np.fmin(np.fmax(-(x0 * ex + y0 * ey) / ee, 0.0), 1.0)  # fmax: a zero-length slot (0 / 0) gives 0
    cx, cy = x0 + t * ex, y0 + t * ey
    d = np.hypot(cx, cy)
    dmin = np.minimum.reduceat(d, first)
    j = np.minimum.reduceat(np.where(d == dmin[pair], np.arange(len(d)), len(d)), first)
    return dmin, cx[j], cy[j]


def _point_segment_closest(P: np.ndarray, S0: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on segments S0 -> S0 + e (..., 2) to points P (..., 2) (broadcast): distances, points.
    (Called within the decomposition's np.errstate: a zero-length segment divides 0 by 0.)"""
    ee = e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]
    rel = P - S0
    t = np.fmin(np.fmax((rel[..., 0] * e[..., 0] + rel[..., 1] * e[..., 1]) / ee, 0.0), 1.0)  # fmax: NaN -> 0
    C = S0 + t[..., None] * e
    dd = P - C
    return np.hypot(dd[..., 0], dd[..., 1]), C


def _keep_separating(
    keep: np.ndarray, pts: np.ndarray, s0: np.ndarray, s1: np.ndarray, disc: np.ndarray | None
) -> tuple[np.ndarray, float] | None:
    """Euclidean separating half-plane between the convex keep set (hull of the points keep (k, 2)) and
    a piece (its points pts (m, 2) and boundary slots s0 -> s1 (e, 2)) or a disc (cx, cy, r): unit
    normal n pointing to the piece and offset = min over the piece of n.x; None if they meet."""
    k = len(keep)
    ii = [i for i in range(k) for j in range(i + 1, k)] or [0]
    jj = [j for i in range(k) for j in range(i + 1, k)] or [0]
    k0, k1 = keep[ii], keep[jj]  # all point pairs: the hull's edges and (farther) diagonals
    if disc is not None:
        dist, C = _point_segment_closest(disc[None, :2], k0, k1 - k0)
        i = int(np.argmin(dist))
        k_pt, o_pt = C[i], disc[:2]
    else:
        d1, C1 = _point_segment_closest(keep[:, None], s0[None], (s1 - s0)[None])  # keep points to piece slots
        d2, C2 = _point_segment_closest(pts[:, None], k0[None], (k1 - k0)[None])  # piece points to keep edges
        i1, i2 = np.unravel_index(np.argmin(d1), d1.shape), np.unravel_index(np.argmin(d2), d2.shape)
        if d1[i1] <= d2[i2]:
            k_pt, o_pt = keep[i1[0]], C1[i1]
        else:
            k_pt, o_pt = C2[i2], pts[i2[0]]
    dvec = o_pt - k_pt
    dist = math.hypot(dvec[0], dvec[1])
    if dist <= 1e-12:
        return None
    n = dvec / dist
    off = float(n @ disc[:2] - disc[2]) if disc is not None else float(np.min(pts @ n))
    if off - float(np.max(keep @ n)) <= 1e-12:  # no separation: the sets meet
        return None
    return n, off


def _clip_list(V: list, lab: list, nx: float, ny: float, off: float, label: int) -> tuple[list, list]:
    """clip_convex on plain lists (fast for the few vertices of one polygon): V [(x, y), ...] CCW,
    lab[i] the label of edge V[i] -> V[i + 1]; keeps {x : nx x + ny y <= off}."""
    s = [nx * x + ny * y - off for x, y in V]
    if max(s) <= 0.0:
        return V, lab
    if min(s) > 0.0:
        return [], []
    out: list = []
    ol: list = []
    n = len(V)
    sj, (xj, yj) = s[0], V[0]
    for i in range(n):
        si, xi, yi = sj, xj, yj
        j = i + 1 if i + 1 < n else 0
        sj = s[j]
        xj, yj = V[j]
        if si <= 0.0:
            out.append((xi, yi))
            ol.append(lab[i])
            if sj > 0.0:  # leaving: the crossing point starts the new edge
                t = si / (si - sj)
                out.append((xi + t * (xj - xi), yi + t * (yj - yi)))
                ol.append(label)
        elif sj <= 0.0:  # entering
            t = si / (si - sj)
            out.append((xi + t * (xj - xi), yi + t * (yj - yi)))
            ol.append(lab[i])
    # drop repeated vertices (a clip through a vertex)
    m = len(out)
    for k in [k for k in range(m) if math.dist(out[k], out[k + 1 - m]) <= 1e-12][::-1]:
        del out[k], ol[k]
    return out, ol


def _decompose(wp, obs, bounds, st, start_body):  # noqa: ANN001, ANN202
    """One polygon per segment wp[i] -> wp[i + 1] (wp (S + 1, 2)); start_body (2, 2) or None is kept in
    polygon 0 where it stays clear (see the module docstring)."""
    S = len(wp) - 1
    m = float(st.corridor_box_margin_m)
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    # per segment, in plain floats (a handful of segments: cheaper than array calls): frame u, w, centre
    # c, semi-major axis a = half the segment, R's bounding box as (hi, -lo); rows A x <= b of the box sides
    # -w, u, w, -u (from corner k to k + 1) and the bounds l, r, b, t; region R = local box ∩ bounds as a
    # CCW polygon whose edge i lies on row lab[i]; and R's sides for the array stage
    fr, Arows, brows, Rpoly, sides = [], [], [], [], []
    bnd_rows = [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)]
    pl = wp.tolist()
    for i in range(S):
        (px, py), (qx, qy) = pl[i], pl[i + 1]
        dx, dy = qx - px, qy - py
        L = math.hypot(dx, dy)
        ux, uy = (dx / L, dy / L) if L > 1e-12 else (1.0, 0.0)
        wx, wy = -uy, ux
        cx, cy = 0.5 * (px + qx), 0.5 * (py + qy)
        hx, hy = 0.5 * L + m, m
        cu, cw = cx * ux + cy * uy, cx * wx + cy * wy
        rows = [(-wx, -wy), (ux, uy), (wx, wy), (-ux, -uy), *bnd_rows]
        offs = [hy - cw, cu + hx, cw + hy, hx - cu, -xmin, xmax, -ymin, ymax]
        V = [(cx + su * hx * ux + sw * hy * wx, cy + su * hx * uy + sw * hy * wy) for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        lab = [0, 1, 2, 3]
        xs, ys = [v[0] for v in V], [v[1] for v in V]
        lo_x, lo_y, hi_x, hi_y = min(xs), min(ys), max(xs), max(ys)
        for k, cut in ((4, lo_x < xmin), (5, hi_x > xmax), (6, lo_y < ymin), (7, hi_y > ymax)):
            if cut:  # this bound cuts the box
                V, lab = _clip_list(V, lab, rows[k][0], rows[k][1], offs[k], k)
        lo_x, lo_y, hi_x, hi_y = max(lo_x, xmin), max(lo_y, ymin), min(hi_x, xmax), min(hi_y, ymax)
        fr.append([ux, uy, wx, wy, cx, cy, max(0.5 * L, 1e-6), hi_x, hi_y, -lo_x, -lo_y])
        Arows.append(rows)
        brows.append(offs)
        Rpoly.append((V, lab))
        # R's sides: edge start, edge vector (zero when R has no edge on that side), normal, offset, has edge
        sd = [0.0] * 64
        sd[4::8], sd[5::8], sd[6::8] = [r[0] for r in rows], [r[1] for r in rows], offs
        for (x0, y0), (x1, y1), k in zip(V, V[1:] + V[:1], lab, strict=True):
            sd[8 * k : 8 * k + 4] = x0, y0, x1 - x0, y1 - y0
            sd[8 * k + 7] = 1.0
        sides.append(sd)
    sel_n: list[list] = [[] for _ in range(S)]
    sel_b: list[list[float]] = [[] for _ in range(S)]
    if len(obs.arrays.V) or len(obs.discs):
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            _tangent_halfplanes(wp, obs, bounds, st, start_body, fr, sides, sel_n, sel_b)

    # ---- polygons: R ∩ the tangent half-planes (all segments' rows, offsets and vertices in one array each)
    rows, offs, verts, nk, nv = [], [], [], [], []
    for s in range(S):
        V, lab = Rpoly[s]
        rows_s, b_s = Arows[s] + sel_n[s], brows[s] + sel_b[s]
        for k in range(8, len(b_s)):
            V, lab = _clip_list(V, lab, rows_s[k][0], rows_s[k][1], b_s[k], k)
        idx = list(dict.fromkeys(lab))
        rows += [rows_s[k] for k in idx]
        offs += [b_s[k] for k in idx]
        verts += V
        nk.append(len(idx))
        nv.append(len(V))
    A, b, V = np.array(rows, dtype=float).reshape(-1, 2), np.array(offs, dtype=float), np.array(verts, dtype=float).reshape(-1, 2)
    out, k0, v0 = [], 0, 0
    for s in range(S):
        out.append(CorridorPolygon(A[k0 : k0 + nk[s]], b[k0 : k0 + nk[s]], V[v0 : v0 + nv[s]], s))
        k0, v0 = k0 + nk[s], v0 + nv[s]
    return out


def _tangent_halfplanes(wp, obs, bounds, st, start_body, fr, sides, sel_n, sel_b):  # noqa: ANN001, ANN202, C901, PLR0915
    """Liu's tangent half-planes of every segment (steps 3-5 of the module docstring), appended to
    sel_n[s] (unit normals (x, y)) and sel_b[s] (offsets) in the order they were chosen.

    fr: per segment (u, w, c, a, then hi and -lo of R's bounding box) as 11 floats; sides: per segment
    R's 8 sides, 8 floats each (edge start (2), edge vector (2), outward unit normal (2), offset, 1.0 if
    R has an edge there)."""
    S = len(wp) - 1
    p, q = wp[:-1], wp[1:]
    FR = np.array([f + sd for f, sd in zip(fr, sides, strict=True)])  # (S, 11 + 64)
    F, RS = FR[:, :11], FR[:, 11:].reshape(S, 8, 8)
    c, a, box_hi_nlo = F[:, 4:6], F[:, 6], F[:, None, 7:11]
    A_reg, b_reg = RS[..., 4:6], RS[..., 6]

    # keep sets: the segment (+ r_keep); for segment 0 the start body too (+ r_body) when it is clear
    r_keep = min(st.corridor_keep_radius_m, 0.5 * st.clearance_m) if st.clearance_m > 0 else st.corridor_keep_radius_m
    r_body = min(_BODY_GAP, r_keep)
    body = None
    if start_body is not None:
        cand = np.vstack([wp[:2], start_body])
        if np.all(cand @ A_reg[0].T <= b_reg[0] - r_body) and _hull_clear(cand, obs, bounds, r_body):
            body = np.asarray(start_body, dtype=float)

    if st.corridor_native and _native_tangent(wp, obs, st, F, RS, r_keep, body, r_body, sel_n, sel_b):
        return
    # ---- obstacle pieces meeting R, per segment: polygon pairs (edge soups) and disc pairs
    Gp = Gd = 0
    PA = obs.arrays
    if len(PA.V):
        ps, pj = (PA.box_key <= box_hi_nlo).all(axis=2).nonzero()  # bounding boxes overlap
        if len(ps):
            K, RSp = PA.packed[pj], RS[ps]  # (G, W, 8): vertex, edge vector, outward normal, offset, edge exists
            if (K[..., 0:2] @ np.swapaxes(RSp[..., 4:6], 1, 2) <= RSp[:, None, :, 6]).all():
                X0, X1, okp = K[..., 0:2], K[..., 0:2] + K[..., 2:4], K[..., 7] > 0.0  # all inside R: no clipping
            else:
                # slots: the piece's edges, then R's, each row a slot and the side it lies on (as K); every
                # slot clipped to the piece and to R
                Z = np.concatenate([K, RSp], axis=1)  # (G, W + 8, 8)
                XS, XD = Z[..., 0:2], Z[..., 2:4]
                t0, t1, okp = _clip_t(XS, XD, Z[..., 4:6], Z[..., 6])
                okp &= Z[..., 7] > 0.0
                X0, X1 = XS + t0[..., None] * XD, XS + t1[..., None] * XD
                # pieces that only touch R (no area inside it) are not obstacles there
                cps = c[ps][:, None]
                Q0, Q1 = X0 - cps, X1 - cps
                area = np.where(okp, Q0[..., 0] * Q1[..., 1] - Q0[..., 1] * Q1[..., 0], 0.0).sum(axis=1)
                sel = area > 2e-14
                if not sel.all():
                    ps, X0, X1, okp = ps[sel], X0[sel], X1[sel], okp[sel]
            Gp = len(ps)
    D = obs.discs
    if len(D):
        ds, dj = (obs.disc_box_key <= box_hi_nlo).all(axis=2).nonzero()  # bounding boxes overlap
        if len(ds):
            Dc, Dr = D[dj, :2], D[dj, 2]
            RSd = RS[ds]
            meet = ((RSd[..., 4] * Dc[:, None, 0] + RSd[..., 5] * Dc[:, None, 1]) <= RSd[..., 6]).all(axis=1)  # centre in R
            if not meet.all():  # else the disc meets R if it reaches one of R's edges
                dist, _ = _point_segment_closest(Dc[:, None], RSd[..., 0:2], RSd[..., 2:4])
                meet |= np.where(RSd[..., 7] > 0.0, dist, np.inf).min(axis=1) < Dr
                ds, Dc, Dr = ds[meet], Dc[meet], Dr[meet]
            Gd = len(ds)
    G = Gp + Gd
    if not G:
        return
    # ---- all pairs (polygon pairs, then disc pairs): their slots as one flat list, SE[v] = (start, end)
    # of slot v, pair k's slots contiguous from first[k] (discs: their circumscribed polygons), and their
    # support points SP (G, Ws, 2): polygon pairs their slot ends (unused slots repeat a used one), discs
    # their centre (support = min n.x - r, exact for discs)
    seg, rr, pair, SE, nslot, SP = [], [], [], [], [], []
    Ws = 2 * X0.shape[1] if Gp else 1
    if Gp:
        X01 = np.stack([X0, X1], axis=2)  # (Gp, W, 2 ends, 2)
        seg.append(ps)
        rr.append(np.zeros(Gp))
        pair.append(okp.nonzero()[0])
        SE.append(X01[okp])
        nslot.append(okp.sum(axis=1))
        fill = X0[np.arange(Gp), okp.argmax(axis=1)][:, None]
        SP.append(np.where(np.repeat(okp, 2, axis=1)[..., None], X01.reshape(Gp, Ws, 2), fill))
    if Gd:
        n_sides = st.corridor_circle_sides
        seg.append(ds)
        rr.append(Dr)
        pair.append(np.repeat(np.arange(Gp, G), n_sides))
        SE.append((Dc[:, None, None] + Dr[:, None, None, None] * _unit_circumscribed(n_sides)).reshape(-1, 2, 2))
        nslot.append(np.full(Gd, n_sides))
        SP.append(np.broadcast_to(Dc[:, None], (Gd, Ws, 2)))
    if Gp and Gd:
        seg, rr, pair, SE, nslot, SP = (np.concatenate(v) for v in (seg, rr, pair, SE, nslot, SP))
    else:
        seg, rr, pair, SE, nslot, SP = (v[0] for v in (seg, rr, pair, SE, nslot, SP))
    first = np.cumsum(nslot) - nslot
    # slots in their segment's frame: local = ((x - c).u, (x - c).w), lx[v], ly[v] (n, 2 ends)
    sv = seg[pair]
    Fs = F[sv, None]  # (n, 1, 11)
    Q = SE - Fs[..., 4:6]
    lx, ly = Q[..., 0] * Fs[..., 0] + Q[..., 1] * Fs[..., 1], Q[..., 0] * Fs[..., 2] + Q[..., 1] * Fs[..., 3]

    # ---- ellipse: shrink the minor axis until it touches the nearest piece (closed form)
    b2 = a * a
    np.minimum.at(b2, seg, np.minimum.reduceat(_shrink_b2(lx[:, 0], ly[:, 0], lx[:, 1], ly[:, 1], Fs[:, 0, 6]), first))
    bm = np.maximum(np.sqrt(b2), 1e-9)

    # ---- every pair's tangent half-plane at its closest point in the ellipse metric
    ex, ey = lx / Fs[..., 6], ly / bm[sv, None]
    dist, gx, gy = _closest_to_origin(ex[:, 0], ey[:, 0], ex[:, 1], ey[:, 1], pair, first)
    Fp = F[seg]
    gxa, gyb = gx / Fp[:, 6], gy / bm[seg]  # gradient of the ellipse's form (/2), in the frame u, w
    n = Fp[:, 0:2] * gxa[:, None] + Fp[:, 2:4] * gyb[:, None]
    nn = np.hypot(n[:, 0], n[:, 1])
    n /= nn[:, None]
    tiny = nn < 1e-15
    if tiny.any():
        n[tiny] = Fp[tiny, 2:4] * np.where(gy[tiny] >= 0, 1.0, -1.0)[:, None]

    # ---- Liu's order per segment; kill[s, i, j]: pair j lies entirely outside pair i's half-plane
    order = np.lexsort((dist, seg))
    cntl = np.bincount(seg, minlength=S).tolist()
    gm = max(cntl)
    ol, ordl, k0 = order.tolist(), [], 0
    for cs in cntl:  # pairs of segment s in Liu's order, padded (with pair 0) to gm
        ordl.append(ol[k0 : k0 + cs] + [0] * (gm - cs))
        k0 += cs
    ord2d = np.array(ordl)
    nI, rJ, SPI = n[ord2d], rr[ord2d], SP[ord2d]  # (S, gm, 2), (S, gm), (S, gm, Ws, 2)
    # sup[s, i, j]: support of pair j along pair i's normal; pair i's offset oI[s, i] = sup[s, i, i]
    sup = (SPI.reshape(S, 1, -1, 2) @ nI[..., None]).reshape(S, gm, gm, -1).min(axis=3) - rJ[:, None]
    oI = np.diagonal(sup, axis1=1, axis2=2)  # (S, gm)
    kill = sup >= (oI - _EPS_OFFSET)[..., None]  # (S, gm, gm)
    nb = (gm + 7) // 8  # kill row (s, i) as the bits of bytes (s gm + i) nb ...: bit j = kill[s, i, j]
    kbits = np.packbits(kill, axis=-1, bitorder="little").tobytes()
    # keep sets: a tangent half-plane cutting into one is replaced by the Euclidean separating one
    need = np.maximum(nI @ p[:, :, None], nI @ q[:, :, None])[..., 0] + r_keep > oI
    if body is not None:
        need[0] |= (body @ nI[0].T).max(axis=0) + r_body > oI[0]
    needl, nl, oIl = need.tolist(), n.tolist(), oI.tolist()
    for s in range(S):
        gs = cntl[s]
        nd, og, offs_s = needl[s], ordl[s], oIl[s]
        alive = (1 << gs) - 1  # bit i: pair og[i] not cut off yet
        while alive:
            i = (alive & -alive).bit_length() - 1  # the nearest one left
            kk = og[i]
            ni, oi = nl[kk], offs_s[i]
            o = (s * gm + i) * nb
            krow = int.from_bytes(kbits[o : o + nb], "little")
            if nd[i]:
                keep = np.vstack([wp[s : s + 2], body]) if (s == 0 and body is not None) else wp[s : s + 2]
                if kk < Gp:
                    S0, S1 = SE[first[kk] : first[kk] + nslot[kk]].transpose(1, 0, 2)
                    sep = _keep_separating(keep, np.vstack([S0, S1]), S0, S1, None)
                else:
                    j = kk - Gp
                    sep = _keep_separating(keep, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.array([*Dc[j], Dr[j]]))
                if sep is not None:
                    ni, oi = sep
                    cut = (SPI[s, :gs] @ ni).min(axis=1) - rJ[s, :gs] >= oi - _EPS_OFFSET
                    krow = int.from_bytes(np.packbits(cut, bitorder="little").tobytes(), "little")
            sel_n[s].append((float(ni[0]), float(ni[1])))
            sel_b[s].append(oi - _EPS_OFFSET)
            alive &= ~krow & ~(1 << i)


@functools.cache
def _kernel_library():
    """corridor_kernel.c built once per machine (cbuild), loaded through ctypes with ``cobra_tangent``'s
    signature set, once per process; None when it cannot be built (no compiler) or loaded: the numpy
    code runs instead."""
    import ctypes
    from pathlib import Path

    from cobra_cli.cbuild import build_shared

    src = (Path(__file__).with_name("corridor_kernel.c")).read_bytes()
    lib = build_shared(src, ["-O2"], "cobra_corridor", "the corridor kernel", announce=False)
    if lib is None:
        return None
    try:
        dll = ctypes.CDLL(str(lib))
        fn = dll.cobra_tangent
    except (OSError, AttributeError) as exc:  # a library that does not load: the numpy code
        import logging

        logging.getLogger(__name__).warning("corridor kernel: %s; using the numpy code", exc)
        return None
    i, d, p = ctypes.c_int, ctypes.c_double, ctypes.c_void_p
    fn.argtypes = [i, p, p, p, i, i, p, p, i, p, p, i, p, d, i, p, d, i, p, p, p]
    fn.restype = i
    return dll


def _native_tangent(wp, obs, st, F, RS, r_keep, body, r_body, sel_n, sel_b) -> bool:  # noqa: ANN001
    """_tangent_halfplanes' pairs, ellipses and greedy choice in C (corridor_kernel.c, the same algorithm);
    False if the kernel is unavailable or declined (the caller then runs the numpy code)."""
    lib = _kernel_library()
    if lib is None:
        return False
    fn = lib.cobra_tangent
    S = len(wp) - 1
    PA = obs.arrays
    P = len(PA.V)
    W = PA.packed.shape[1] if P else 0
    D = len(obs.discs)
    n_sides = int(st.corridor_circle_sides)
    cap = P + D
    alive = []  # the converted arrays must outlive the call

    def ptr(a) -> int | None:  # noqa: ANN001
        """The address of ``a`` as contiguous float64 (None, a NULL pointer, for an empty array)."""
        a = np.ascontiguousarray(a, dtype=float)
        alive.append(a)
        return a.ctypes.data if a.size else None

    out_n, out_b, out_cnt = np.zeros((S, cap, 2)), np.zeros((S, cap)), np.zeros(S, dtype=np.intc)
    rc = fn(S, ptr(wp), ptr(F), ptr(RS), P, W, ptr(PA.packed), ptr(PA.box_key),
            D, ptr(obs.discs), ptr(obs.disc_box_key) if D else None, n_sides,
            ptr(_unit_circumscribed(n_sides)), float(r_keep), 0 if body is None else len(body),
            None if body is None else ptr(body), float(r_body), cap,
            out_n.ctypes.data, out_b.ctypes.data, out_cnt.ctypes.data)
    if rc != 0:
        return False
    for s, c in enumerate(out_cnt.tolist()):
        sel_n[s] += [tuple(v) for v in out_n[s, :c].tolist()]
        sel_b[s] += out_b[s, :c].tolist()
    return True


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
    D = obs.discs
    return not len(D) or bool(np.all(shapely.distance(hull, shapely.points(D[:, :2])) > D[:, 2] + gap))


def _fit_first_segment(wp: np.ndarray, obs: ObstacleSet, bounds, body: np.ndarray, gap: float = _BODY_GAP) -> np.ndarray:
    """If the hull of the first segment and the initial body comes closer than ``gap`` to an obstacle,
    split the first segment so that a shorter first piece keeps that gap together with the body (when
    any does); if none does with ``gap``, the same with the 1 mm body gap."""
    for g in dict.fromkeys((max(gap, _BODY_GAP), _BODY_GAP)):
        if _hull_clear(np.vstack([wp[:2], body]), obs, bounds, g):
            return wp
        if not _hull_clear(np.vstack([wp[:1], body]), obs, bounds, g):
            continue  # the body itself is not this clear: nothing to gain
        for frac in (0.5, 0.25, 0.125, 0.0625):
            mid = wp[0] + frac * (wp[1] - wp[0])
            if _hull_clear(np.vstack([wp[:1], mid[None], body]), obs, bounds, g):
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
        # the body's polygon keeps the path's clearance from the obstacles where it can: the NMPC keeps
        # its (smooth, over-approximated) box a margin inside the polygon, which a 1 mm gap would not allow
        wp = _fit_first_segment(wp, obstacles, bounds, body, settings.clearance_m)
    return Corridor(tuple(_decompose(wp, obstacles, bounds, settings, body)), wp)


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
