"""Safety corridor (cobra_cli/planning/corridor.py): the guarantees of issue 2 on exact geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.corridor import (
    Corridor,
    check_corridor,
    decompose,
    polygon_from_vertices,
    prescribed_corridor,
    split_path,
    start_body_segment,
)
from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.settings import PlanningSettings, load_planning_settings
from cobra_cli.world.mapfile import body_extent, load_map, load_world_settings, parse_map
from cobra_cli.world.model import Obstacle

MAPS = sorted((Path(__file__).resolve().parents[2] / "maps").glob("*.yaml"))
ST = PlanningSettings()


def _circle(cx: float, cy: float, r: float) -> Obstacle:
    return Obstacle("circle", {"center": (cx, cy), "radius": r}, Point(cx, cy).buffer(r / math.cos(math.pi / 128), 32))


def _poly(pts) -> Obstacle:
    return Obstacle("polygon", {"points": [list(p) for p in pts]}, Polygon(pts))


def _assert_guarantees(cor: Corridor, obstacles: list[Obstacle]) -> None:
    """Independent checks with shapely (and the exact circles)."""
    for i, poly in enumerate(cor.polygons):
        sh = Polygon(poly.vertices)
        assert sh.is_valid and sh.area > 0
        s = poly.segment_index
        seg = LineString(cor.path[s : s + 2]) if np.any(cor.path[s] != cor.path[s + 1]) else Point(cor.path[s])
        assert sh.buffer(1e-9).contains(seg), f"polygon {i} does not contain its segment"
        # half-planes and vertices agree
        assert np.all(poly.vertices @ poly.A.T <= poly.b[None, :] + 1e-9)
        assert np.allclose(np.hypot(*poly.A.T), 1.0)
        for o in obstacles:
            if o.kind == "circle":
                c = Point(o.params["center"])
                assert not sh.contains(c)
                assert sh.exterior.distance(c) >= o.params["radius"] - 1e-9, f"polygon {i} cuts a circle"
            else:
                assert sh.intersection(Polygon(o.params.get("points") or o.geometry.exterior.coords)).area <= 1e-12
                assert sh.intersection(o.geometry).area <= 1e-12
    for i in range(len(cor.polygons) - 1):
        inter = Polygon(cor.polygons[i].vertices).intersection(Polygon(cor.polygons[i + 1].vertices))
        assert inter.area > 1e-6, f"polygons {i}, {i + 1} overlap only in {inter.area:g} m^2"


def test_narrow_corridor_polygon_is_the_corridor_and_holds_the_body() -> None:
    w = load_map(MAPS[[p.stem for p in MAPS].index("narrow_corridor")], settings=load_world_settings())
    rec = plan_corridor(w, plan_path(w, ST), ST)
    assert rec.status == "corridor"
    cor = rec.corridor_object()
    assert len(cor) == 1
    poly = cor.polygons[0]
    # walls at y = +-0.15; along x the local box reaches corridor_box_margin_m beyond the segment
    # (x = 0 .. 0.6), clipped by the map bounds (x = -2 .. 2.5)
    m = ST.corridor_box_margin_m
    assert poly.vertices[:, 1].min() == pytest.approx(-0.15, abs=1e-6)
    assert poly.vertices[:, 1].max() == pytest.approx(0.15, abs=1e-6)
    assert poly.vertices[:, 0].min() == pytest.approx(max(-m, w.bounds[0]), abs=1e-6)
    assert poly.vertices[:, 0].max() == pytest.approx(min(0.6 + m, w.bounds[2]), abs=1e-6)
    ext = body_extent()
    for pt in start_body_segment(w.start, ext.front, ext.back):
        assert poly.contains(pt)
    _assert_guarantees(cor, list(w.obstacles))


@pytest.mark.parametrize("map_path", MAPS, ids=[p.stem for p in MAPS])
def test_guarantees_on_bundled_maps(map_path: Path) -> None:
    w = load_map(map_path, settings=load_world_settings())
    rec = plan_corridor(w, plan_path(w, ST), ST)
    assert rec.status == "corridor"
    cor = rec.corridor_object()
    assert np.allclose(cor.path[0], w.start[:2]) and np.allclose(cor.path[-1], w.goal)
    assert check_corridor(cor, ObstacleSet.from_world(w)) == []
    _assert_guarantees(cor, list(w.obstacles))


def test_start_body_in_first_polygon_on_bundled_maps() -> None:
    """Wherever the map leaves room (here: all bundled maps), the initial body is in polygon 0."""
    ext = body_extent()
    for map_path in MAPS:
        w = load_map(map_path, settings=load_world_settings())
        cor = plan_corridor(w, plan_path(w, ST), ST).corridor_object()
        for pt in start_body_segment(w.start, ext.front, ext.back):
            assert cor.polygons[0].contains(pt), map_path.stem


def test_open_space_polygon_is_the_local_box() -> None:
    """Without obstacles the polygon is the whole local box (margin on every side), clipped by bounds."""
    cor = decompose(np.array([[0.0, 0.0], [1.0, 0.0]]), ObstacleSet.from_obstacles([]), (-5, -5, 5, 5), ST)
    assert cor.polygons[0].area == pytest.approx((1.0 + 2 * ST.corridor_box_margin_m) * 2 * ST.corridor_box_margin_m)
    cor = decompose(np.array([[0.0, 0.0], [1.0, 0.0]]), ObstacleSet.from_obstacles([]), (-0.5, -0.3, 5, 5), ST)
    assert cor.polygons[0].vertices[:, 0].min() == pytest.approx(-0.5)
    assert cor.polygons[0].vertices[:, 1].min() == pytest.approx(-0.3)


def test_circle_tangent_is_exact() -> None:
    """A disc beside the segment: the polygon's edge touches the true circle (not a sampled one)."""
    obs = [_circle(0.5, 0.4, 0.2)]
    cor = decompose(np.array([[0.0, 0.0], [1.0, 0.0]]), ObstacleSet.from_obstacles(obs), (-5, -5, 5, 5), ST)
    sh = Polygon(cor.polygons[0].vertices)
    d = sh.exterior.distance(Point(0.5, 0.4))
    assert d == pytest.approx(0.2, abs=1e-6)
    assert sh.contains(Point(0.5, 0.19))  # space right up to the circle is kept
    _assert_guarantees(cor, obs)


