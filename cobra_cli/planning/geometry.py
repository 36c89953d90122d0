"""Exact obstacle geometry shared by the planners and the safety corridor.

Obstacles are kept as convex pieces: polygon and box obstacles as convex polygons (a non-convex polygon
is split into constrained Delaunay triangles), circle obstacles as exact discs (centre, radius). Every
collision test here is exact (distances to polygons by shapely/GEOS, to discs analytically); the map
bounds act as walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient

from cobra_cli.world.model import Obstacle, World


def convex_pieces(poly: Polygon) -> list[np.ndarray]:
    """Convex pieces of a polygon (holes allowed) as CCW (V, 2) vertex arrays (no repeated closing vertex)."""
    poly = orient(poly, 1.0)
    if poly.convex_hull.area - poly.area <= 1e-12 * max(1.0, poly.area):
        return [np.asarray(poly.exterior.coords[:-1], dtype=float)]
    tris = shapely.constrained_delaunay_triangles(poly)
    out = []
    for t in shapely.get_parts(tris):
        if t.area > 0:
            out.append(np.asarray(orient(t, 1.0).exterior.coords[:-1], dtype=float))
    return out


@dataclass(frozen=True)
class PieceArrays:
    """The polygon pieces as padded arrays for vectorised geometry (built once per map).

    P pieces, at most W vertices each. V: (P, W, 2) CCW vertices, padded by repeating the last one;
    V1: (P, W, 2) end of edge w (vertex w + 1, cyclic); mask: (P, W) edge w exists; N: (P, W, 2)
    outward unit edge normals and c: (P, W) offsets, the piece being {x : N x <= c} (padding rows
    0 x <= 1); aabb: (P, 4) xmin, ymin, xmax, ymax; box_key: (P, 4) xmin, ymin, -xmax, -ymax (the
    piece's box meets the box [lo, hi] iff box_key <= (hi, -lo), one comparison); packed: (P, W, 8) the
    columns V, V1 - V, N, c and mask (1.0 / 0.0) side by side (one gather per use).
    """

    V: np.ndarray
    V1: np.ndarray
    mask: np.ndarray
    N: np.ndarray
    c: np.ndarray
    aabb: np.ndarray
    box_key: np.ndarray
    packed: np.ndarray

    @staticmethod
    def from_polys(polys: tuple[np.ndarray, ...] | list[np.ndarray]) -> PieceArrays:
        P = len(polys)
        if not P:
            z = np.zeros((0, 0, 2))
            return PieceArrays(z, z, np.zeros((0, 0), bool), z, np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 0, 8)))
        sizes = np.array([len(p) for p in polys])
        W = int(sizes.max())
        Vall = np.vstack(polys)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        ends = starts + sizes - 1
        rows = np.repeat(np.arange(P), sizes)
        cols = np.arange(len(Vall)) - np.repeat(starts, sizes)
        nxt = np.arange(1, len(Vall) + 1)
        nxt[ends] = starts
        V = np.repeat(Vall[ends][:, None], W, axis=1)  # padding: the last vertex
        V1 = V.copy()
        V[rows, cols] = Vall
        V1[rows, cols] = Vall[nxt]
        e = V1 - V
        le = np.hypot(e[..., 0], e[..., 1])
        mask = le > 1e-15
        N = np.zeros((P, W, 2))
        N[..., 0] = np.where(mask, e[..., 1], 0.0) / np.where(mask, le, 1.0)
        N[..., 1] = np.where(mask, -e[..., 0], 0.0) / np.where(mask, le, 1.0)
        c = np.where(mask, N[..., 0] * V[..., 0] + N[..., 1] * V[..., 1], 1.0)
        aabb = np.concatenate([V.min(axis=1), V.max(axis=1)], axis=1)
        box_key = np.concatenate([aabb[:, :2], -aabb[:, 2:]], axis=1)
        packed = np.concatenate([V, e, N, c[..., None], mask[..., None]], axis=2)
        return PieceArrays(V, V1, mask, N, c, aabb, box_key, packed)


@dataclass(frozen=True)
class ObstacleSet:
    """Convex pieces of a map's obstacles.

    polys: tuple of (V_k, 2) CCW convex vertex arrays (pieces of polygon and box obstacles);
    poly_owner: (P,) index of the obstacle each piece comes from;
    discs: (D, 3) circle obstacles as (cx, cy, r); disc_owner: (D,) their obstacle indices.
    """

    polys: tuple[np.ndarray, ...]
    poly_owner: np.ndarray
    discs: np.ndarray
    disc_owner: np.ndarray
    _shapes: tuple = field(default=(), repr=False, compare=False)
    _aabb: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)), repr=False, compare=False)
    _V: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False, compare=False)
    _starts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int), repr=False, compare=False)
    _arrays: PieceArrays | None = field(default=None, repr=False, compare=False)
    _disc_box_key: np.ndarray | None = field(default=None, repr=False, compare=False)

    @staticmethod
    def from_obstacles(obstacles: tuple[Obstacle, ...] | list[Obstacle]) -> ObstacleSet:
        polys: list[np.ndarray] = []
        owner: list[int] = []
        discs: list[tuple[float, float, float]] = []
        downer: list[int] = []
        for i, o in enumerate(obstacles):
            if o.kind == "circle":
                cx, cy = o.params["center"]
                discs.append((float(cx), float(cy), float(o.params["radius"])))
                downer.append(i)
                continue
            if o.kind == "box":
                (cx, cy), (w, h) = o.params["center"], o.params["size"]
                yaw = float(o.params.get("yaw", 0.0))
                c, s = math.cos(yaw), math.sin(yaw)
                loc = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
                pts = loc @ np.array([[c, s], [-s, c]]) + np.array([cx, cy])
                pieces = [pts]
            else:
                pieces = convex_pieces(Polygon(o.params["points"]))
            polys.extend(pieces)
            owner.extend([i] * len(pieces))
        return ObstacleSet.from_pieces(polys, owner, discs, downer)

    @staticmethod
    def from_pieces(
        polys: list[np.ndarray],
        owner: list[int] | None = None,
        discs: list[tuple[float, float, float]] = (),
        downer: list[int] = (),
    ) -> ObstacleSet:
        """From convex CCW pieces (V, 2) (owner: obstacle index of each, default its own index) and discs."""
        owner = list(range(len(polys))) if owner is None else owner
        shapes = tuple(Polygon(p) for p in polys)
        for s in shapes:
            shapely.prepare(s)
        aabb = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in polys]).reshape(-1, 4)
        return ObstacleSet(
            tuple(polys),
            np.asarray(owner, dtype=int),
            np.asarray(discs, dtype=float).reshape(-1, 3),
            np.asarray(downer, dtype=int),
            shapes,
            aabb,
            np.vstack(polys) if polys else np.zeros((0, 2)),
            np.concatenate([[0], np.cumsum([len(p) for p in polys])[:-1]]).astype(int) if polys else np.zeros(0, dtype=int),
            PieceArrays.from_polys(polys),
        )

    @staticmethod
    def from_world(world: World) -> ObstacleSet:
        return ObstacleSet.from_obstacles(world.obstacles)

    @property
    def aabb(self) -> np.ndarray:
        """(P, 4) bounding boxes (xmin, ymin, xmax, ymax) of the polygon pieces."""
        return self._aabb

    @property
    def vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """All polygon-piece vertices concatenated (T, 2), and the start index of each piece (P,)."""
        return self._V, self._starts

    @property
    def arrays(self) -> PieceArrays:
        """The polygon pieces as padded arrays (see :class:`PieceArrays`)."""
        if self._arrays is None:  # built directly rather than by from_obstacles
            object.__setattr__(self, "_arrays", PieceArrays.from_polys(self.polys))
        return self._arrays

    @property
    def disc_box_key(self) -> np.ndarray:
        """(D, 4) cx - r, cy - r, -(cx + r), -(cy + r): the discs' bounding boxes as PieceArrays.box_key."""
        if self._disc_box_key is None:
            D = self.discs
            object.__setattr__(self, "_disc_box_key", np.concatenate([D[:, :2] - D[:, 2:], -(D[:, :2] + D[:, 2:])], axis=1))
        return self._disc_box_key

    @property
    def shapes(self) -> tuple[Polygon, ...]:
        """Shapely polygons of the polygon pieces (prepared)."""
        return self._shapes

    def __len__(self) -> int:
        return len(self.polys) + len(self.discs)

    def distance_points(self, pts: np.ndarray) -> np.ndarray:
        """Exact distance from each point (N, 2) to the nearest obstacle, m (0 inside); inf if none."""
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        d = np.full(len(pts), np.inf)
        if len(self.discs):
            dd = np.hypot(pts[:, None, 0] - self.discs[None, :, 0], pts[:, None, 1] - self.discs[None, :, 1])
            d = np.minimum(d, np.maximum(dd - self.discs[None, :, 2], 0.0).min(axis=1))
        if self.polys:
            geoms = shapely.points(pts)
            dp = shapely.distance(geoms[:, None], np.asarray(self._shapes, dtype=object)[None, :])
            d = np.minimum(d, dp.min(axis=1))
        return d

    def _index(self) -> tuple:
        """Spatial index (built once): the discs bucketed in square cells (sorted by cell, CSR starts),
        an STRtree of the polygon pieces, and the largest disc radius."""
        t = self.__dict__.get("_index_cache")
        if t is None:
            D = self.discs
            rmax = float(D[:, 2].max()) if len(D) else 0.0
            grid = None
            if len(D):
                lo = D[:, :2].min(axis=0)
                span = float(np.max(D[:, :2].max(axis=0) - lo))
                h = max(4.0 * rmax, span / 4096.0, 1e-3)  # cell side: a few discs across, at most 4096 cells a side
                ij = np.floor((D[:, :2] - lo) / h).astype(np.int64)
                ny = int(ij[:, 1].max()) + 1
                key = ij[:, 0] * ny + ij[:, 1]
                order = np.argsort(key, kind="stable")
                grid = ((float(lo[0]), float(lo[1])), h, int(ij[:, 0].max()) + 1, ny, key[order], order)
            tree = shapely.STRtree(np.asarray(self._shapes, dtype=object)) if self._shapes else None
            t = (grid, tree, rmax)
            object.__setattr__(self, "_index_cache", t)
        return t

    def _discs_near(self, p: np.ndarray, q: np.ndarray, R: float) -> np.ndarray:
        """Indices (sorted) of the discs whose centre may lie within R of the segment p-q (all of those do):
        the discs of the cells that meet the segment's band, column by column."""
        (cx, cy), h, nx, ny, keys, order = self._index()[0]
        px, py, qx, qy = float(p[0]), float(p[1]), float(q[0]), float(q[1])
        i0 = max(int((min(px, qx) - R - cx) // h), 0)
        i1 = min(int((max(px, qx) + R - cx) // h), nx - 1)
        if i1 < i0:
            return order[:0]
        if i1 - i0 < 6:  # a few columns: scalar arithmetic (the same cells) is cheaper than numpy calls
            xl, xh = min(px, qx), max(px, qx)
            slope = None if i1 == i0 or px == qx else (qy - py) / (qx - px)
            ss, parts = keys.searchsorted, []
            for i in range(i0, i1 + 1):
                if slope is None:
                    ylo, yhi = min(py, qy), max(py, qy)
                else:
                    xa = min(max(cx + i * h - R, xl), xh)
                    xb = min(max(cx + (i + 1) * h + R, xl), xh)
                    ya, yb = py + slope * (xa - px), py + slope * (xb - px)
                    ylo, yhi = min(ya, yb), max(ya, yb)
                j0 = max(int((ylo - R - cy) // h), 0)
                j1 = min(int((yhi + R - cy) // h), ny - 1)
                if j1 >= j0:
                    parts.append(order[ss(i * ny + j0, "left"):ss(i * ny + j1, "right")])
            if not parts:
                return order[:0]
            return np.sort(parts[0] if len(parts) == 1 else np.concatenate(parts))
        cols = np.arange(i0, i1 + 1)
        if px == qx:
            ylo = np.full(len(cols), min(py, qy))
            yhi = np.full(len(cols), max(py, qy))
        else:  # the segment's y over each column's x range grown by R (clipped to the segment)
            xa = np.clip(cx + cols * h - R, min(px, qx), max(px, qx))
            xb = np.clip(cx + (cols + 1) * h + R, min(px, qx), max(px, qx))
            slope = (qy - py) / (qx - px)
            ya, yb = py + slope * (xa - px), py + slope * (xb - px)
            ylo, yhi = np.minimum(ya, yb), np.maximum(ya, yb)
        j0 = np.maximum(((ylo - R - cy) // h).astype(np.int64), 0)
        j1 = np.minimum(((yhi + R - cy) // h).astype(np.int64), ny - 1)
        a = keys.searchsorted(cols * ny + j0, "left")
        b = keys.searchsorted(cols * ny + j1, "right")
        b = np.maximum(a, b)
        n = b - a
        if len(n) == 1:
            return np.sort(order[a[0]:b[0]])
        tot = int(n.sum())
        if not tot:
            return order[:0]
        # the slices order[a_k:b_k] concatenated without a Python loop
        off = np.repeat(a - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
        return np.sort(order[np.arange(tot) + off])

    def near_indices(self, p: np.ndarray, q: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """(disc indices, polygon-piece indices), sorted, of the obstacles that come within ``radius`` of the
        segment p-q (possibly a few more discs)."""
        _, tree, rmax = self._index()
        p, q = np.asarray(p, float), np.asarray(q, float)
        d = self._discs_near(p, q, radius + rmax) if len(self.discs) else np.zeros(0, dtype=np.int64)
        k = (np.sort(tree.query(LineString([p, q]) if np.any(p != q) else Point(p), predicate="dwithin",
                                distance=radius)) if tree is not None else np.zeros(0, dtype=np.int64))
        return d, k

    def near(self, segments: list[tuple[np.ndarray, np.ndarray]], radius: float,
             cache: dict | None = None) -> ObstacleSet:
        """The obstacles that come within ``radius`` of any of the segments [(p, q), ...] (possibly a few
        more), as an ObstacleSet for distance queries (:meth:`distance_segment`) near them; small sets are
        returned whole. ``cache``: a dict keeping each segment's indices for later calls."""
        if len(self) <= 64:
            return self
        di, pi = [], []
        for p, q in segments:
            key = (float(p[0]), float(p[1]), float(q[0]), float(q[1]), float(radius))
            got = cache.get(key) if cache is not None else None
            if got is None:
                got = self.near_indices(p, q, radius)
                if cache is not None:
                    cache[key] = got
            di.append(got[0])
            pi.append(got[1])
        d = np.unique(np.concatenate(di)) if len(di) > 1 else di[0]
        k = np.unique(np.concatenate(pi)) if len(pi) > 1 else pi[0]
        return ObstacleSet(tuple(self.polys[i] for i in k), self.poly_owner[k], self.discs[d], self.disc_owner[d],
                           tuple(self._shapes[i] for i in k))

    def _disc_segment_distance(self, idx: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Signed distances (m) from the segment p-q to the discs ``idx``; elementwise arithmetic, so that
        :meth:`distance_segments` gives the same bits."""
        D = self.discs[idx]
        vx, vy = float(q[0] - p[0]), float(q[1] - p[1])
        vv = vx * vx + vy * vy
        cx, cy = D[:, 0] - p[0], D[:, 1] - p[1]
        t = np.minimum(np.maximum((cx * vx + cy * vy) / vv, 0.0), 1.0) if vv > 0 else 0.0
        ex, ey = cx - t * vx, cy - t * vy
        return np.sqrt(ex * ex + ey * ey) - D[:, 2]

    def distance_segments(self, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """:meth:`distance_segment` of each segment P[k]-Q[k] ((K, 2) each), (K,), measuring every obstacle
        at once (for small sets: :meth:`near`)."""
        P, Q = np.asarray(P, float).reshape(-1, 2), np.asarray(Q, float).reshape(-1, 2)
        d = np.full(len(P), math.inf)
        if len(self.discs):
            D = self.discs
            vx, vy = (Q[:, 0] - P[:, 0])[:, None], (Q[:, 1] - P[:, 1])[:, None]
            vv = vx * vx + vy * vy
            cx, cy = D[None, :, 0] - P[:, 0:1], D[None, :, 1] - P[:, 1:2]
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.where(vv > 0, np.minimum(np.maximum((cx * vx + cy * vy) / vv, 0.0), 1.0), 0.0)
            ex, ey = cx - t * vx, cy - t * vy
            d = np.minimum(d, (np.sqrt(ex * ex + ey * ey) - D[None, :, 2]).min(axis=1))
        if self.polys:
            same = np.all(P == Q, axis=1)
            geo = np.where(same, shapely.points(P), shapely.linestrings(np.stack([P, Q], axis=1)))
            d = np.minimum(d, shapely.distance(geo[:, None], np.asarray(self._shapes, dtype=object)[None, :]).min(axis=1))
        return np.maximum(d, 0.0)

    def distance_segment(self, p: np.ndarray, q: np.ndarray, upto: float | None = None) -> float:
        """Exact distance from the segment p-q to the nearest obstacle, m; with ``upto``: the exact distance
        when it is below ``upto``, else some value >= ``upto`` (enough for a validity test).

        Only the obstacles near the segment are measured (the discs by their cells, the polygon pieces by an
        STRtree), the search radius grown until the nearest found is provably the nearest of all: the same
        value as measuring every obstacle (a 20,000-disc map made the path stage take minutes)."""
        p = np.asarray(p, dtype=float)
        q = np.asarray(q, dtype=float)
        n_d, n_p = len(self.discs), len(self.polys)
        if n_d + n_p == 0:
            return math.inf
        line = None
        if n_d + n_p <= 64:  # small maps: measure everything
            d = math.inf
            if n_d:
                d = float(self._disc_segment_distance(np.arange(n_d), p, q).min())
            if n_p:
                line = LineString([p, q]) if np.any(p != q) else Point(p)
                d = min(d, float(shapely.distance(line, np.asarray(self._shapes, dtype=object)).min()))
            return max(d, 0.0)
        _, tree, rmax = self._index()
        R = (0.5 if upto is None else max(float(upto), 1e-6)) + rmax
        while True:
            d = math.inf
            n_found = 0
            if n_d:
                idx = self._discs_near(p, q, R)
                if idx.size:
                    d = float(self._disc_segment_distance(idx, p, q).min())
                    n_found += idx.size
            if tree is not None:
                line = line or (LineString([p, q]) if np.any(p != q) else Point(p))
                idx = tree.query(line, predicate="dwithin", distance=R)
                if idx.size:
                    d = min(d, float(shapely.distance(line, np.asarray(self._shapes, dtype=object)[np.sort(idx)]).min()))
                    n_found += idx.size
            # an obstacle not found lies more than R - rmax from the segment (a disc's centre is outside the
            # box grown by R, a piece is farther than R)
            if d <= (R - rmax) * (1.0 - 1e-9) or n_found == n_d + n_p:
                return max(d, 0.0)
            if upto is not None and R - rmax >= upto:
                return max(d, R - rmax)
            R = 4.0 * R


def point_segment_distance(pts: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance from points (N, 2) to the segment p-q."""
    pts = np.atleast_2d(pts)
    d = q - p
    dd = float(d @ d)
    t = np.zeros(len(pts)) if dd == 0 else np.clip((pts - p) @ d / dd, 0.0, 1.0)
    return np.hypot(*(pts - (p + t[:, None] * d)).T)


@dataclass(frozen=True)
class FreeSpace:
    """Where the CoM may go: at least ``clearance`` from every obstacle and ``margin`` inside the bounds.

    ``margin`` is the clearance, reduced where the start or the goal lies closer than that to a map edge
    (the map loader only requires them inside the bounds), so that they stay valid.
    """

    obstacles: ObstacleSet
    bounds: tuple[float, float, float, float]
    clearance: float
    margin: float

    @staticmethod
    def from_world(world: World, clearance: float, obstacles: ObstacleSet | None = None) -> FreeSpace:
        obs = obstacles if obstacles is not None else ObstacleSet.from_world(world)
        xmin, ymin, xmax, ymax = world.bounds
        edge = min(
            min(x - xmin, xmax - x, y - ymin, ymax - y) for x, y in (world.start[:2], world.goal[:2])
        )
        return FreeSpace(obs, tuple(map(float, world.bounds)), float(clearance), min(clearance, 0.999 * edge))

    def inner_bounds(self) -> tuple[float, float, float, float]:
        xmin, ymin, xmax, ymax = self.bounds
        m = self.margin
        return (xmin + m, ymin + m, xmax - m, ymax - m)

    def point_valid(self, x: float, y: float) -> bool:
        """Exact test of one point (fast path for sampling planners)."""
        xmin, ymin, xmax, ymax = self.inner_bounds()
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            return False
        c = self.clearance
        discs = self.obstacles.discs
        if len(discs):
            dx = discs[:, 0] - x
            dy = discs[:, 1] - y
            rr = discs[:, 2] + c
            if np.any(dx * dx + dy * dy < rr * rr) or (c == 0 and np.any(dx * dx + dy * dy <= rr * rr)):
                return False
        shapes = self.obstacles.shapes
        if shapes:
            pt = Point(x, y)
            # dwithin is "distance <= c" (cheap with prepared shapes); exactly at the clearance is valid,
            # touching or inside never is (clearance 0)
            for s in shapes:
                if shapely.dwithin(s, pt, c):
                    d = s.distance(pt)
                    if d < c or d == 0.0:
                        return False
        return True

    def segment_valid(self, p: np.ndarray, q: np.ndarray, required: float = 0.0) -> bool:
        """Exact test of the straight segment p-q (both inside the inner bounds, clearance kept); with
        ``required`` above the clearance, the segment must also keep that much from the obstacles and the
        map edges (:func:`segment_clearance`)."""
        xmin, ymin, xmax, ymax = self.inner_bounds()
        for x, y in (p, q):
            if not (xmin - 1e-12 <= x <= xmax + 1e-12 and ymin - 1e-12 <= y <= ymax + 1e-12):
                return False
        d = self.obstacles.distance_segment(p, q, upto=max(self.clearance, required))
        if not (d > 0.0 and d >= self.clearance * (1.0 - 1e-9)):
            return False
        return required <= self.clearance or min(d, _edge_distance(self, p, q)) >= required * (1.0 - 1e-9)

    def segments_valid(self, P: np.ndarray, Q: np.ndarray, required=0.0) -> np.ndarray:
        """:meth:`segment_valid` of each segment P[k]-Q[k] ((K, 2) each; required: a number or (K,)) -> (K,)
        bool, vectorised over the segments when the obstacle set is small (:meth:`near`), else one test at
        a time."""
        P, Q = np.asarray(P, float).reshape(-1, 2), np.asarray(Q, float).reshape(-1, 2)
        req = np.broadcast_to(np.asarray(required, float), (len(P),))
        if len(self.obstacles) > 64:
            return np.array([self.segment_valid(p, q, float(r)) for p, q, r in zip(P, Q, req, strict=True)], dtype=bool)
        xmin, ymin, xmax, ymax = self.inner_bounds()
        X = np.vstack([P, Q])
        inside = ((xmin - 1e-12 <= X[:, 0]) & (X[:, 0] <= xmax + 1e-12) & (ymin - 1e-12 <= X[:, 1])
                  & (X[:, 1] <= ymax + 1e-12))
        d = self.obstacles.distance_segments(P, Q)
        ok = inside[: len(P)] & inside[len(P):] & (d > 0.0) & (d >= self.clearance * (1.0 - 1e-9))
        more = req > self.clearance
        if more.any():
            x0, y0, x1, y1 = self.bounds
            edge = np.maximum(np.minimum.reduce([X[:, 0] - x0, X[:, 1] - y0, x1 - X[:, 0], y1 - X[:, 1]]), 0.0)
            edge = np.minimum(edge[: len(P)], edge[len(P):])
            ok &= ~more | (np.minimum(d, edge) >= req * (1.0 - 1e-9))
        return ok

    def near(self, segments: list[tuple[np.ndarray, np.ndarray]], radius: float, cache: dict | None = None) -> FreeSpace:
        """This free space with only the obstacles within ``radius`` of the segments (:meth:`ObstacleSet.near`):
        the same answers for every segment within ``radius`` - max(clearance, required) of them."""
        obs = self.obstacles.near(segments, radius, cache)
        return self if obs is self.obstacles else replace(self, obstacles=obs)

    def path_valid(self, path: np.ndarray) -> bool:
        return all(self.segment_valid(path[i], path[i + 1]) for i in range(len(path) - 1))


def segment_clearance(free: FreeSpace, p: np.ndarray, q: np.ndarray) -> float:
    """Exact clearance of the segment p-q, m: its distance to the nearest obstacle or map edge. (The
    distance to the edges of the bounds box is concave inside it, so its minimum is at an end point.)"""
    return min(free.obstacles.distance_segment(p, q), _edge_distance(free, p, q))


def _edge_distance(free: FreeSpace, p: np.ndarray, q: np.ndarray) -> float:
    xmin, ymin, xmax, ymax = free.bounds
    return max(min(min(x - xmin, xmax - x, y - ymin, ymax - y) for x, y in (p, q)), 0.0)


def shortcut(path: np.ndarray, free: FreeSpace, passes: int = 3, step: float = 0.05,
             required: np.ndarray | None = None) -> np.ndarray:
    """Shortcut and smooth a valid polyline against the exact geometry; the ends stay put.

    1. Greedy line of sight: from each kept waypoint jump to the farthest later waypoint reachable by
       a valid straight segment.
    2. ``passes`` rounds of: subdivide every segment every ``step`` m (so that line of sight can reach
       points part way along a segment), step 1 again, then a pattern search that slides each interior
       waypoint (steps of ``step`` halved down to 2 mm) while that shortens the path and keeps it valid.
    path: (M, 2) valid polyline -> (M', 2) valid polyline, never longer. required: (M - 1,) clearance
    (m) each input segment keeps and its replacement must keep too (a segment that replaces pieces
    i..j must keep min(required[i:j])); None: ``free.clearance`` everywhere.
    """
    path = np.asarray(path, dtype=float)
    req = np.full(max(len(path) - 1, 0), free.clearance) if required is None else np.asarray(required, float)
    path, req = _dedupe(path, req)
    path, req = _line_of_sight(path, req, free)
    for _ in range(max(passes, 0)):
        if len(path) <= 2:
            break
        before = path_length(path)
        path, req = _line_of_sight(*subdivide(path, step, req), free)
        path, req = _line_of_sight(_pull(path, req, free, step), req, free)
        if path_length(path) > before - 1e-6:
            break
    return path


def _line_of_sight(path: np.ndarray, req: np.ndarray, free: FreeSpace) -> tuple[np.ndarray, np.ndarray]:
    n = len(path)
    if n <= 2:
        return path, req
    out = [path[0]]
    out_req = []
    i = 0
    while i < n - 1:
        # farthest visible later waypoint: scan down in strides, then refine upwards from the first hit
        j = n - 1
        stride = max(1, (j - i) // 16)
        while j > i + 1 and not free.segment_valid(path[i], path[j], float(req[i:j].min())):
            j = max(i + 1, j - stride)
        while (j + 1 < n and j + 1 < (n if j == n - 1 else j + stride)
               and free.segment_valid(path[i], path[j + 1], float(req[i : j + 1].min()))):
            j += 1
        out.append(path[j])
        out_req.append(float(req[i:j].min()))
        i = j
    return _dedupe(np.asarray(out), np.asarray(out_req))


def subdivide(path: np.ndarray, step: float, req: np.ndarray | None = None):
    """The polyline ``path`` (M, 2) with points inserted so that no piece is longer than ``step``. With
    ``req`` (M - 1,) per-segment values, returns (path, req) with each piece's value repeated."""
    out = [path[:1]]
    counts = []
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
        counts.append(n)
    if req is None:
        return np.vstack(out)
    return np.vstack(out), np.repeat(np.asarray(req, float), counts)


_DIRS = np.array([[np.cos(a), np.sin(a)] for a in np.arange(8) * np.pi / 4])


def _pull(path: np.ndarray, req: np.ndarray, free: FreeSpace, delta: float = 0.05, delta_min: float = 2e-3) -> np.ndarray:
    """Pattern search on the interior waypoints: move one by +-delta in 8 directions whenever that
    shortens |a - w| + |w - b| and keeps both segments valid (and their required clearance); halve delta
    when no move helps. It slides waypoints along obstacle boundaries (where moving straight to the chord
    is blocked)."""
    path = path.copy()
    cache: dict = {}  # obstacles near each segment tried (most segments stay put from one sweep to the next)
    while delta >= delta_min and len(path) > 2:
        moved = False
        for i in range(1, len(path) - 1):
            a, w, b = path[i - 1], path[i], path[i + 1]
            best = float(np.hypot(*(a - w)) + np.hypot(*(w - b)))
            # every segment tried below lies within delta of a-w or w-b: only the obstacles near those matter
            loc = free.near([(a, w), (w, b)], delta + max(free.clearance, float(req[i - 1]), float(req[i])) + 1e-6,
                            cache)
            dirs = [_DIRS]
            for t in (a, b, 0.5 * (a + b)):  # towards either neighbour (along a tangent) or the chord
                v = t - w
                nv = float(np.hypot(*v))
                if nv > 1e-12:
                    dirs.append((v / nv)[None])
            cands = w + delta * np.vstack(dirs)
            lens = np.hypot(*(cands - a).T) + np.hypot(*(cands - b).T)
            order = np.argsort(lens)
            order = order[lens[order] < best - 1e-12]  # the shorter moves, shortest first
            if order.size:
                c = cands[order]
                K = len(c)
                both = loc.segments_valid(np.vstack([np.broadcast_to(a, c.shape), c]),
                                          np.vstack([c, np.broadcast_to(b, c.shape)]),
                                          np.repeat([float(req[i - 1]), float(req[i])], K))
                first = np.flatnonzero(both[:K] & both[K:])
                if first.size:
                    path[i] = c[first[0]]
                    moved = True
        if not moved:
            delta *= 0.5
    return path


def _dedupe(path: np.ndarray, req: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """path (M, 2) without repeated points, and req (M - 1,) (per-segment values) without those of the
    dropped zero-length pieces."""
    if len(path) < 2:
        return path, req
    keep = np.concatenate([[True], np.hypot(*np.diff(path, axis=0).T) > tol])
    if keep.sum() == 1:  # all points equal: one piece from the first to the last
        return np.vstack([path[:1], path[-1:]]), np.asarray(req, float)[:1]
    return path[keep], np.asarray(req, float)[keep[1:]]


def path_length(path: np.ndarray) -> float:
    path = np.asarray(path, dtype=float)
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
