"""benchmarks/run.py (discovery, tables) and the helpers of benchmarks/bench_planning.py."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from benchmarks import bench_planning, run  # pyproject's pytest pythonpath puts the repo root on sys.path
from cobra_cli.world.mapfile import load_world_settings, parse_map


def test_discover_and_tables() -> None:
    names = run.discover()
    assert "bench_planning" in names and names == sorted(names)
    assert run.discover(["planning"]) == ["bench_planning"]
    text = run.format_report("t", {"a/x": {"ms": 1.23456, "ok": True}, "a/y": {"ms": 2.0}, "b": {"n": 3}})
    assert "== t: a ==" in text and "== t: b ==" in text and "1.235" in text
    flat = run.format_table("flat", {"rtf": 55.5, "ok": False})
    assert "rtf" in flat and "55.5" in flat and "False" in flat


def test_sample_points_every_cm() -> None:
    w = parse_map(
        "bounds: [-1, -1, 1, 1]\nstart: [0.0, -0.5, 0.0]\ngoal: [0.0, 0.5]\n"
        "obstacles:\n  - circle: {center: [0.6, 0.6], radius: 0.1}\n  - box: {center: [-0.6, 0.6], size: [0.2, 0.2]}\n",
        "m.yaml",
        0.1, settings=load_world_settings()
    )
    pts = bench_planning.sample_points(w, 0.01)
    # perimeters: circle 0.628, box 0.8, bounds 8.0 -> about 943 points
    assert 930 <= len(pts) <= 960
    gaps = np.hypot(*np.diff(pts[:63], axis=0).T)
    assert gaps.max() <= 0.01 + 1e-12


def test_halfplanes_polygon() -> None:
    A = np.array([[1.0, 0.0], [-2.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    b = np.array([1.0, 0.0, 2.0, 0.0])
    v = bench_planning.halfplanes_polygon(A, b)
    assert Polygon(v).area == pytest.approx(2.0)


def test_pydecomp_interface_as_used() -> None:
    import pydecomp

    obs = np.array([[0.5, 0.4], [0.5, -0.4]])
    As, bs = pydecomp.convex_decomposition_2D(obs, np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 1.0]]))
    v = bench_planning.halfplanes_polygon(np.asarray(As[0]), np.asarray(bs[0]).ravel())
    sh = Polygon(v)
    assert sh.contains(Polygon([(0, -0.1), (1, -0.1), (1, 0.1), (0, 0.1)]))  # holds the segment
    assert v[:, 1].max() == pytest.approx(0.4) and v[:, 1].min() == pytest.approx(-0.4)