def test_nonconvex_obstacle_pocket() -> None:
    """A U-shaped obstacle with the segment inside its pocket: its convex pieces are cut separately."""
    u = _poly([(-1, -1), (2, -1), (2, 1), (-1, 1), (-1, 0.5), (1.5, 0.5), (1.5, -0.5), (-1, -0.5)])
    path = np.array([[-0.5, 0.0], [1.2, 0.0]])
    cor = decompose(path, ObstacleSet.from_obstacles([u]), (-5, -5, 5, 5), ST)
    sh = Polygon(cor.polygons[0].vertices)
    assert sh.area > 1.7 * 0.9  # nearly the pocket: 2.5 x 1 m minus what the box cuts
    _assert_guarantees(cor, [u])


def test_overlap_around_every_shared_waypoint_in_clutter() -> None:
    obs = [_circle(0.5, 0.25, 0.13), _circle(1.5, -0.25, 0.13), _poly([(0.9, 0.15), (1.1, 0.15), (1.0, 0.6)])]
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.05], [2.5, 0.8]])
    cor = decompose(path, ObstacleSet.from_obstacles(obs), (-1, -1, 3, 2), ST)
    assert len(cor) == 4 == len(cor.path) - 1  # the 1.001 m segment is split in two
    _assert_guarantees(cor, obs)
    r = ST.corridor_keep_radius_m
    for i in range(len(cor) - 1):
        wp = cor.path[i + 1]
        disc = Point(wp).buffer(0.9 * r)
        for k in (i, i + 1):
            assert Polygon(cor.polygons[k].vertices).buffer(1e-12).contains(disc)


def test_split_path() -> None:
    wp = split_path(np.array([[0.0, 0.0], [2.5, 0.0], [2.5, 0.0], [2.5, 0.4]]), 1.0)
    assert len(wp) == 5  # 2.5 m -> 3 pieces, duplicate dropped, 0.4 m -> 1
    assert np.hypot(*np.diff(wp, axis=0).T).max() <= 1.0 + 1e-12
    cor = decompose(np.array([[0.0, 0.0], [3.2, 0.0]]), ObstacleSet.from_obstacles([]), (-5, -5, 5, 5), ST)
    assert len(cor) == 4 and [p.segment_index for p in cor.polygons] == [0, 1, 2, 3]


def test_active_index_and_containing() -> None:
    cor = decompose(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), ObstacleSet.from_obstacles([]), (-0.5, -0.5, 2.5, 0.5), ST)
    assert cor.containing(np.array([1.0, 0.0])) == [0, 1]
    assert cor.active_index(np.array([1.0, 0.0]), hint=0) == 1
    assert cor.active_index(np.array([0.5, 0.0]), hint=1) == 1
    assert cor.active_index(np.array([10.0, 0.0])) in (0, 1)
    A, b = cor.padded(8)
    assert A.shape == (2, 8, 2) and b.shape == (2, 8)
    assert np.all(np.einsum("nkj,j->nk", A, np.array([1.0, 0.0])) <= b + 1e-9)


