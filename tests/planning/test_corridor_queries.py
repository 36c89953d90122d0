"""Corridor queries (planning/corridor_queries.py): polygons from any of the accepted forms, corner
excess, the look-ahead point and the best-fit heading."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.planning.corridor_queries import (
    as_polygons,
    best_fit_heading,
    box_slack,
    corner_excess,
    lookahead_point,
)

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])


def test_polygon_forms_agree_and_rows_are_distances():
    """Vertices (either orientation) and (A, b) give the same polygon; A p - b is a distance in metres."""
    from_v = as_polygons([SQUARE, SQUARE[::-1]])
    from_ab = as_polygons([(3.0 * from_v[0].A, 3.0 * from_v[0].b)])[0]
    for P in (*from_v, from_ab):
        assert np.allclose(np.linalg.norm(P.A, axis=1), 1.0)
        assert corner_excess(P, np.array([[1.0, 0.5], [2.5, 0.5], [1.0, -0.2], [1.0, 1.1]])) == pytest.approx(
            [-0.5, 0.5, 0.2, 0.1])
        assert len(P.vertices) == 4


def test_lookahead_point_runs_along_the_polyline():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    assert np.allclose(lookahead_point(path, np.array([0.2, 0.3]), 0.5), [0.7, 0.0])
    assert np.allclose(lookahead_point(path, np.array([0.9, 0.0]), 0.6), [1.0, 0.5])
    assert np.allclose(lookahead_point(path, np.array([0.0, 0.0]), 10.0), [1.0, 2.0])  # clipped at the end


def test_best_fit_heading_turns_a_long_box_along_a_strip():
    """A 1.6 m x 0.2 m box fits a 2 m x 0.4 m strip only lying along it: across it, the best heading is
    along the strip; along it already, no pull (None)."""
    strip = as_polygons([np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.4], [0.0, 0.4]])])
    half, pt = np.array([0.8, 0.1]), np.array([[1.0, 0.2]])
    assert box_slack(strip, pt[0], np.array([0.0]), half)[0] == pytest.approx(0.1)
    h = best_fit_heading(strip, pt, half, np.pi / 2, 0.03, 180)
    assert h is not None and min(h, np.pi - h) < 0.02
    assert best_fit_heading(strip, pt, half, 0.0, 0.03, 180) is None
