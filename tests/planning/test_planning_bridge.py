"""Bridge polygons (cobra_cli/planning/bridge.py): convex, inside the corridor's union, holding the box."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from cobra_cli.planning.bridge import bridge_polygon, shrink_box
from cobra_cli.planning.containment import union_of
from cobra_cli.planning.corridor_queries import as_polygons, holding_polygons
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.robot.rom import box_corners
from cobra_cli.world.generate import load_generate_settings
from cobra_cli.world.mapfile import load_world_settings

# two 0.6 m wide strips meeting at a 20 degree bend: their overlap (0.6 m long) is far too short for a
# 1.8 m box
BEND = np.radians(20)
P0 = np.array([[-2.0, -0.3], [0.3, -0.3], [0.3, 0.3], [-2.0, 0.3]])
_c, _s = np.cos(BEND), np.sin(BEND)
P1 = (np.array([[-0.3, -0.3], [2.5, -0.3], [2.5, 0.3], [-0.3, 0.3]]) @ np.array([[_c, _s], [-_s, _c]]))
BOUNDS = (-3.0, -3.0, 3.0, 3.0)
ST = PlanningSettings()
HALF = np.array([0.9, 0.07])


def _covered(union, P) -> bool:
    return bool(union.buffer(1e-6).covers(P.shape))


def test_a_box_across_the_bend_is_held_by_a_bridge_inside_the_union():
    union = union_of([P0, P1])
    polys = as_polygons([P0, P1])
    # the box across the bend along its bisector: its head is in P1 only, its tail in P0 only
    corners = box_corners(np.array([0.0, 0.0]), 0.5 * BEND, HALF)
    assert union.covers(shapely.Polygon(corners))
    assert all(np.any(corners @ P.A.T - P.b > 1e-6) for P in polys)  # no corridor polygon holds it
    assert holding_polygons(polys, corners, np.zeros(2)) == [1]  # (the CoM fallback)
    P = bridge_polygon(union, corners, 1.5 * np.array([_c, _s]), BOUNDS, ST)
    assert P is not None
    assert np.max(corners @ P.A.T - P.b) <= 1e-6  # holds the box
    assert _covered(union, P)  # inside the corridor
    # and it reaches into the second strip beyond the overlap: room to move the box on
    beyond = P.shape.difference(shapely.Polygon(P0))
    assert beyond.area > 0.05


def test_a_box_a_little_out_gets_the_polygon_of_the_shrunk_box_and_none_far_out():
    union = union_of([P0, P1])
    corners = box_corners(np.array([-1.0, 0.25]), 0.0, HALF)  # 0.02 m over the first strip's top
    P = bridge_polygon(union, corners, np.array([0.0, 0.0]), BOUNDS, ST)
    assert P is not None and _covered(union, P)
    ex = float(np.max(corners @ P.A.T - P.b))
    assert 0.0 < ex <= 0.03  # the box is out by about what it was out of the corridor (its v0)
    assert np.max(shrink_box(corners, 0.022) @ P.A.T - P.b) <= 1e-6
    far = box_corners(np.array([-1.0, 0.4]), 0.0, HALF)  # 0.17 m out: beyond max_shrink_m
    assert bridge_polygon(union, far, np.array([0.0, 0.0]), BOUNDS, ST) is None


def test_grow_m_leaves_the_margin_around_the_box_where_the_union_has_room(tmp_path):
    """On generated clutter map 21, a box at a waypoint of its corridor: the plain bridge passes 0.029 m from
    the box (less than the NMPC's 0.03 m margin), the one grown with grow_m 0.03 leaves it the margin."""
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.generate import generate_map
    from cobra_cli.world.mapfile import load_map

    f = tmp_path / "clutter-21.yaml"
    f.write_text(generate_map("clutter", 21, settings=load_generate_settings(), world_settings=load_world_settings()).text)
    s = load_planning_settings()
    w = load_map(f, clearance=s.clearance_m, settings=load_world_settings())
    union = union_of([p.vertices for p in plan_corridor(w, plan_path(w, s), s).corridor])
    corners = np.array([[-0.87937182, -0.11918669], [-0.90105259, -0.02156526],
                        [-0.12008111, 0.15188084], [-0.09840034, 0.05425941]])
    target = np.array([-0.58169235, -0.06741059])
    plain = bridge_polygon(union, corners, target, w.bounds, s)
    grown = bridge_polygon(union, corners, target, w.bounds, s, grow_m=0.03)
    assert plain is not None and grown is not None
    assert _covered(union, plain) and _covered(union, grown)
    assert float(np.min(plain.b - corners @ plain.A.T)) < 0.03
    assert float(np.min(grown.b - corners @ grown.A.T)) >= 0.03 - 1e-9


def test_shrink_box_reduces_both_half_extents():
    c = box_corners(np.array([1.0, 2.0]), 0.3, np.array([0.9, 0.2]))
    k = shrink_box(c, 0.05)
    assert np.allclose(k, box_corners(np.array([1.0, 2.0]), 0.3, np.array([0.85, 0.15])))
    assert np.allclose(shrink_box(c, 0.5), box_corners(np.array([1.0, 2.0]), 0.3, np.array([0.4, 0.02])))
    assert np.allclose(shrink_box(c, -0.03), box_corners(np.array([1.0, 2.0]), 0.3, np.array([0.93, 0.23])))


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-1.4, 0.6),
    y=st.floats(-0.25, 0.25),
    yaw=st.floats(-0.3, 0.6),
    tx=st.floats(-1.0, 2.0),
)
def test_a_bridge_always_holds_the_box_and_stays_in_the_union(x, y, yaw, tx):
    union = union_of([P0, P1])
    corners = box_corners(np.array([x, y]), yaw, np.array([0.5, 0.06]))
    target = np.array([tx, tx * np.tan(BEND) if tx > 0 else 0.0])
    P = bridge_polygon(union, corners, target, BOUNDS, ST)
    if P is None:
        return
    assert _covered(union, P)
    if union.covers(shapely.Polygon(corners)):
        assert np.max(corners @ P.A.T - P.b) <= 1e-6
    else:  # the shrunk box's polygon: the box is out of it by at most about max_shrink_m
        assert np.max(corners @ P.A.T - P.b) <= 0.1 * np.sqrt(2) + 1e-6


