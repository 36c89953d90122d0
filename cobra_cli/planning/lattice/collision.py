"""Footprint collision: a primitive's swept footprint placed at a pose against the exact obstacles and the
map bounds, both inflated by the lattice margin.

Two checkers with one interface, ``free(prims, pose) -> bool array`` for a batch of primitive indices at one
start pose (the successors of one search node):

- :class:`ShapelyChecker` (exact): the obstacles buffered by the margin in a shapely STRtree; the placed
  footprints (their vertex rings rotated and translated with numpy) are queried in bulk with
  ``predicate="intersects"``, and their bounds compared with the shrunk map bounds.
- :class:`HybridChecker` (exact, the default): the distance grid below decides the clear cases (all of a
  footprint's cover discs far from the obstacles: free; a point inside it within the margin: collides)
  and hands only the others to the exact check;
- :class:`SdfChecker` (conservative): a signed distance grid of the obstacles and the map edges
  (scipy's Euclidean distance transform of the rasterised obstacles, lowered by one cell diagonal so it
  never exceeds the true distance), read at cover points of each footprint: points along its boundary
  and a grid of points inside, each with the radius of the part of the footprint it stands for; a
  footprint is free when the distance at every cover point exceeds its radius plus the margin.

benchmarks/bench_lattice.py times both on the bundled maps (configs/lattice.yaml ``collision`` picks one).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from cobra_cli.world.model import World


def _rings(footprints) -> list[np.ndarray]:
    return [np.asarray(fp.exterior.coords, float)[:-1] for fp in footprints]


class ShapelyChecker:
    """Exact check with an STRtree of the inflated obstacles (module docstring)."""

    def __init__(self, world: World, footprints, margin: float):
        self.margin = float(margin)
        geoms = [o.geometry.buffer(self.margin, quad_segs=8) if self.margin > 0 else o.geometry
                 for o in world.obstacles]
        self.obstacles = np.array(geoms, dtype=object)
        for g in geoms:
            shapely.prepare(g)
        self.tree = shapely.STRtree(geoms) if geoms else None
        x0, y0, x1, y1 = world.bounds
        self.inner = (x0 + self.margin, y0 + self.margin, x1 - self.margin, y1 - self.margin)
        self.rings = _rings(footprints)
        self.sizes = np.array([len(r) for r in self.rings])

    def _batch(self, prims):
        cache = self.__dict__.setdefault("_batches", {})
        k = tuple(prims)
        if k not in cache:
            cache[k] = (np.concatenate([self.rings[i] for i in k]),
                        np.repeat(np.arange(len(k)), self.sizes[list(k)]))
        return cache[k]

    def place(self, prims, pose) -> np.ndarray:
        """The footprints of primitives ``prims`` placed at pose (x, y, heading): shapely Polygons."""
        pts, idx = self._batch(prims)
        return shapely.polygons(shapely.linearrings(_place_points(pts, pose), indices=idx))

    def free_subset(self, prims, subset, pose) -> np.ndarray:
        """free() of the primitives prims[j] for j in ``subset``."""
        return self.free([prims[j] for j in subset], pose)

    def free(self, prims, pose) -> np.ndarray:
        polys = self.place(prims, pose)
        b = shapely.bounds(polys)
        x0, y0, x1, y1 = self.inner
        ok = (b[:, 0] >= x0) & (b[:, 1] >= y0) & (b[:, 2] <= x1) & (b[:, 3] <= y1)
        if self.tree is not None and ok.any():
            cand = np.flatnonzero(ok)
            hits = self.tree.query(polys[cand], predicate="intersects")
            ok[cand[np.unique(hits[0])]] = False
        return ok


def cover_points(fp: Polygon, boundary_step: float, interior_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 2) and radii (M,) whose discs cover ``fp``: boundary points every ``boundary_step`` (radius:
    half the step plus the interior cell's half diagonal, so the boundary band is covered) and the grid
    points inside at ``interior_step`` (radius: the half diagonal)."""
    ring = fp.exterior
    n = max(8, int(np.ceil(ring.length / boundary_step)))
    bp = np.asarray([ring.interpolate(t, normalized=True).coords[0] for t in np.linspace(0, 1, n, endpoint=False)])
    half_diag = interior_step / np.sqrt(2)
    x0, y0, x1, y1 = fp.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + interior_step, interior_step), np.arange(y0, y1 + interior_step, interior_step))
    g = np.column_stack([gx.ravel(), gy.ravel()])
    g = g[shapely.contains_xy(fp, g[:, 0], g[:, 1])]
    pts = np.vstack([bp, g])
    rad = np.concatenate([np.full(len(bp), 0.5 * ring.length / n + half_diag), np.full(len(g), half_diag)])
    return pts, rad