def test_prescribed_corridor_chain() -> None:
    p0 = np.array([[0, -0.2], [1.2, -0.2], [1.2, 0.2], [0, 0.2]], dtype=float)
    p1 = np.array([[1.0, -0.2], [1.4, -0.2], [1.4, 1.5], [1.0, 1.5]], dtype=float)[::-1]  # clockwise on purpose
    cor = prescribed_corridor([p0, p1], np.array([0.2, 0.0]), np.array([1.2, 1.3]))
    assert cor.prescribed and len(cor.path) == 3
    assert np.allclose(cor.path[1], [1.1, 0.0])  # centroid of the overlap
    for i, poly in enumerate(cor.polygons):
        assert poly.contains(cor.path[i]) and poly.contains(cor.path[i + 1])
        assert poly.area > 0
    with pytest.raises(InvalidInput, match="do not overlap"):
        prescribed_corridor([p0, p1 + np.array([2.0, 0.0])], np.array([0.2, 0.0]), np.array([3.2, 1.3]))
    with pytest.raises(InvalidInput, match="start"):
        prescribed_corridor([p0, p1], np.array([-1.0, 0.0]), np.array([1.2, 1.3]))


def test_prescribed_corridor_from_map_skips_planning() -> None:
    w = parse_map(
        """
bounds: [-2, -2, 3, 3]
start: [0.0, 0.0, 0.0]
goal: [1.2, 1.3]
corridor:
  - [[-1.0, -0.3], [1.3, -0.3], [1.3, 0.3], [-1.0, 0.3]]
  - [[0.9, -0.3], [1.5, -0.3], [1.5, 1.6], [0.9, 1.6]]
""",
        "prescribed.yaml", settings=load_world_settings()
    )
    rec = plan_corridor(w, plan_path(w, ST), ST)
    assert rec.status == "corridor" and rec.planner == "prescribed"
    assert len(rec.corridor) == 2
    assert np.allclose(rec.nominal_path[0], [0, 0]) and np.allclose(rec.nominal_path[-1], [1.2, 1.3])


def test_polygon_from_vertices_halfplanes() -> None:
    p = polygon_from_vertices(np.array([[0, 0], [0, 1], [1, 1], [1, 0]], dtype=float), 0)
    assert p.contains(np.array([0.5, 0.5])) and not p.contains(np.array([1.5, 0.5]))
    assert p.area == pytest.approx(1.0)


def test_settings_file_has_corridor_keys() -> None:
    st = load_planning_settings()
    assert st.clearance_m == pytest.approx(0.10)
    assert st.corridor_box_margin_m >= body_extent().back  # the body fits around its CoM
    assert 0 < st.corridor_keep_radius_m < st.clearance_m


def _same_polygon(p, q) -> bool:
    return Polygon(p.vertices).symmetric_difference(Polygon(q.vertices)).area <= 1e-12


def test_batched_segments_match_single_segment_decompositions() -> None:
    """All segments are decomposed in one vectorised pass: each polygon must be exactly the one its
    segment gets on its own (no mixing of pieces, normals or keep sets between segments)."""
    obs_list = [
        _circle(0.5, 0.45, 0.2),
        _circle(2.2, -0.5, 0.3),
        _poly([(0.9, -0.6), (1.6, -0.5), (1.3, -0.2)]),
        _poly([(1.8, 0.3), (3.5, 0.3), (3.5, 0.5), (1.8, 0.5)]),
        _poly([(-1, -1.2), (2, -1.2), (2, -0.9), (-1, -0.9), (-1, -1.05), (1.5, -1.05), (1.5, -1.1), (-1, -1.1)]),
    ]
    obs = ObstacleSet.from_obstacles(obs_list)
    path = np.array([[0.0, 0.0], [1.0, 0.1], [1.9, -0.05], [2.8, 0.05], [3.0, -0.6]])
    bounds = (-1.5, -1.5, 3.2, 1.4)
    cor = decompose(path, obs, bounds, ST)
    _assert_guarantees(cor, obs_list)
    for i, poly in enumerate(cor.polygons):
        alone = decompose(cor.path[i : i + 2], obs, bounds, ST).polygons[0]
        assert _same_polygon(poly, alone), f"segment {i}"
        assert np.allclose(np.sort(poly.b), np.sort(alone.b))


