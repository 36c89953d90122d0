"""Box-in-corridor measure (cobra_cli/planning/containment.py): the whole box, not its corners."""

from __future__ import annotations

import numpy as np
import shapely

from cobra_cli.planning.containment import box_points, box_violation
from cobra_cli.planning.corridor_queries import as_polygons, corridor_excess

# an L-shaped corridor: a horizontal strip and a vertical one sharing the corner square
A = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.4], [0.0, 0.4]])
B = np.array([[1.6, 0.0], [2.0, 0.0], [2.0, 3.0], [1.6, 3.0]])
# a thin box from the strip's left end to the top of the vertical strip: two corners in each polygon,
# its middle across the empty inside of the L
DIAG = np.array([[[0.2, 0.1], [1.8, 2.6], [1.7, 2.7], [0.1, 0.2]]])


def test_corners_inside_the_union_do_not_put_the_box_inside():
    polys = as_polygons([A, B])
    assert corridor_excess(polys, DIAG) <= 0  # each corner in one of the two polygons
    v = box_violation(DIAG, [A, B])
    # independently: a dense grid over the box, distances to the union with shapely
    s, t = np.meshgrid(np.linspace(0, 1, 2001), np.linspace(0, 1, 21), indexing="ij")
    c0, e1, e2 = DIAG[0, 0], DIAG[0, 1] - DIAG[0, 0], DIAG[0, 3] - DIAG[0, 0]
    pts = c0 + s.reshape(-1, 1) * e1 + t.reshape(-1, 1) * e2
    ref = float(np.max(shapely.distance(shapely.union(shapely.Polygon(A), shapely.Polygon(B)), shapely.points(pts))))
    assert ref > 0.4
    assert ref - 0.01 <= v <= ref + 1e-9  # the 1 cm grid is at most a grid step short of it
    # the same measure on points spread over the box (corridor_excess takes any points) sees it too
    assert corridor_excess(polys, box_points(DIAG, 0.05, 3)) > 0.3


def test_a_box_inside_one_polygon_or_across_the_overlap_is_inside():
    inside = np.array([[[0.1, 0.1], [1.9, 0.1], [1.9, 0.3], [0.1, 0.3]],  # along the strip
                       [[1.7, 0.1], [1.9, 0.1], [1.9, 2.9], [1.7, 2.9]]])  # along the vertical strip
    assert box_violation(inside, [A, B]) == 0.0
    out = inside.copy()
    out[0, :, 1] += 0.2  # 0.1 m above the strip's top where the vertical strip is not
    assert abs(box_violation(out, [A, B]) - 0.1) < 1e-9


def test_box_points_cover_the_box_with_its_corners():
    P = box_points(DIAG, 0.05, 3)
    L = np.linalg.norm(DIAG[0, 1] - DIAG[0, 0])
    assert P.shape == (1, (int(np.ceil(L / 0.05)) + 1) * 3, 2)
    for c in DIAG[0]:
        assert np.min(np.linalg.norm(P[0] - c, axis=1)) < 1e-12
    steps = np.linalg.norm(np.diff(P[0, ::3], axis=0), axis=1)  # along the long side
    assert np.all(steps <= 0.05 + 1e-12)