class DistanceGrid:
    """Distance to the obstacles and the map edges on a grid, as two bounds valid at any point (read at the
    nearest grid node): :meth:`lower` never exceeds the true distance, :meth:`upper` is never below it.

    The distance transform (scipy) gives each node its distance to the nearest occupied node (a node inside
    an obstacle or outside the bounds, plus the nodes nearest to the obstacle boundaries sampled every half
    cell, so thin parts count): an upper bound at the node; the true distance is at most 0.96 cell below it
    (boundary sampling and rounding), and reading at the nearest node adds a half diagonal either way."""

    def __init__(self, world: World, resolution: float):
        from scipy.ndimage import distance_transform_edt

        self.res = float(resolution)
        x0, y0, x1, y1 = world.bounds
        pad = 2 * self.res
        self.origin = np.array([x0 - pad, y0 - pad])
        nx = int(np.ceil((x1 - x0 + 2 * pad) / self.res)) + 1
        ny = int(np.ceil((y1 - y0 + 2 * pad) / self.res)) + 1
        xs, ys = self.origin[0] + self.res * np.arange(nx), self.origin[1] + self.res * np.arange(ny)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        occ = (x0 >= X) | (x1 <= X) | (y0 >= Y) | (y1 <= Y)
        for o in world.obstacles:
            bx0, by0, bx1, by1 = o.geometry.bounds
            i0, i1 = np.searchsorted(xs, bx0 - self.res), np.searchsorted(xs, bx1 + self.res) + 1
            j0, j1 = np.searchsorted(ys, by0 - self.res), np.searchsorted(ys, by1 + self.res) + 1
            occ[i0:i1, j0:j1] |= shapely.contains_xy(o.geometry, X[i0:i1, j0:j1], Y[i0:i1, j0:j1])
            b = shapely.get_coordinates(o.geometry.boundary.segmentize(0.5 * self.res))
            ij = np.round((b - self.origin) / self.res).astype(int)
            ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
            occ[ij[ok, 0], ij[ok, 1]] = True
        d = distance_transform_edt(~occ) * self.res
        half = 0.5 * np.sqrt(2) * self.res
        self._lo = d - 0.96 * self.res - half
        self._hi = d + half
        self.shape = np.array([nx, ny])

    def _ij(self, xy: np.ndarray):
        ij = np.rint((xy - self.origin) * (1.0 / self.res)).astype(np.intp)
        ij = np.minimum(np.maximum(ij, 0), self.shape - 1)
        return ij[:, 0], ij[:, 1]

    def lower(self, xy: np.ndarray) -> np.ndarray:
        return self._lo[self._ij(xy)]

    def upper(self, xy: np.ndarray) -> np.ndarray:
        return self._hi[self._ij(xy)]


def _place_points(pts: np.ndarray, pose) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    out = np.empty_like(pts)
    out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + pose[0]
    out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + pose[1]
    return out


class SdfChecker:
    """Conservative check on the distance grid's lower bound at each footprint's cover points (module
    docstring)."""

    def __init__(self, world: World, footprints, margin: float, resolution: float, interior_step: float = 0.04):
        self.margin = float(margin)
        self.grid = DistanceGrid(world, resolution)
        covers = [cover_points(fp, self.grid.res, interior_step) for fp in footprints]
        self.pts = [c[0] for c in covers]
        self.rad = [c[1] + self.margin for c in covers]

    def free_subset(self, prims, subset, pose) -> np.ndarray:
        return self.free([prims[j] for j in subset], pose)

    def free(self, prims, pose) -> np.ndarray:
        pts = np.concatenate([self.pts[i] for i in prims])
        rad = np.concatenate([self.rad[i] for i in prims])
        bad = self.grid.lower(_place_points(pts, pose)) < rad
        sizes = np.array([len(self.pts[i]) for i in prims])
        return np.add.reduceat(bad, np.concatenate([[0], np.cumsum(sizes)[:-1]])) == 0


