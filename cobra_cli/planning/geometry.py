"""Exact obstacle geometry shared by the planners and the safety corridor.

Obstacles are kept as convex pieces: polygon and box obstacles as convex polygons (a non-convex polygon
is split into constrained Delaunay triangles), circle obstacles as exact discs (centre, radius). Every
collision test here is exact (distances to polygons by shapely/GEOS, to discs analytically); the map
bounds act as walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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

    def distance_segment(self, p: np.ndarray, q: np.ndarray) -> float:
        """Exact distance from the segment p-q to the nearest obstacle, m."""
        p = np.asarray(p, dtype=float)
        q = np.asarray(q, dtype=float)
        d = math.inf
        if len(self.discs):
            v = q - p
            vv = float(v @ v)
            C = self.discs[:, :2] - p
            t = np.minimum(np.maximum(C @ v / vv, 0.0), 1.0) if vv > 0 else np.zeros(len(C))
            E = C - t[:, None] * v
            d = min(d, float((np.sqrt(np.einsum("ij,ij->i", E, E)) - self.discs[:, 2]).min()))
        if self.polys:
            line = LineString([p, q]) if np.any(p != q) else Point(p)
            d = min(d, float(shapely.distance(line, np.asarray(self._shapes, dtype=object)).min()))
        return max(d, 0.0)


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
        d = self.obstacles.distance_segment(p, q)
        if not (d > 0.0 and d >= self.clearance * (1.0 - 1e-9)):
            return False
        return required <= self.clearance or min(d, _edge_distance(self, p, q)) >= required * (1.0 - 1e-9)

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
    while delta >= delta_min and len(path) > 2:
        moved = False
        for i in range(1, len(path) - 1):
            a, w, b = path[i - 1], path[i], path[i + 1]
            best = float(np.hypot(*(a - w)) + np.hypot(*(w - b)))
            dirs = [_DIRS]
            for t in (a, b, 0.5 * (a + b)):  # towards either neighbour (along a tangent) or the chord
                v = t - w
                nv = float(np.hypot(*v))
                if nv > 1e-12:
                    dirs.append((v / nv)[None])
            cands = w + delta * np.vstack(dirs)
            lens = np.hypot(*(cands - a).T) + np.hypot(*(cands - b).T)
            for k in np.argsort(lens):
                if lens[k] >= best - 1e-12:
                    break
                if free.segment_valid(a, cands[k], float(req[i - 1])) and free.segment_valid(cands[k], b, float(req[i])):
                    path[i] = cands[k]
                    moved = True
                    break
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
