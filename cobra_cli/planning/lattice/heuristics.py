"""Admissible cost-to-go (time) for the lattice search, after Nav2's Smac planners:

    h(p) = weight * max(obstacle- and room-aware time from p to the goal region, distance to it / v_max)

v_max is the fastest mean translation speed of any primitive (the table's ``max_speed``); the goal region
is the disc of the goal tolerance. The first term is a multi-source Dijkstra (scipy.sparse.csgraph) on an
8-connected grid from the free cells in the goal disc, each move costing its length over the cell's speed
bound: the fastest primitive that fits the cell's room. A primitive's start CoM keeps at least d_P +
margin from the obstacles (d_P: its distance to the footprint's boundary, :func:`speed_classes`), so
where the room is smaller only slower primitives (forward crawling in a corridor) can start;
and a primitive whose footprint's largest inscribed disc (radius r_P, centre L_P from the start CoM) finds
no room of r_P + margin within L_P of the cell cannot start there (a sidewinding sweep is 0.9 m wide, so
it cannot start deep inside a 0.5 m corridor); a cell where no primitive can start is blocked. (That the moves between
cells of enough room do not cross cells of less room is an approximation: a primitive's CoM path between
its ends is not bounded this way.) Admissible up to the grid: the room is an upper bound (cell centre distance plus a half
diagonal), the grid time is divided by 1.0824 (an 8-connected path is at most that much longer than the
segment it stands for) and lowered by one cell's time (the pose is not at its cell's centre); the
planned poses are primitive boundaries, so mean speeds bound the time between them.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.ndimage import maximum_filter
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from cobra_cli.world.model import World

_OCTILE = 1.0824  # max ratio of the octile distance to the Euclidean distance (22.5 degree direction)
_OFFS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def speed_classes(prims) -> list[tuple[float, float]]:
    """[(d_P, v_P, r_P, L_P)] per moving primitive: d_P the distance from its start CoM to its footprint's
    boundary (its start pose keeps at least d_P + margin from any obstacle; the end CoM of a sidewinding
    cycle lies off the swept links, so only the start bounds the room), v_P its mean speed
    |delta (x, y)| / duration (the planned poses are its boundaries), r_P the radius of the footprint's
    largest inscribed disc and L_P the distance of its centre from the start CoM (somewhere within L_P of
    the start pose the room is at least r_P + margin)."""
    origin = shapely.Point(0.0, 0.0)
    out = []
    for p in prims:
        if p.distance <= 0:
            continue
        d0 = p.footprint.exterior.distance(origin) if p.footprint.contains(origin) else 0.0
        line = shapely.maximum_inscribed_circle(p.footprint, 0.005)  # centre -> a boundary point
        q = np.asarray(line.coords[0])
        out.append((d0, p.distance / p.duration, float(line.length), float(np.hypot(q[0], q[1]))))
    return out


def com_clearance(footprints) -> float:
    """Largest d0 such that every footprint (start frame, CoM at the origin) contains the disc B(0, d0);
    0 if some footprint does not contain its start CoM."""
    origin = shapely.Point(0.0, 0.0)
    d = [fp.exterior.distance(origin) if fp.contains(origin) else 0.0 for fp in footprints]
    return float(min(d)) if d else 0.0


class CostToGo:
    """The heuristic of the module docstring for one map and goal."""

    def __init__(self, world: World, goal_xy, tolerance: float, v_max: float, resolution: float,
                 com_clearance: float = 0.0, weight: float = 1.0, speeds=None, margin: float = 0.0,
                 distance=None):
        self.goal = np.asarray(goal_xy, float)
        self.tol, self.v, self.res, self.w = float(tolerance), float(v_max), float(resolution), float(weight)
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0 = x0, y0
        H, W = max(1, int(np.ceil((x1 - x0) / self.res))), max(1, int(np.ceil((y1 - y0) / self.res)))
        xs, ys = x0 + (np.arange(H) + 0.5) * self.res, y0 + (np.arange(W) + 0.5) * self.res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        need = max(0.0, com_clearance - 0.5 * np.sqrt(2) * self.res)
        edge = np.minimum(np.minimum(X - x0, x1 - X), np.minimum(Y - y0, y1 - Y))
        # an upper bound of each cell centre's distance to the obstacles and edges: a collision.DistanceGrid
        # when given (the checker's), else the exact distance
        if distance is not None:
            dist = distance.upper(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        elif world.obstacles:
            dist = np.minimum(edge, shapely.distance(world.obstacle_union, shapely.points(X.ravel(), Y.ravel()))
                              .reshape(X.shape))
        else:
            dist = edge
        free = dist >= need
        self.shape = (H, W)
        # speed bound per cell: the fastest primitive whose CoM clearance fits the cell's room (an upper
        # bound of the cell's clearance: its centre's distance plus a half diagonal)
        vcell = np.full((H, W), self.v)
        if speeds:
            room = dist
            half = 0.5 * np.sqrt(2) * self.res
            room = room + half - margin
            vcell = np.zeros((H, W))
            near: dict[int, np.ndarray] = {}
            for d, v, r_in, L in speeds:
                # the largest room within L of each cell (a square window holding the disc: an upper bound;
                # L rounded up to 2 cells, so that few windows are needed)
                k = 2 * int(np.ceil((L + half) / (2 * self.res)))
                if k not in near:
                    near[k] = maximum_filter(room, size=2 * k + 1, mode="constant", cval=0.0)
                ok = (room >= d) & (near[k] >= r_in)
                vcell = np.where(ok, np.maximum(vcell, v), vcell)
            vcell = np.minimum(vcell, self.v)
            free &= vcell > 0
        self.vcell = np.maximum(vcell, 1e-9)
        n_free = int(free.sum())
        idmap = np.full((H + 2, W + 2), -1, dtype=np.int64)
        idmap[1:-1, 1:-1][free] = np.arange(n_free)
        ai, aj = np.nonzero(free)
        rows, cols, data = [], [], []
        for a, b in _OFFS:
            nb = idmap[ai + 1 + a, aj + 1 + b]
            ok = nb >= 0
            rows.append(idmap[ai[ok] + 1, aj[ok] + 1])
            cols.append(nb[ok])
            vmax = np.maximum(vcell[ai[ok], aj[ok]], vcell[ai[ok] + a, aj[ok] + b])
            data.append(self.res * (np.sqrt(2) if a and b else 1.0) / vmax)
        G = csr_array((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(n_free, n_free))
        dg = np.hypot(xs[ai] - self.goal[0], ys[aj] - self.goal[1])
        src = np.flatnonzero(dg <= self.tol + 0.5 * np.sqrt(2) * self.res)
        D = np.full((H, W), np.inf)
        if len(src) and n_free:
            d = dijkstra(G, directed=False, indices=src, min_only=True)
            D[ai, aj] = d
        self.D = D
        self.reachable = bool(np.isfinite(D).any())

    def grid_time(self, xy: np.ndarray) -> np.ndarray:
        """Obstacle- and room-aware time (s) from points (M, 2) to the goal disc (inf: no way there)."""
        xy = np.atleast_2d(xy)
        i = ((xy[:, 0] - self.x0) / self.res).astype(np.intp)
        j = ((xy[:, 1] - self.y0) / self.res).astype(np.intp)
        np.clip(i, 0, self.shape[0] - 1, out=i)
        np.clip(j, 0, self.shape[1] - 1, out=j)
        return np.maximum(self.D[i, j] / _OCTILE - self.res / self.vcell[i, j], 0.0)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Cost-to-go (s, times the weight) at points (M, 2)."""
        xy = np.atleast_2d(xy)
        e = np.maximum(np.hypot(xy[:, 0] - self.goal[0], xy[:, 1] - self.goal[1]) - self.tol, 0.0)
        return self.w * np.maximum(self.grid_time(xy), e / self.v)