def test_no_sliver_of_the_triangulation_empties_a_bridge(tmp_path):
    """Regression: on a generated room-turn map the outside of the corridor triangulates into pieces of
    1e-32 m^2, which emptied the decomposition's polygon and made bridge_polygon raise (138 of 784 calls at
    the waypoints of generated maps)."""
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.generate import generate_map
    from cobra_cli.world.mapfile import load_map

    f = tmp_path / "room-turn-10.yaml"
    f.write_text(generate_map("room-turn", 10, settings=load_generate_settings(), world_settings=load_world_settings()).text)
    s = load_planning_settings()
    w = load_map(f, clearance=s.clearance_m, settings=load_world_settings())
    rec = plan_corridor(w, plan_path(w, s), s)
    verts = [p.vertices for p in rec.corridor]
    union = union_of(verts)
    path = np.asarray(rec.nominal_path)
    held = 0
    for i in range(1, len(path) - 1):
        for yaw in (np.arctan2(*(path[i] - path[i - 1])[::-1]), np.arctan2(*(path[i + 1] - path[i])[::-1])):
            for half in (HALF, np.array([0.4, 0.05])):
                corners = box_corners(path[i], float(yaw), half)
                P = bridge_polygon(union, corners, path[i + 1], w.bounds, s)
                if P is None:
                    continue
                assert _covered(union, P)
                if union.covers(shapely.Polygon(corners)):  # (a box partly out gets a shrunk box's polygon)
                    held += 1
                    assert np.max(corners @ P.A.T - P.b) <= 1e-6
    assert held > 0
