"""Admissible cost-to-go (time) for the lattice search, as Nav2's Smac planners combine them:

    h(p) = max(obstacle-aware 2-D distance from p to the goal region, obstacle-free distance) / v_max

v_max is the fastest translation speed of any cycle primitive (the table's ``max_speed``). The goal region
is the disc of the goal tolerance, so both distances are to that disc. The obstacle-aware distance is a
multi-source Dijkstra (scipy.sparse.csgraph) on an 8-connected grid from the free cells in the goal disc.
A cell is free when its centre keeps ``com_clearance`` from the obstacles and the map edges: every
footprint of the table contains a disc of radius d0 about its start CoM (:func:`com_clearance`), so no
valid pose has its CoM closer than d0 + margin to an obstacle. Admissible: the grid distance is divided
by 1.0824 (an 8-connected path is at most that much longer than the straight segment it stands for) and
lowered by one cell (the pose is not at its cell's centre), and the clearance by a half cell diagonal.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from cobra_cli.world.model import World

_OCTILE = 1.0824  # max ratio of the octile distance to the Euclidean distance (22.5 degree direction)
_OFFS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def com_clearance(footprints) -> float:
    """Largest d0 such that every footprint (start frame, CoM at the origin) contains the disc B(0, d0);
    0 if some footprint does not contain its start CoM."""
    origin = shapely.Point(0.0, 0.0)
    d = [fp.exterior.distance(origin) if fp.contains(origin) else 0.0 for fp in footprints]
    return float(min(d)) if d else 0.0


class CostToGo:
    """The heuristic of the module docstring for one map and goal."""

    def __init__(self, world: World, goal_xy, tolerance: float, v_max: float, resolution: float,
                 com_clearance: float = 0.0, weight: float = 1.0):
        self.goal = np.asarray(goal_xy, float)
        self.tol, self.v, self.res, self.w = float(tolerance), float(v_max), float(resolution), float(weight)
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0 = x0, y0
        H, W = max(1, int(np.ceil((x1 - x0) / self.res))), max(1, int(np.ceil((y1 - y0) / self.res)))
        xs, ys = x0 + (np.arange(H) + 0.5) * self.res, y0 + (np.arange(W) + 0.5) * self.res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        need = max(0.0, com_clearance - 0.5 * np.sqrt(2) * self.res)
        edge = np.minimum(np.minimum(X - x0, x1 - X), np.minimum(Y - y0, y1 - Y))
        free = edge >= need
        if world.obstacles:
            u = world.obstacle_union
            shapely.prepare(u)
            free &= ~shapely.dwithin(u, shapely.points(X.ravel(), Y.ravel()), need).reshape(X.shape) if need > 0 \
                else ~shapely.contains_xy(u, X, Y)
        self.shape = (H, W)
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
            data.append(np.full(int(ok.sum()), self.res * (np.sqrt(2) if a and b else 1.0)))
        G = csr_array((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(n_free, n_free))
        dg = np.hypot(xs[ai] - self.goal[0], ys[aj] - self.goal[1])
        src = np.flatnonzero(dg <= self.tol + 0.5 * np.sqrt(2) * self.res)
        D = np.full((H, W), np.inf)
        if len(src) and n_free:
            d = dijkstra(G, directed=False, indices=src, min_only=True)
            D[ai, aj] = d
        self.D = D
        self.reachable = bool(np.isfinite(D).any())

    def grid_distance(self, xy: np.ndarray) -> np.ndarray:
        """Admissible obstacle-aware distance (m) from points (M, 2) to the goal disc (inf: no way there)."""
        xy = np.atleast_2d(xy)
        i = np.clip(((xy[:, 0] - self.x0) / self.res).astype(int), 0, self.shape[0] - 1)
        j = np.clip(((xy[:, 1] - self.y0) / self.res).astype(int), 0, self.shape[1] - 1)
        return np.maximum(self.D[i, j] / _OCTILE - self.res, 0.0)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Cost-to-go (s, times the weight) at points (M, 2)."""
        xy = np.atleast_2d(xy)
        e = np.maximum(np.hypot(xy[:, 0] - self.goal[0], xy[:, 1] - self.goal[1]) - self.tol, 0.0)
        return self.w * np.maximum(self.grid_distance(xy), e) / self.v
