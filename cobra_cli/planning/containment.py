"""How far the robot's box (eq. 6) leaves the safety corridor: the union of its convex polygons.

The union is not convex, so four corners inside it do not put the box inside it: a box lying across two
polygons can have each corner in one of them while its middle crosses an obstacle between them. The box
is therefore measured on a grid of points over its whole area (every ``step`` along each side, ``across``
lines from one long side to the other, corners included). The closed loop's metric
``corridor_violation_max_m`` and the batch's replay metric both use :func:`box_violation`.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def union_of(polygons: list[np.ndarray]) -> shapely.Geometry:
    """The corridor as one shapely geometry (prepared): the union of its convex polygons (vertex arrays
    (V_i, 2))."""
    u = shapely.union_all([shapely.Polygon(np.asarray(v, float)) for v in polygons])
    shapely.prepare(u)
    return u


def box_points(corners: np.ndarray, step: float, across: int = 5) -> np.ndarray:
    """(..., M, 2) points covering the boxes with corners (..., 4, 2) in cycle order: a grid over the
    parameters (s, t) in [0, 1]^2 of c0 + s (c1 - c0) + t (c3 - c0), with enough s values that neighbours
    are at most ``step`` apart along the longer side of the longest box, and ``across`` t values (the
    shorter side; both sides are taken from the data, so the box may be longer either way)."""
    corners = np.asarray(corners, float)
    e1 = corners[..., 1, :] - corners[..., 0, :]
    e2 = corners[..., 3, :] - corners[..., 0, :]
    l1 = float(np.max(np.linalg.norm(e1, axis=-1), initial=0.0))
    l2 = float(np.max(np.linalg.norm(e2, axis=-1), initial=0.0))
    n_long = max(2, math.ceil(max(l1, l2) / step) + 1)
    n1, n2 = (n_long, across) if l1 >= l2 else (across, n_long)
    s = np.linspace(0.0, 1.0, n1)
    t = np.linspace(0.0, 1.0, max(2, n2))
    S, T = (a.ravel() for a in np.meshgrid(s, t, indexing="ij"))
    return corners[..., None, 0, :] + S[:, None] * e1[..., None, :] + T[:, None] * e2[..., None, :]


def box_violation(corners: np.ndarray, polygons: list[np.ndarray], step: float = 0.01, across: int = 5) -> float:
    """Max distance (m) any point of the boxes (corners (T, 4, 2)) lies outside the union of the corridor
    polygons (vertex arrays (V_i, 2)); 0 if every box stays inside. Boxes the union covers (exact, shapely)
    count 0; the others are measured on :func:`box_points` (``step`` apart along, ``across`` lines across)."""
    corners = np.asarray(corners, float).reshape(-1, 4, 2)
    if corners.shape[0] == 0 or not polygons:
        return 0.0
    U = union_of(polygons)
    out = ~shapely.covers(U, shapely.polygons(corners))
    if not np.any(out):
        return 0.0
    pts = box_points(corners[out], step, across).reshape(-1, 2)
    return float(np.max(shapely.distance(U, shapely.points(pts)), initial=0.0))