# ---- body-aware cost-to-go in (x, y, heading) -----------------------------------------------------------

def body_motion_classes(prims) -> dict:
    """What the straight-body model of :class:`BodyCostToGo` needs from the primitive table.

    Per moving cycle or half primitive: its mean axial, lateral and turning rates and the room it needs
    beside the body, w_P: the smaller side of its footprint over the body's middle (|x| <= 0.25 m of the
    start frame, where its own rotation sweeps little; a sidewinding sweep is wide on its leading side,
    its trailing side is the body's undulation). The body: the segment of the crawl (the narrowest cycle)
    footprint's length, less its half width at each end. Returns {"axial": [(w, v)], "lateral": [(w, v)],
    "turn": [(w, omega)], "segment": (x0, x1), "w_min": smallest w}."""
    axial, lateral, turn = [], [], []
    narrow = None
    for p in prims:
        if p.kind not in ("cycle", "half") or p.from_gait != p.gait:
            continue
        mid = p.footprint.intersection(shapely.box(-0.25, -5.0, 0.25, 5.0))
        if mid.is_empty:
            continue
        w = float(min(-mid.bounds[1], mid.bounds[3]))
        dx, dy, dpsi = (float(v) for v in p.delta)
        if abs(dx) >= abs(dy):
            axial.append((w, abs(dx) / p.duration))
        else:
            lateral.append((w, abs(dy) / p.duration))
        turn.append((w, abs(dpsi) / p.duration))
        b = p.footprint.bounds
        if p.kind == "cycle" and (narrow is None or b[3] - b[1] < narrow[3] - narrow[1]):
            narrow = b
    half_w = 0.5 * (narrow[3] - narrow[1])
    ws = [w for w, _ in axial + lateral]
    return {"axial": axial, "lateral": lateral, "turn": turn, "segment": (narrow[0] + half_w, narrow[2] - half_w),
            "w_min": float(min(ws))}


