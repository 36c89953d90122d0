"""Bridge polygon: a convex polygon inside the corridor's union that holds the robot's box now.

The corridor is a chain of convex polygons, and the NMPC keeps the box inside one of them (a convex
constraint). To go from polygon i to polygon i + 1 the box must at some moment lie wholly in both, in
their overlap; between obstacles that overlap is often too small for the 1.77 m body at any heading
(8 of 26 failed generated clutter runs stopped before such an overlap), although the
union of the two polygons holds it: the box can lie partly in each.

A bridge polygon is grown at run time by the same decomposition as the corridor (Liu et al. 2017), but
with the outside of the corridor as the obstacles: the seed segment runs from the box's centre toward a
target ahead (the NMPC's look-ahead point) and the box's corners are the keep set (like the start body).
The result is convex, holds the box, and lies inside the union of the corridor polygons, so every
corridor guarantee (obstacle-free, inside the bounds) carries over and the box measured against the
corridor is unchanged; it only lets the box cross from one polygon into the next where their overlap is
too small.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon, box

from cobra_cli.planning.corridor import CorridorPolygon, decompose
from cobra_cli.planning.geometry import ObstacleSet, convex_pieces
from cobra_cli.planning.settings import PlanningSettings


def outside_pieces(union, region) -> list[np.ndarray]:
    """Convex pieces (CCW (V, 2) vertex arrays) of ``region`` minus ``union`` (shapely geometries), slivers
    (area <= 1e-12 m^2) left out: the triangulation of a difference with nearly collinear vertices yields
    pieces of 1e-32 m^2, which the decomposition takes for obstacles along whole edges of its local box
    (it then returned an empty polygon: 138 of 784 bridge calls at the waypoints of generated maps)."""
    rest = region.difference(union)
    out: list[np.ndarray] = []
    for part in shapely.get_parts(rest):
        if part.geom_type != "Polygon" or part.area <= 1e-12:
            continue
        out.extend(p for p in convex_pieces(part) if shapely.polygons(p).area > 1e-12)
    return out


def bridge_polygon(
    union,
    corners: np.ndarray,
    target: np.ndarray,
    bounds: tuple[float, float, float, float],
    settings: PlanningSettings,
    max_shrink_m: float = 0.1,
    grow_m: float = 0.0,
) -> CorridorPolygon | None:
    """The bridge polygon (module docstring) for the box ``corners`` (4, 2) toward ``target`` (2,), inside
    ``union`` (:func:`cobra_cli.planning.containment.union_of` of the corridor polygons) and the map
    ``bounds``. A box partly outside the union (no convex subset of it holds the box) gets the polygon of
    the box shrunk by how far it is out (at most ``max_shrink_m``, else None). None too when the
    decomposition could not keep the (shrunk) box (its corners within 1e-6 m). ``grow_m``: keep the box grown
    by this much on every side instead, where the union covers that (the NMPC's corridor margin: the
    polygon then leaves the box the margin it must keep, where the corridor has the room)."""
    corners = np.asarray(corners, dtype=float)
    c = corners.mean(axis=0)
    keep = corners
    if grow_m > 0 and union.covers(Polygon(grown := shrink_box(corners, -grow_m))):
        keep = grown  # the box with grow_m to spare on every side, where the union has room for it
    elif not union.covers(Polygon(keep)):
        # a box a little out of the corridor (the plant is not the optimiser's model): the polygon is grown
        # around the box shrunk by how far it is out, so that the NMPC's v0 (the box's present excess,
        # allowed at first and ramped to 0) brings it back in; None beyond max_shrink_m
        out = float(np.max(shapely.distance(union, shapely.points(corners))))
        keep = None
        for d in (out + 0.002, 2 * out + 0.004):
            if d > max_shrink_m:
                break
            k = shrink_box(corners, d)
            if union.covers(Polygon(k)):
                keep = k
                break
        if keep is None:
            return None
    # the seed segment must lie in the union too (the decomposition's segment is obstacle-free): the
    # target is pulled toward the centre until it does
    t = np.asarray(target, dtype=float)
    for _ in range(6):
        if union.covers(LineString([c, t])):
            break
        t = 0.5 * (c + t)
    else:
        return None
    seg = np.vstack([c, t])
    if np.linalg.norm(seg[1] - seg[0]) < 1e-3:
        return None
    m = settings.corridor_box_margin_m
    pts = np.vstack([seg, corners])
    lo, hi = pts.min(axis=0) - 1.5 * m, pts.max(axis=0) + 1.5 * m  # holds the local box R of the segment
    xmin, ymin, xmax, ymax = bounds
    region = box(max(lo[0], xmin), max(lo[1], ymin), min(hi[0], xmax), min(hi[1], ymax))
    obs = ObstacleSet.from_pieces(outside_pieces(union, region))
    one = dataclasses.replace(settings, corridor_max_segment_m=float(np.linalg.norm(seg[1] - seg[0])) + 1.0,
                              corridor_contain_start_body=True)
    P = decompose(seg, obs, bounds, one, keep).polygons[0]
    if len(P.vertices) < 3 or np.max(keep @ P.A.T - P.b) > 1e-6:
        return None
    return P


def shrink_box(corners: np.ndarray, d: float) -> np.ndarray:
    """The box (corners (4, 2), a rectangle in cycle order) with each half extent reduced by ``d`` (m), down
    to 10 % of it (a negative ``d`` grows it)."""
    c = corners.mean(axis=0)
    e1, e2 = corners[1] - corners[0], corners[3] - corners[0]
    out = corners.copy()
    for e in (e1, e2):
        L = float(np.linalg.norm(e))
        if L <= 1e-12:
            continue
        u = e / L
        h = 0.5 * L
        f = max(h - d, 0.1 * h) / h
        r = (out - c) @ u
        out = out + np.outer(r * (f - 1.0), u)
    return out

