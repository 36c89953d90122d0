"""Footprint collision: a primitive's swept footprint placed at a pose against the exact obstacles and the
map bounds, both inflated by the lattice margin.

Two checkers with one interface, ``free(prims, pose) -> bool array`` for a batch of primitive indices at one
start pose (the successors of one search node):

- :class:`ShapelyChecker` (exact): the obstacles buffered by the margin in a shapely STRtree; the placed
  footprints (their vertex rings rotated and translated with numpy) are queried in bulk with
  ``predicate="intersects"``, and their bounds compared with the shrunk map bounds.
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

    def place(self, prims, pose) -> np.ndarray:
        """The footprints of primitives ``prims`` placed at pose (x, y, heading): shapely Polygons."""
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pts = np.concatenate([self.rings[i] for i in prims])
        xy = np.column_stack([c * pts[:, 0] - s * pts[:, 1] + pose[0], s * pts[:, 0] + c * pts[:, 1] + pose[1]])
        idx = np.repeat(np.arange(len(prims)), self.sizes[list(prims)])
        return shapely.polygons(shapely.linearrings(xy, indices=idx))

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


class SdfChecker:
    """Conservative check on a signed distance grid (module docstring)."""

    def __init__(self, world: World, footprints, margin: float, resolution: float, interior_step: float = 0.04):
        from scipy.ndimage import distance_transform_edt

        self.margin, self.res = float(margin), float(resolution)
        x0, y0, x1, y1 = world.bounds
        pad = 2 * self.res
        self.origin = np.array([x0 - pad, y0 - pad])
        nx = int(np.ceil((x1 - x0 + 2 * pad) / self.res)) + 1
        ny = int(np.ceil((y1 - y0 + 2 * pad) / self.res)) + 1
        xs, ys = self.origin[0] + self.res * np.arange(nx), self.origin[1] + self.res * np.arange(ny)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        occ = (x0 >= X) | (x1 <= X) | (y0 >= Y) | (y1 <= Y)
        for o in world.obstacles:
            occ |= shapely.contains_xy(o.geometry, X, Y)
            # thin parts that no cell centre falls in: the cells their boundary passes through
            b = shapely.get_coordinates(o.geometry.boundary.segmentize(0.5 * self.res))
            ij = np.round((b - self.origin) / self.res).astype(int)
            ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
            occ[ij[ok, 0], ij[ok, 1]] = True
        # distance to the nearest occupied cell centre, lowered by a cell diagonal (the obstacle edge can be
        # that much closer than the centre) and by half a diagonal more for reading at the nearest cell
        self.sdf = distance_transform_edt(~occ) * self.res - 1.5 * np.sqrt(2) * self.res
        self.shape = np.array([nx, ny])
        covers = [cover_points(fp, self.res, interior_step) for fp in footprints]
        self.pts = [c[0] for c in covers]
        self.rad = [c[1] + self.margin for c in covers]

    def distance(self, xy: np.ndarray) -> np.ndarray:
        ij = np.round((xy - self.origin) / self.res).astype(int)
        ij = np.clip(ij, 0, self.shape - 1)
        return self.sdf[ij[:, 0], ij[:, 1]]

    def free(self, prims, pose) -> np.ndarray:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pts = np.concatenate([self.pts[i] for i in prims])
        rad = np.concatenate([self.rad[i] for i in prims])
        xy = np.column_stack([c * pts[:, 0] - s * pts[:, 1] + pose[0], s * pts[:, 0] + c * pts[:, 1] + pose[1]])
        bad = self.distance(xy) < rad
        sizes = np.array([len(self.pts[i]) for i in prims])
        return np.add.reduceat(bad, np.concatenate([[0], np.cumsum(sizes)[:-1]])) == 0


def make_checker(world: World, footprints, settings):
    """The checker configs/lattice.yaml ``collision`` names."""
    if settings.collision == "sdf":
        return SdfChecker(world, footprints, settings.margin_m, settings.sdf_resolution_m)
    return ShapelyChecker(world, footprints, settings.margin_m)
