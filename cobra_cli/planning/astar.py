"""Grid A* for the nominal CoM path (the paper: "a high-level planner generates a nominal CoM trajectory
via A*").

Occupancy grid: a cell is blocked when its centre is within clearance + half a cell diagonal of an
obstacle (exact distances) or outside the bounds shrunk by the clearance; so the straight move between
two free neighbouring centres keeps the clearance at the exact geometry. 8-connected moves cost 1 and
sqrt(2) cells; heuristic: octile distance to the goal.

The search is compiled: A* with a consistent heuristic h is Dijkstra on the reduced edge costs
w'(u, v) = w(u, v) - h(u) + h(v) >= 0, run by ``scipy.sparse.csgraph.dijkstra`` with ``limit`` so that
only the nodes with f = g + h <= limit + h(start) are expanded (the A* set). The limit is not known in
advance: it comes from an upper bound (``search``) or grows geometrically until the goal is reached.

Two modes (``astar_coarse_factor`` in configs/planning.yaml):
- 0: exact A* on the full grid (optimal 8-connected path).
- k >= 2: two-level A*: A* on a k-times coarser grid (a coarse cell is free if any of its cells is), then
  exact A* on the full-resolution cells within ``astar_band_cells`` coarse cells of the coarse path; the
  result is optimal within that band, and the full-grid search is the fallback when the band has no
  path. It is much faster on large open grids.

The grid path is finally shortcut against the exact inflated geometry (:func:`geometry.shortcut`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy import ndimage
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.geometry import FreeSpace, segment_clearance, shortcut

log = logging.getLogger("cobra.planning")

_S2 = float(np.sqrt(2.0))
_OFFS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


@dataclass(frozen=True)
class Grid:
    """Occupancy grid. occ: (H, W) bool, True = blocked; cell (i, j) has centre
    (x0 + (i + 0.5) res, y0 + (j + 0.5) res) (i along x)."""

    occ: np.ndarray
    x0: float
    y0: float
    res: float

    def center(self, ij: np.ndarray) -> np.ndarray:
        ij = np.asarray(ij, dtype=float)
        return np.column_stack([self.x0 + (ij[..., 0] + 0.5) * self.res, self.y0 + (ij[..., 1] + 0.5) * self.res])


def _grid_shape(bounds, res: float) -> tuple[int, int]:
    """Cells (H along x, W along y) of the grid over bounds (xmin, ymin, xmax, ymax) at cell size res (m)."""
    xmin, ymin, xmax, ymax = bounds
    return max(1, math.ceil((xmax - xmin) / res - 1e-9)), max(1, math.ceil((ymax - ymin) / res - 1e-9))


def occupancy_grid(free: FreeSpace, res: float, max_cells: int = 4_000_000) -> Grid:
    """Rasterise the free space at resolution res (m); where that would give more than max_cells cells,
    at the finest whole-millimetre cell size that does not (a warning says so), as long as it stays finer
    than the clearance (else InvalidInput)."""
    xmin, ymin, xmax, ymax = free.bounds
    H, W = _grid_shape(free.bounds, res)
    if max_cells < H * W:
        # a large map: the finest whole-millimetre cell size that fits (the path is shortcut against the
        # exact geometry afterwards, so the grid only has to find the way)
        coarse = math.ceil(res * math.sqrt(H * W / max_cells) * 1000.0) / 1000.0
        while math.prod(_grid_shape(free.bounds, coarse)) > max_cells:
            coarse += 0.001
        if coarse > free.clearance:
            raise InvalidInput(
                f"planning: the map needs a grid cell of {coarse:g} m to stay within max_grid_cells {max_cells}, "
                f"coarser than clearance_m {free.clearance:g} m: raise max_grid_cells (--config)"
            )
        log.warning("A* grid: %g m cells would be %dx%d, more than max_grid_cells %d; using %g m cells",
                    res, H, W, max_cells, coarse)
        res = coarse
        H, W = _grid_shape(free.bounds, res)
    xs = xmin + (np.arange(H) + 0.5) * res
    ys = ymin + (np.arange(W) + 0.5) * res
    ixmin, iymin, ixmax, iymax = free.inner_bounds()
    occ = (xs[:, None] < ixmin) | (xs[:, None] > ixmax) | (ys[None, :] < iymin) | (ys[None, :] > iymax)
    thr = free.clearance + 0.5 * _S2 * res
    _stamp_discs(occ, xs, ys, free.obstacles.discs, thr)
    for V, shape in zip(free.obstacles.polys, free.obstacles.shapes, strict=True):
        lo, hi = V.min(axis=0) - thr, V.max(axis=0) + thr
        i0, i1 = _window(xs, lo[0], hi[0])
        j0, j1 = _window(ys, lo[1], hi[1])
        if i0 < i1 and j0 < j1:
            X, Y = np.meshgrid(xs[i0:i1], ys[j0:j1], indexing="ij")
            occ[i0:i1, j0:j1] |= shapely.dwithin(shape, shapely.points(X.ravel(), Y.ravel()), thr).reshape(X.shape)
    return Grid(occ, float(xmin), float(ymin), float(res))


def _stamp_discs(occ: np.ndarray, xs: np.ndarray, ys: np.ndarray, discs: np.ndarray, thr: float,
                 chunk_cells: int = 2_000_000) -> None:
    """Block the cells (centres xs (H,) x ys (W,)) within r + thr of each disc (D, 3) in ``occ``: each disc's
    window of cells, all discs at once (in chunks of about ``chunk_cells`` window cells)."""
    if not len(discs):
        return
    cx, cy, r = discs[:, 0], discs[:, 1], discs[:, 2]
    i0, i1 = np.searchsorted(xs, cx - r - thr, "left"), np.searchsorted(xs, cx + r + thr, "right")
    j0, j1 = np.searchsorted(ys, cy - r - thr, "left"), np.searchsorted(ys, cy + r + thr, "right")
    ni, nj = i1 - i0, j1 - j0
    todo = np.flatnonzero((ni > 0) & (nj > 0))
    # discs of similar window size together, so that the padded windows stay small
    todo = todo[np.argsort(np.maximum(ni, nj)[todo], kind="stable")]
    k = 0
    while k < len(todo):
        KI, KJ = int(ni[todo[k]]), int(nj[todo[k]])
        m = k + 1
        while m < len(todo) and (m - k + 1) * max(KI, int(ni[todo[m]])) * max(KJ, int(nj[todo[m]])) <= chunk_cells:
            KI, KJ = max(KI, int(ni[todo[m]])), max(KJ, int(nj[todo[m]]))
            m += 1
        d = todo[k:m]
        di, dj = np.arange(KI)[None, :, None], np.arange(KJ)[None, None, :]
        I = np.minimum(i0[d][:, None, None] + di, len(xs) - 1)
        J = np.minimum(j0[d][:, None, None] + dj, len(ys) - 1)
        dx = xs[I] - cx[d][:, None, None]
        dy = ys[J] - cy[d][:, None, None]
        hit = ((di < ni[d][:, None, None]) & (dj < nj[d][:, None, None])
               & (dx * dx + dy * dy <= ((r[d] + thr) ** 2)[:, None, None]))
        I, J = np.broadcast_arrays(I, J)
        occ[I[hit], J[hit]] = True
        k = m


def _window(xs: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    return int(np.searchsorted(xs, lo, "left")), int(np.searchsorted(xs, hi, "right"))


def _grid_graph(occ: np.ndarray, goal: tuple[int, int], cost: np.ndarray | None = None) -> tuple[csr_array, np.ndarray, np.ndarray]:
    """8-connected graph of the free cells with reduced costs w - h(u) + h(v) (h: octile to goal).

    cost: (H, W) cell cost factors >= 1 (None: 1): a move costs its length times the mean factor of its
    two cells, so the octile heuristic stays consistent.

    Nodes are the free cells only, numbered in row-major order; row u has 8 slots (one per move), moves
    off the grid or into blocked cells cost inf. Returns (graph, node id map (H, W) with -1 for blocked
    cells, cell indices (n, 2) of the nodes)."""
    H, W = occ.shape
    free = ~occ
    ai, aj = np.nonzero(free)
    n = len(ai)
    idmap = np.full((H + 2, W + 2), -1, dtype=np.int32)
    idmap[1:-1, 1:-1][free] = np.arange(n, dtype=np.int32)
    dr = np.abs(ai - goal[0]).astype(float)
    dc = np.abs(aj - goal[1]).astype(float)
    h = np.maximum(dr, dc) + (_S2 - 1.0) * np.minimum(dr, dc)
    dat = np.empty((n, 8))
    idx = np.empty((n, 8), dtype=np.int32)
    self_id = np.arange(n, dtype=np.int32)
    c = None if cost is None else np.asarray(cost, float)[ai, aj]
    for k, (a, b) in enumerate(_OFFS):
        w = _S2 if (a and b) else 1.0
        nb = idmap[ai + 1 + a, aj + 1 + b]
        ok = nb >= 0
        nbc = np.where(ok, nb, self_id)
        idx[:, k] = nbc
        if c is not None:
            w = w * 0.5 * (c + c[nbc])
        dat[:, k] = np.where(ok, np.maximum(w - h + h[nbc], 0.0), np.inf)  # consistent: >= 0 up to rounding
    ptr = np.arange(0, 8 * n + 1, 8, dtype=np.int32)
    G = csr_array((dat.reshape(-1), idx.reshape(-1), ptr), shape=(n, n))
    return G, idmap[1:-1, 1:-1], np.column_stack([ai, aj])


def _reduced_search(G: csr_array, si: int, gi: int, h_start: float, upper: float | None) -> np.ndarray | None:
    """Dijkstra on reduced costs with a growing limit; returns the predecessor array, or None (no path)."""
    lim = max(upper - h_start, 1.0) if upper is not None else 0.05 * h_start + 4.0
    while True:
        D, P = dijkstra(G, indices=si, return_predecessors=True, limit=lim)
        if np.isfinite(D[gi]):
            return P
        if np.isinf(lim):
            return None
        if lim > 4 * G.shape[0]:  # no path is that long: search everything once, then give up
            lim = np.inf
        else:
            lim *= 2.0


def _walk(P: np.ndarray, si: int, gi: int) -> list[int]:
    out = [gi]
    while out[-1] != si:
        out.append(int(P[out[-1]]))
    return out[::-1]


def grid_astar(occ: np.ndarray, start: tuple[int, int], goal: tuple[int, int], upper: float | None = None,
               cost: np.ndarray | None = None) -> np.ndarray | None:
    """Exact 8-connected A* on the whole grid: (L, 2) cell indices from start to goal, or None.
    cost: (H, W) cell cost factors >= 1 (see :func:`_grid_graph`); upper: a bound on the path cost."""
    H, W = occ.shape
    if occ[start] or occ[goal]:
        return None
    if start == goal:
        return np.array([start])
    G, idmap, cells = _grid_graph(occ, goal, cost)
    si, gi = int(idmap[start]), int(idmap[goal])
    dr, dc = abs(start[0] - goal[0]), abs(start[1] - goal[1])
    h_s = max(dr, dc) + (_S2 - 1.0) * min(dr, dc)
    P = _reduced_search(G, si, gi, h_s, upper)
    if P is None:
        return None
    return cells[np.asarray(_walk(P, si, gi))]


def band_astar(occ: np.ndarray, start: tuple[int, int], goal: tuple[int, int], factor: int, band: int,
               cost: np.ndarray | None = None) -> np.ndarray | None:
    """Two-level A*: coarse A* (factor x coarser, optimistic: a coarse cell is free if any of its cells
    is, and costs the least factor of its free cells), then A* within a band around it."""
    H, W = occ.shape
    if occ[start] or occ[goal]:
        return None
    Hc, Wc = -(-H // factor), -(-W // factor)
    pad = np.ones((Hc * factor, Wc * factor), dtype=bool)
    pad[:H, :W] = occ
    coarse = pad.reshape(Hc, factor, Wc, factor).all(axis=(1, 3))  # blocked only if all cells are
    ccost = None
    if cost is not None:
        cpad = np.full(pad.shape, np.inf)
        cpad[:H, :W] = np.where(occ, np.inf, cost)
        ccost = np.where(coarse, 1.0, cpad.reshape(Hc, factor, Wc, factor).min(axis=(1, 3)))
    cs, cg = (start[0] // factor, start[1] // factor), (goal[0] // factor, goal[1] // factor)
    cpath = grid_astar(coarse, cs, cg, cost=ccost)
    if cpath is None:
        return grid_astar(occ, start, goal, cost=cost)
    mask_c = np.zeros((Hc, Wc), dtype=bool)
    mask_c[cpath[:, 0], cpath[:, 1]] = True
    mask_c = ndimage.binary_dilation(mask_c, np.ones((3, 3), bool), iterations=max(band, 1))
    mask = np.repeat(np.repeat(mask_c, factor, axis=0), factor, axis=1)[:H, :W]
    sub = occ | ~mask
    # crop to the band's bounding box: the graph is built on that window only
    ii, jj = np.nonzero(mask)
    i0, i1, j0, j1 = ii.min(), ii.max() + 1, jj.min(), jj.max() + 1
    # the coarse path's length in fine cells estimates the optimum: A* limit just above it (grown if short)
    steps = np.hypot(*np.diff(cpath, axis=0).T)
    if ccost is not None:
        cc = ccost[cpath[:, 0], cpath[:, 1]]
        steps = steps * 0.5 * (cc[:-1] + cc[1:])
    estimate = float(steps.sum()) * factor
    upper = 1.03 * estimate + 2 * factor
    path = grid_astar(sub[i0:i1, j0:j1], (start[0] - i0, start[1] - j0), (goal[0] - i0, goal[1] - j0), upper,
                      None if cost is None else cost[i0:i1, j0:j1])
    if path is None:
        return grid_astar(occ, start, goal, cost=cost)
    return path + np.array([i0, j0])


def _attach(grid: Grid, free: FreeSpace, p: np.ndarray, radius_cells: int) -> tuple[int, int] | None:
    """Nearest free cell whose centre is reachable from point p by a valid straight segment."""
    i = int(math.floor((p[0] - grid.x0) / grid.res))
    j = int(math.floor((p[1] - grid.y0) / grid.res))
    H, W = grid.occ.shape
    r = radius_cells
    ii, jj = np.meshgrid(np.arange(i - r, i + r + 1), np.arange(j - r, j + r + 1), indexing="ij")
    ok = (ii >= 0) & (ii < H) & (jj >= 0) & (jj < W)
    ii, jj = ii[ok], jj[ok]
    ok = ~grid.occ[ii, jj]
    ii, jj = ii[ok], jj[ok]
    if not len(ii):
        return None
    c = grid.center(np.column_stack([ii, jj]))
    order = np.argsort(np.hypot(*(c - p).T), kind="stable")
    for k in order[:64]:
        if free.segment_valid(p, c[k]):
            return int(ii[k]), int(jj[k])
    return None


def clearance_cost(grid: Grid, free: FreeSpace, preferred: float, weight: float) -> np.ndarray:
    """Cell cost factors (H, W) of the clearance preference: 1 + weight ((preferred - d) / (preferred -
    clearance))^2 where a cell centre's distance d to the obstacles and map edges is below ``preferred``
    (m), else 1. d comes from the Euclidean distance transform of the occupancy grid (blocked cells lie
    within clearance + half a cell diagonal), so it is exact to about a cell."""
    edt = ndimage.distance_transform_edt(~grid.occ)
    d = free.clearance + np.maximum(edt - 0.5, 0.0) * grid.res
    span = max(preferred - free.clearance, 1e-9)
    short = np.clip((preferred - d) / span, 0.0, 1.0)
    return 1.0 + weight * short * short


def _segment_requirements(free: FreeSpace, path: np.ndarray, preferred: float) -> np.ndarray:
    """(M - 1,) clearance each piece of ``path`` keeps, capped at ``preferred``: what its shortcut keeps."""
    return np.array([min(preferred, segment_clearance(free, a, b)) for a, b in zip(path[:-1], path[1:], strict=True)])


def plan_astar(
    free: FreeSpace,
    start: np.ndarray,
    goal: np.ndarray,
    res: float,
    coarse_factor: int = 0,
    band_cells: int = 2,
    shortcut_passes: int = 3,
    max_cells: int = 4_000_000,
    grid: Grid | None = None,
    preferred_clearance: float = 0.0,
    clearance_weight: float = 0.0,
) -> np.ndarray | None:
    """Nominal CoM path (M, 2) from start to goal (exact end points), or None when there is none.

    With ``preferred_clearance`` > free.clearance and ``clearance_weight`` > 0, the search weighs each
    move by :func:`clearance_cost` (it trades length for distance from the obstacles, as a costmap's
    inflation layer does), and the shortcut keeps, along every piece of the grid path, the clearance that
    piece had (up to ``preferred_clearance``), so that smoothing does not pull the path back against the
    obstacles."""
    start = np.asarray(start, dtype=float)[:2]
    goal = np.asarray(goal, dtype=float)[:2]
    if not (free.point_valid(*start) and free.point_valid(*goal)):
        return None
    prefer = preferred_clearance > free.clearance and clearance_weight > 0
    if free.segment_valid(start, goal):
        if not prefer:
            return np.array([start, goal])
        # the straight line when it keeps the preferred clearance (or all that its end points allow)
        ends = min(segment_clearance(free, start, start), segment_clearance(free, goal, goal))
        if segment_clearance(free, start, goal) >= min(preferred_clearance, ends) * (1.0 - 1e-9):
            return np.array([start, goal])
    grid = grid if grid is not None else occupancy_grid(free, res, max_cells)
    reach = max(3, int(math.ceil(2 * (free.clearance + res) / res)))
    s = _attach(grid, free, start, reach)
    g = _attach(grid, free, goal, reach)
    if s is None or g is None:
        return None
    cost = clearance_cost(grid, free, preferred_clearance, clearance_weight) if prefer else None
    if coarse_factor >= 2:
        cells = band_astar(grid.occ, s, g, coarse_factor, band_cells, cost)
    else:
        cells = grid_astar(grid.occ, s, g, cost=cost)
    if cells is None:
        return None
    path = np.vstack([start, grid.center(cells), goal])
    required = _segment_requirements(free, path, preferred_clearance) if prefer else None
    return shortcut(path, free, shortcut_passes, required=required)