def disc_cover(fp: Polygon, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discs covering ``fp``: the minimum bounding circle of fp's part in each square ``cell`` of a grid.
    Returns centres (M, 2), radii (M,) and whether each centre lies inside fp (M,) bool."""
    x0, y0, x1, y1 = fp.bounds
    cs, rs = [], []
    for gx in np.arange(x0, x1, cell):
        for gy in np.arange(y0, y1, cell):
            part = fp.intersection(shapely.box(gx, gy, gx + cell, gy + cell))
            if part.is_empty or part.area <= 0:
                continue
            circ = shapely.minimum_bounding_circle(part)
            c = circ.centroid
            cs.append((c.x, c.y))
            rs.append(shapely.minimum_bounding_radius(part) + 1e-9)
    C = np.asarray(cs, float)
    return C, np.asarray(rs, float), shapely.contains_xy(fp, C[:, 0], C[:, 1])


class HybridChecker:
    """Exact, with a distance-grid prefilter: a footprint whose cover discs (:func:`disc_cover`) all keep
    their radius plus the margin from the obstacles (grid lower bound) is free; one with a point inside it
    closer than the margin to an obstacle (grid upper bound) collides; only the rest go to the exact
    :class:`ShapelyChecker`."""

    def __init__(self, world: World, footprints, margin: float, resolution: float, cell: float = 0.3,
                 covers=None):
        self.margin = float(margin)
        self.exact = ShapelyChecker(world, footprints, margin)
        self.grid = DistanceGrid(world, resolution)
        covers = covers or [disc_cover(fp, cell) for fp in footprints]
        self.pts = [c[0] for c in covers]
        self.rad = [c[1] + self.margin for c in covers]
        self.inside = [c[2] for c in covers]
        self.stats = {"grid_free": 0, "grid_hit": 0, "exact": 0}

    def _batch(self, prims):
        cache = self.__dict__.setdefault("_batches", {})
        k = tuple(prims)
        if k not in cache:
            sizes = np.array([len(self.pts[i]) for i in k])
            cache[k] = (np.concatenate([self.pts[i] for i in k]), np.concatenate([self.rad[i] for i in k]),
                        np.concatenate([self.inside[i] for i in k]), np.concatenate([[0], np.cumsum(sizes)[:-1]]))
        return cache[k]

    def free_subset(self, prims, subset, pose) -> np.ndarray:
        """free() of prims[j] for j in ``subset``: the prefilter runs on all of ``prims`` (one cached batch
        per successor set), the exact check only on the undecided ones of the subset."""
        pts, rad, ins, starts = self._batch(prims)
        ij = self.grid._ij(_place_points(pts, pose))
        lo, hi = self.grid._lo[ij], self.grid._hi[ij]
        sure_free = (np.add.reduceat(lo <= rad, starts) == 0)[subset]
        sure_hit = (np.add.reduceat(ins & (hi < self.margin), starts) > 0)[subset]
        out = sure_free.copy()
        rest = np.flatnonzero(~sure_free & ~sure_hit)
        self.stats["grid_free"] += int(sure_free.sum())
        self.stats["grid_hit"] += int(sure_hit.sum())
        self.stats["exact"] += len(rest)
        if len(rest):
            out[rest] = self.exact.free([prims[subset[i]] for i in rest], pose)
        return out

    def free(self, prims, pose) -> np.ndarray:
        prims = list(prims)
        return self.free_subset(prims, np.arange(len(prims)), pose)


def make_checker(world: World, footprints, settings, covers=None):
    """The checker configs/lattice.yaml ``collision`` names (``covers``: the footprints' disc covers, if
    already known: the primitive table keeps them)."""
    if settings.collision == "sdf":
        return SdfChecker(world, footprints, settings.margin_m, settings.sdf_resolution_m)
    if settings.collision == "hybrid":
        return HybridChecker(world, footprints, settings.margin_m, settings.sdf_resolution_m, covers=covers)
    return ShapelyChecker(world, footprints, settings.margin_m)