class BodyCostToGo:
    """Time to the goal of a straight body (the crawl's segment) that moves along its axis at the
    fastest axial rate, sideways at the fastest lateral rate and turns at the fastest turning rate whose
    room w_P (:func:`body_motion_classes`) the body's clearance allows: a Dijkstra from the goal disc
    over a grid of (x, y, heading mod pi) (the body is treated as symmetric: the crawl goes both ways at
    nearly the same speed). Clearance of a node: the distance from the segment, placed at the cell centre
    and the bin's heading, to the obstacles and edges (the collision grid's upper bound, sampled along the
    segment), plus ``slack`` for poses off the cell centre. Moves: to a cell within two cells whose
    direction lies within one bin of the body's axis (axial) or of its normal (lateral), and one heading
    bin in place; a move needs the room at both of its ends. Where a gap or a corridor admits only the
    crawl, the field charges the crawl's time, so the search commits to crawling instead of exhausting
    the sidewinding and turning space first. Not admissible in general (the body of a gait is not
    straight, nor its clearance that of the cell centre, and the motions mix in one primitive): the
    search adds its excess over the 2-D field, times a weight of its own, to the weighted 2-D field
    (search.py); poses this field cannot place (no room at the centre for any motion) get the 2-D field
    alone."""

    def __init__(self, world: World, goal_xy, tolerance: float, classes: dict, distance, margin: float,
                 resolution: float, headings: int, slack: float):
        self.res, self.nh = float(resolution), int(headings)
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0 = x0, y0
        H, W = max(1, int(np.ceil((x1 - x0) / self.res))), max(1, int(np.ceil((y1 - y0) / self.res)))
        xs, ys = x0 + (np.arange(H) + 0.5) * self.res, y0 + (np.arange(W) + 0.5) * self.res
        th = (np.arange(self.nh) + 0.5) * np.pi / self.nh
        s0, s1 = classes["segment"]
        s = np.linspace(s0, s1, max(2, int(np.ceil((s1 - s0) / (0.5 * self.res))) + 1))
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        # the distance to the obstacles and edges on a grid of half the cell (cell centres at its odd
        # indices), padded with zeros (outside the bounds) by the segment's reach; a sample along the segment
        # reads the nearest point of it (within a quarter cell diagonal of the sample)
        f = 0.5 * self.res
        pad = int(np.ceil(max(abs(s0), abs(s1)) / f)) + 1
        fx, fy = x0 + np.arange(2 * H + 1) * f, y0 + np.arange(2 * W + 1) * f
        FX, FY = np.meshgrid(fx, fy, indexing="ij")
        edge = np.minimum(np.minimum(FX - x0, x1 - FX), np.minimum(FY - y0, y1 - FY))
        F = np.minimum(distance.upper(np.column_stack([FX.ravel(), FY.ravel()])).reshape(FX.shape), edge)
        F = np.pad(F, pad, constant_values=0.0)
        clear = np.full((H, W, self.nh), np.inf)
        for k, t in enumerate(th):
            for sv in s:
                di, dj = int(round(sv * np.cos(t) / f)), int(round(sv * np.sin(t) / f))
                i0, j0 = pad + 1 + di, pad + 1 + dj
                np.minimum(clear[..., k], F[i0 : i0 + 2 * H : 2, j0 : j0 + 2 * W : 2], out=clear[..., k])
        room = clear + slack - margin
        self.shape = (H, W, self.nh)
        N = H * W * self.nh
        ids = np.arange(N).reshape(H, W, self.nh)

        def rate(pairs):
            v = np.zeros_like(room)
            for w, r in pairs:
                if r > 0:
                    v = np.where(room >= w, np.maximum(v, r), v)
            return v

        v_ax, v_lat, w_rot = rate(classes["axial"]), rate(classes["lateral"]), rate(classes["turn"])
        offs = [(a, b) for a in range(-2, 3) for b in range(-2, 3) if (a, b) != (0, 0)]
        ang = np.array([np.arctan2(b, a) % np.pi for a, b in offs])
        rows, cols, data = [], [], []
        for k, t in enumerate(th):
            for v, base in ((v_ax, t), (v_lat, (t + 0.5 * np.pi) % np.pi)):
                dev = np.abs((ang - base + 0.5 * np.pi) % np.pi - 0.5 * np.pi)
                for (a, b), dv in zip(offs, dev, strict=True):
                    if dv > np.pi / self.nh + 1e-9:
                        continue
                    i0, i1 = max(0, -a), min(H, H - a)
                    j0, j1 = max(0, -b), min(W, W - b)
                    vv = np.minimum(v[i0:i1, j0:j1, k], v[i0 + a:i1 + a, j0 + b:j1 + b, k])
                    ok = vv > 0
                    rows.append(ids[i0:i1, j0:j1, k][ok])
                    cols.append(ids[i0 + a:i1 + a, j0 + b:j1 + b, k][ok])
                    data.append(self.res * np.hypot(a, b) / vv[ok])
            k2 = (k + 1) % self.nh
            om = np.minimum(w_rot[..., k], w_rot[..., k2])
            ok = om > 0
            rows.append(ids[..., k][ok])
            cols.append(ids[..., k2][ok])
            data.append((np.pi / self.nh) / om[ok])
        G = csr_array((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N))
        goal = np.asarray(goal_xy, float)
        dg = np.hypot(X - goal[0], Y - goal[1])
        src = ids[dg <= tolerance + 0.5 * np.sqrt(2) * self.res].ravel()
        D = np.full(N, np.inf)
        if len(src):
            D = dijkstra(G, directed=False, indices=src, min_only=True)
        self.D = D.reshape(H, W, self.nh)

    def __call__(self, P: np.ndarray) -> np.ndarray:
        """Time (s) from poses (M, 3) to the goal disc; inf where the field has no way (see the class)."""
        P = np.atleast_2d(P)
        i = np.clip(((P[:, 0] - self.x0) / self.res).astype(np.intp), 0, self.shape[0] - 1)
        j = np.clip(((P[:, 1] - self.y0) / self.res).astype(np.intp), 0, self.shape[1] - 1)
        k = (np.floor((P[:, 2] % np.pi) / (np.pi / self.nh)).astype(np.intp)) % self.nh
        return self.D[i, j, k]
