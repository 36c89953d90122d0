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
"the decomposition" below); the only per-segment Python work is Liu's greedy scan over precomputed
bitmask-like rows and the final clipping of a few vertices. The polygon pieces' padded arrays are built
once per map (:class:`~cobra_cli.planning.geometry.PieceArrays`).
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
# once; Liu's greedy order is then a scan over bitmasks.

_A_BND = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])  # map bounds: left, right, bottom, top
_BOX_SU = np.array([-1.0, 1.0, 1.0, -1.0])  # box corner k = c + su_k hx u + sw_k hy w (CCW)
_BOX_SW = np.array([-1.0, -1.0, 1.0, 1.0])
_NEXT4 = np.array([1, 2, 3, 0])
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
    t1 = np.minimum(np.where(den > 1e-13, r, np.inf).min(axis=-1), 1.0)
    t0 = np.maximum(np.where(den < -1e-13, r, -np.inf).max(axis=-1), 0.0)
    ok = (t1 > t0 + _T_EMPTY) & ~((np.abs(den) <= 1e-13) & (num < -_PAR_TOL)).any(axis=-1)
    return t0, t1, ok


_UNIT_POLY: dict[int, np.ndarray] = {}


def _unit_circumscribed(sides: int) -> np.ndarray:
    """Vertices (sides + 1, 2) of the regular polygon circumscribing the unit circle, first repeated."""
    if sides not in _UNIT_POLY:
        ang = 2 * np.pi * np.arange(sides + 1) / sides
        _UNIT_POLY[sides] = np.column_stack([np.cos(ang), np.sin(ang)]) / math.cos(math.pi / sides)
    return _UNIT_POLY[sides]


def _shrink_b2(x0, y0, x1, y1, ok, a):  # noqa: ANN001, ANN202
    """Per row, the smallest b^2 at which the ellipse x^2/a^2 + y^2/b^2 = 1 (segment frame) touches
    the slots (x0, y0) -> (x1, y1) (rows of slots, mask ok; a (rows, 1)): closed form, a vertex on the
    ellipse or an edge at its point of tangency (a^2 nx^2 + b^2 ny^2 = d^2). (rows,), inf if none."""
    xa = x0 / a
    vb = np.where(ok & (np.abs(x0) < a), y0 * y0 / (1.0 - xa * xa), np.inf)
    ex, ey = x1 - x0, y1 - y0
    ll = ex * ex + ey * ey
    ln = np.sqrt(ll)
    nx, ny = ey / ln, -ex / ln
    d = nx * x0 + ny * y0
    b2 = (d * d - a * a * nx * nx) / (ny * ny)
    s = ((a * a * nx / d - x0) * ex + (b2 * ny / d - y0) * ey) / ll  # where the tangency point lies
    good = ok & (b2 > 0) & (np.abs(s - 0.5) <= 0.5)  # degenerate edges give NaN here, never True
    return np.minimum(vb.min(axis=1), np.where(good, b2, np.inf).min(axis=1))


def _closest_to_origin(x0, y0, x1, y1, ok):  # noqa: ANN001, ANN202
    """Per row, the point of the slots closest to the origin: distances (rows,), points x, y (rows,)."""
    ex, ey = x1 - x0, y1 - y0
    ee = ex * ex + ey * ey
    t = np.minimum(np.maximum(np.where(ee > 0, -(x0 * ex + y0 * ey) / ee, 0.0), 0.0), 1.0)
    cx, cy = x0 + t * ex, y0 + t * ey
    d = np.where(ok, np.hypot(cx, cy), np.inf)
    j = d.argmin(axis=1)
    r = np.arange(len(d))
    return d[r, j], cx[r, j], cy[r, j]