def test_pieces_clipped_exactly_at_box_and_bounds() -> None:
    """Obstacles reaching past the local box and past the map bounds are clipped exactly: a wall
    beside the segment bounds the polygon at its face, whatever lies outside the region."""
    wall = _poly([(-10.0, 0.3), (10.0, 0.3), (10.0, 0.5), (-10.0, 0.5)])  # far beyond box and bounds
    tilted = _poly([(-0.3, -0.25), (4.0, -1.6), (4.0, -3.0), (-0.3, -3.0)])  # crosses the bounds
    obs_list = [wall, tilted]
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    cor = decompose(path, ObstacleSet.from_obstacles(obs_list), (-0.6, -2.0, 1.8, 2.0), ST)
    _assert_guarantees(cor, obs_list)
    v = cor.polygons[0].vertices
    assert v[:, 1].max() == pytest.approx(0.3, abs=1e-6)  # the wall's face
    assert v[:, 0].min() == pytest.approx(-0.6, abs=1e-9) and v[:, 0].max() == pytest.approx(1.8, abs=1e-9)  # bounds
    sh = Polygon(v)
    assert sh.distance(Polygon(tilted.params["points"])) == pytest.approx(0.0, abs=1e-6)  # touches it


def test_piece_arrays_are_the_pieces() -> None:
    """The padded per-map arrays the corridor works on describe the same convex pieces."""
    u = _poly([(-1, -1), (2, -1), (2, 1), (-1, 1), (-1, 0.5), (1.5, 0.5), (1.5, -0.5), (-1, -0.5)])
    sq = _poly([(3, 3), (4, 3), (4, 4), (3, 4)])
    obs = ObstacleSet.from_obstacles([u, sq])
    pa = obs.arrays
    assert pa.V.shape[0] == len(obs.polys) and pa.aabb.shape == (len(obs.polys), 4)
    for k, piece in enumerate(obs.polys):
        n = len(piece)
        assert pa.mask[k, :n].all() and not pa.mask[k, n:].any()
        inside = piece.mean(axis=0)
        assert np.all(pa.N[k] @ inside <= pa.c[k] - 1e-9)  # the centroid is strictly inside every side
        assert np.allclose(np.einsum("ij,ij->i", pa.N[k, :n], piece), pa.c[k, :n])  # vertex k on side k
        assert np.allclose(np.hypot(*pa.N[k, :n].T), 1.0)
    assert np.array_equal(pa.packed[..., 7] > 0, pa.mask)  # the packed columns: V, V1 - V, N, c, mask
    assert np.array_equal(pa.box_key, np.concatenate([pa.aabb[:, :2], -pa.aabb[:, 2:]], axis=1))


def test_room_turn_polygons_hold_the_body_along_the_second_corridor() -> None:
    """maps/corridor_room_turn.yaml with a 2 m local box (configs/planning.yaml explains why the default
    stays 1 m): the last polygon (the second corridor) and the one before it (the room) share a region
    that holds the body's box turned along the second corridor (1.75 m x 0.1 m at x = 1.8, below the
    corridor's mouth), so the closed loop can hand the box over from the room to the corridor; with a 1 m
    box no such region exists."""
    from dataclasses import replace

    st = replace(load_planning_settings(), corridor_box_margin_m=2.0)
    w = load_map(MAPS[[p.stem for p in MAPS].index("corridor_room_turn")], settings=load_world_settings())
    cor = plan_corridor(w, plan_path(w, st), st).corridor_object()
    box = Polygon([(1.75, -0.5), (1.85, -0.5), (1.85, 1.27), (1.75, 1.27)])
    last, before = (Polygon(p.vertices) for p in (cor.polygons[-1], cor.polygons[-2]))
    assert last.buffer(1e-9).contains(box) and before.buffer(1e-9).contains(box)
    st1 = replace(st, corridor_box_margin_m=1.0)
    cor1 = plan_corridor(w, plan_path(w, st1), st1).corridor_object()
    shapes = [Polygon(p.vertices).buffer(1e-9) for p in cor1.polygons]
    assert not any(a.intersection(b).contains(box) for a, b in zip(shapes[:-1], shapes[1:], strict=True))
    # and the room's polygon covers the room (x 0 .. 2.6, y -1.3 .. 1.3) but for a corner
    room = Polygon([(0, -1.3), (2.6, -1.3), (2.6, 1.3), (0, 1.3)])
    assert before.intersection(room).area > 0.9 * room.area