def _point_segment_closest(P: np.ndarray, S0: np.ndarray, S1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on segments S0 -> S1 (..., 2) to points P (..., 2) (broadcast): distances, points."""
    e = S1 - S0
    ee = e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]
    rel = P - S0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ee > 0, (rel[..., 0] * e[..., 0] + rel[..., 1] * e[..., 1]) / ee, 0.0)
    C = S0 + np.minimum(np.maximum(t, 0.0), 1.0)[..., None] * e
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
        dist, C = _point_segment_closest(disc[None, :2], k0, k1)
        i = int(np.argmin(dist))
        k_pt, o_pt = C[i], disc[:2]
    else:
        d1, C1 = _point_segment_closest(keep[:, None], s0[None], s1[None])  # keep points to piece slots
        d2, C2 = _point_segment_closest(pts[:, None], k0[None], k1[None])  # piece points to keep edges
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
    n = len(V)
    out: list = []
    ol: list = []
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        si, sj = s[i], s[j]
        if si <= 0.0:
            out.append(V[i])
            ol.append(lab[i])
            if sj > 0.0:  # leaving: the crossing point starts the new edge
                t = si / (si - sj)
                (xi, yi), (xj, yj) = V[i], V[j]
                out.append((xi + t * (xj - xi), yi + t * (yj - yi)))
                ol.append(label)
        elif sj <= 0.0:  # entering
            t = si / (si - sj)
            (xi, yi), (xj, yj) = V[i], V[j]
            out.append((xi + t * (xj - xi), yi + t * (yj - yi)))
            ol.append(lab[i])
    # drop repeated vertices (a clip through a vertex)
    m = len(out)
    keep = [math.hypot(out[i][0] - out[(i + 1) % m][0], out[i][1] - out[(i + 1) % m][1]) > 1e-12 for i in range(m)]
    if not all(keep):
        out = [v for v, k in zip(out, keep, strict=True) if k]
        ol = [x for x, k in zip(ol, keep, strict=True) if k]
    return out, ol


def _decompose_segments(
    wp: np.ndarray,
    obs: ObstacleSet,
    bounds: tuple[float, float, float, float],
    st: PlanningSettings,
    start_body: np.ndarray | None,
) -> list[CorridorPolygon]:
    """One polygon per segment wp[i] -> wp[i + 1] (wp (S + 1, 2)); start_body (2, 2) or None is kept in
    polygon 0 where it stays clear (see the module docstring)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _decompose(wp, obs, bounds, st, start_body)


def _decompose(wp, obs, bounds, st, start_body):  # noqa: ANN001, ANN202, C901, PLR0915
    S = len(wp) - 1
    m = float(st.corridor_box_margin_m)
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    # per segment, in plain floats (a handful of segments: cheaper than array calls): frame u, w, centre
    # c, semi-major axis a = half the segment, region R = local box ∩ bounds as rows A x <= b (box sides
    # -w, u, w, -u from corner k to k + 1, then bounds l, r, b, t), box corners, bounding box of R
    fr, Arows, brows, crn, inbl, lohi = [], [], [], [], [], []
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
        fr.append((ux, uy, wx, wy, cx, cy, max(0.5 * L, 1e-6)))
        Arows.append([(-wx, -wy), (ux, uy), (wx, wy), (-ux, -uy), *bnd_rows])
        brows.append([hy - cw, cu + hx, cw + hy, hx - cu, -xmin, xmax, -ymin, ymax])
        cc = [(cx + su * hx * ux + sw * hy * wx, cy + su * hx * uy + sw * hy * wy) for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        crn.append(cc)
        xs, ys = [v[0] for v in cc], [v[1] for v in cc]
        inbl.append(min(xs) >= xmin and min(ys) >= ymin and max(xs) <= xmax and max(ys) <= ymax)
        lohi.append((max(min(xs), xmin), max(min(ys), ymin), min(max(xs), xmax), min(max(ys), ymax)))
    sel_n: list[list] = [[] for _ in range(S)]
    sel_b: list[list[float]] = [[] for _ in range(S)]
    PA, D = obs.arrays, obs.discs
    if len(PA.V) or len(D):
        _tangent_halfplanes(wp, obs, bounds, st, start_body, fr, Arows, brows, crn, inbl, lohi, sel_n, sel_b)

    # ---- polygons: R ∩ the tangent half-planes (R: the box clipped by the bounds)
    out = []
    for s in range(S):
        V, lab = crn[s], [0, 1, 2, 3]
        rows_s, b_s = Arows[s], brows[s]
        if not inbl[s]:
            for k in range(4):
                V, lab = _clip_list(V, lab, rows_s[4 + k][0], rows_s[4 + k][1], b_s[4 + k], 4 + k)
        if sel_n[s]:
            rows_s, b_s = rows_s + sel_n[s], b_s + sel_b[s]
            for k in range(8, len(b_s)):
                V, lab = _clip_list(V, lab, rows_s[k][0], rows_s[k][1], b_s[k], k)
        idx = list(dict.fromkeys(lab))
        out.append(
            CorridorPolygon(
                np.array([rows_s[k] for k in idx], dtype=float).reshape(-1, 2),
                np.array([b_s[k] for k in idx], dtype=float),
                np.array(V, dtype=float).reshape(-1, 2),
                s,
            )
        )
    return out


def _tangent_halfplanes(wp, obs, bounds, st, start_body, fr, Arows, brows, crn, inbl, lohi, sel_n, sel_b):  # noqa: ANN001, ANN202, C901, PLR0912, PLR0915
    """Liu's tangent half-planes of every segment (steps 3-5 of the module docstring), appended to
    sel_n[s] (unit normals (x, y)) and sel_b[s] (offsets) in the order they were chosen."""
    S = len(wp) - 1
    p, q = wp[:-1], wp[1:]
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    F = np.array(fr)
    c, a = F[:, 4:6], F[:, 6]
    A_reg = np.array(Arows)
    b_reg = np.array(brows)
    corners = np.array(crn)
    LH = np.array(lohi)
    lo, hi = LH[:, :2], LH[:, 2:]
    # R's edges: box sides and bounds sides, each clipped to R
    R0 = np.empty((S, 8, 2))
    R1 = np.empty((S, 8, 2))
    R0[:, :4], R1[:, :4] = corners, corners[:, _NEXT4]
    R0[:, 4:] = ((xmin, ymax), (xmax, ymin), (xmin, ymin), (xmax, ymax))
    R1[:, 4:] = ((xmin, ymin), (xmax, ymax), (xmax, ymin), (xmin, ymax))
    if all(inbl):  # the bounds do not cut any box
        R_ok = np.zeros((S, 8), dtype=bool)
        R_ok[:, :4] = True
    else:
        ED = R1 - R0
        t0, t1, R_ok = _clip_t(R0, ED, A_reg, b_reg)
        R0, R1 = R0 + t0[..., None] * ED, R0 + t1[..., None] * ED

    # keep sets: the segment (+ r_keep); for segment 0 the start body too (+ r_body) when it is clear
    r_keep = min(st.corridor_keep_radius_m, 0.5 * st.clearance_m) if st.clearance_m > 0 else st.corridor_keep_radius_m
    r_body = min(_BODY_GAP, r_keep)
    body = None
    if start_body is not None:
        cand = np.vstack([wp[:2], start_body])
        if np.all(cand @ A_reg[0].T <= b_reg[0] - r_body) and _hull_clear(cand, obs, bounds, r_body):
            body = np.asarray(start_body, dtype=float)

    # ---- obstacle pieces meeting R, per segment: polygon pairs (edge soups) and disc pairs
    Gp = Gd = 0
    PA = obs.arrays
    if len(PA.V):
        bb = PA.aabb
        ov = (bb[:, 0] <= hi[:, None, 0]) & (bb[:, 2] >= lo[:, None, 0]) & (bb[:, 1] <= hi[:, None, 1]) & (bb[:, 3] >= lo[:, None, 1])
        ps, pj = ov.nonzero()
        if len(ps):
            K = PA.packed[pj]  # (G, W, 7): vertex, edge vector, outward normal, offset
            V, okp = K[..., 0:2], PA.mask[pj]
            Ar, br = A_reg[ps], b_reg[ps]
            if (V @ np.swapaxes(Ar, 1, 2) <= br[:, None]).all() and R_ok[ps].all():
                X0, X1 = V, V + K[..., 2:4]  # every piece lies inside its R: no clipping
            else:
                # slots: the piece's edges, then R's; each clipped to the piece and to R
                Wn = V.shape[1]
                R0p = R0[ps]
                X0 = np.concatenate([V, R0p], axis=1)
                XD = np.concatenate([K[..., 2:4], R1[ps] - R0p], axis=1)
                NC = np.concatenate([np.concatenate([Ar, br[..., None]], axis=2), K[..., 4:7]], axis=1)
                t0, t1, okc = _clip_t(X0, XD, NC[..., 0:2], NC[..., 2])
                okc[:, :Wn] &= okp
                okc[:, Wn:] &= R_ok[ps]
                X0, X1 = X0 + t0[..., None] * XD, X0 + t1[..., None] * XD
                okp = okc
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
        near = (D[:, 0] + D[:, 2] >= lo[:, None, 0]) & (D[:, 0] - D[:, 2] <= hi[:, None, 0])
        near &= (D[:, 1] + D[:, 2] >= lo[:, None, 1]) & (D[:, 1] - D[:, 2] <= hi[:, None, 1])
        ds, dj = near.nonzero()
        if len(ds):
            Dc, Dr = D[dj, :2], D[dj, 2]
            Ad, bd = A_reg[ds], b_reg[ds]
            inside = ((Ad[..., 0] * Dc[:, None, 0] + Ad[..., 1] * Dc[:, None, 1]) <= bd).all(axis=1)
            dist, _ = _point_segment_closest(Dc[:, None], R0[ds], R1[ds])
            meet = inside | (np.where(R_ok[ds], dist, np.inf).min(axis=1) < Dr)  # the disc meets R
            if not meet.all():
                ds, Dc, Dr = ds[meet], Dc[meet], Dr[meet]
            Gd = len(ds)
    G = Gp + Gd
    # ---- all pairs together: slots in the segment frame (discs: their circumscribed polygons)
    if G and not Gd:  # polygon pieces only: the soups as they are
        seg, PX0, PX1, ok, rr = ps, X0, X1, okp, np.zeros(G)
    elif G:
        sides = st.corridor_circle_sides
        W = max(X0.shape[1] if Gp else 0, sides)
        seg = np.empty(G, dtype=int)
        PX0 = np.empty((G, W, 2))
        PX1 = np.empty((G, W, 2))
        ok = np.zeros((G, W), dtype=bool)
        rr = np.zeros(G)
        if Gp:
            wn = X0.shape[1]
            seg[:Gp] = ps
            PX0[:Gp, :wn], PX1[:Gp, :wn], ok[:Gp, :wn] = X0, X1, okp
            if wn < W:
                PX0[:Gp, wn:] = PX1[:Gp, wn:] = X0[:, :1]
        if Gd:
            U = _unit_circumscribed(sides)
            seg[Gp:] = ds
            pr = Dc[:, None] + Dr[:, None, None] * U
            PX0[Gp:, :sides], PX1[Gp:, :sides], ok[Gp:, :sides] = pr[:, :-1], pr[:, 1:], True
            if sides < W:
                PX0[Gp:, sides:] = PX1[Gp:, sides:] = pr[:, :1]
            rr[Gp:] = Dr
    if G:
        M = F[:, :4].reshape(S, 2, 2).transpose(0, 2, 1)  # columns u, w: local = (x - c) @ M
        Mseg, cseg, aseg = M[seg], c[seg][:, None], a[seg][:, None]
        L0, L1 = (PX0 - cseg) @ Mseg, (PX1 - cseg) @ Mseg  # (G, W, 2) segment frame
        lx0, ly0, lx1, ly1 = L0[..., 0], L0[..., 1], L1[..., 0], L1[..., 1]

        # ---- ellipse: shrink the minor axis until it touches the nearest piece (closed form)
        b2 = a * a
        np.minimum.at(b2, seg, _shrink_b2(lx0, ly0, lx1, ly1, ok, aseg))
        bm = np.maximum(np.sqrt(b2), 1e-9)
        bseg = bm[seg][:, None]

        # ---- every pair's tangent half-plane at its closest point in the ellipse metric
        dist, gx, gy = _closest_to_origin(lx0 / aseg, ly0 / bseg, lx1 / aseg, ly1 / bseg, ok)
        gl = np.empty((G, 2, 1))
        gl[:, 0, 0], gl[:, 1, 0] = gx / aseg[:, 0], gy / bseg[:, 0]  # gradient of the ellipse's form (/2)
        n = (Mseg @ gl)[..., 0]
        nn = np.hypot(n[:, 0], n[:, 1])
        tiny = nn < 1e-15
        n /= np.where(tiny, 1.0, nn)[:, None]
        if tiny.any():
            n[tiny] = Mseg[tiny, :, 1] * np.where(gy[tiny] >= 0, 1.0, -1.0)[:, None]
        # support points: polygon pairs their slot ends (unused slots repeat a used one), discs their
        # centre (support = min n.x - r, exact for discs)
        first = ok.argmax(axis=1)
        SP = np.concatenate([PX0, PX1], axis=1)  # (G, 2W, 2)
        SP = np.where(np.concatenate([ok, ok], axis=1)[..., None], SP, PX0[np.arange(G), first][:, None])
        if Gd:
            SP[Gp:] = Dc[:, None]
        off = (SP @ n[:, :, None])[..., 0].min(axis=1) - rr

        # ---- Liu's order per segment; kill[s, i, j]: pair j lies entirely outside pair i's half-plane
        order = np.lexsort((dist, seg))
        cnt = np.bincount(seg, minlength=S)
        so = seg[order]
        gm = int(cnt.max())
        ord2d = np.zeros((S, gm), dtype=int)  # pairs of segment s in Liu's order (padding: cnt[s] on)
        ord2d[so, np.arange(G) - (np.cumsum(cnt) - cnt)[so]] = order
        nI, oI, rJ = n[ord2d], off[ord2d], rr[ord2d]  # (S, gm, 2), (S, gm), (S, gm)
        SPI = SP[ord2d]  # (S, gm, 2W, 2)
        sup = (SPI.reshape(S, 1, -1, 2) @ nI[..., None]).reshape(S, gm, gm, -1).min(axis=3) - rJ[:, None]
        kill = sup >= (oI - _EPS_OFFSET)[..., None]  # (S, gm, gm)
        # keep sets: a tangent half-plane cutting into one is replaced by the Euclidean separating one
        need = np.maximum(nI @ p[:, :, None], nI @ q[:, :, None])[..., 0] + r_keep > oI
        if body is not None:
            need[0] |= (body @ nI[0].T).max(axis=0) + r_body > oI[0]
        pv = ord2d
        killl, needl, ordl, cntl = kill.tolist(), need.tolist(), pv.tolist(), cnt.tolist()
        for s in range(S):
            gs = cntl[s]
            alive = [True] * gs
            ks, nd, og = killl[s], needl[s], ordl[s]
            for i in range(gs):
                if not alive[i]:
                    continue
                kk = og[i]
                ni, oi = n[kk], float(off[kk])
                krow = ks[i]
                if nd[i]:
                    keep = np.vstack([wp[s : s + 2], body]) if (s == 0 and body is not None) else wp[s : s + 2]
                    if kk < Gp:
                        sl = ok[kk]
                        sep = _keep_separating(keep, np.vstack([PX0[kk][sl], PX1[kk][sl]]), PX0[kk][sl], PX1[kk][sl], None)
                    else:
                        j = kk - Gp
                        sep = _keep_separating(keep, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.array([*Dc[j], Dr[j]]))
                    if sep is not None:
                        ni, oi = sep
                        krow = ((SPI[s, :gs] @ ni).min(axis=1) - rJ[s, :gs] >= oi - _EPS_OFFSET).tolist()
                sel_n[s].append((float(ni[0]), float(ni[1])))
                sel_b[s].append(oi - _EPS_OFFSET)
                alive[i] = False
                alive = [al and not kl for al, kl in zip(alive, krow, strict=False)]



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
