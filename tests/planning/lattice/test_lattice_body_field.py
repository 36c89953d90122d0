"""The body-aware cost-to-go field: it charges the crawl where only the crawl fits, and it lets the
search thread a gap in a wall within its budget."""

from __future__ import annotations

import dataclasses

import numpy as np

from cobra_cli.planning.lattice.collision import DistanceGrid
from cobra_cli.planning.lattice.heuristics import BodyCostToGo, body_motion_classes
from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.world.mapfile import load_world_settings, parse_map

GAP_WALL = """\
name: gap_wall_test
bounds: [-2.5, -2.5, 2.5, 2.5]
start: [1.4, -1.0, 1.9]
goal: [-1.5, 0.0]
obstacles:
  - box: {center: [0.0, 1.35], size: [0.15, 2.3]}
  - box: {center: [0.0, -1.35], size: [0.15, 2.3]}
"""


def test_body_classes_tell_the_crawl_from_sidewinding(table) -> None:
    c = body_motion_classes(table.primitives)
    v_ax = max(v for _, v in c["axial"])
    v_lat = max(v for _, v in c["lateral"])
    # the crawl is the only axial motion: an order of magnitude slower than sidewinding
    assert v_lat > 5 * v_ax
    # the crawl needs less room beside the body than the fastest sidewinding
    w_fast = min(w for w, v in c["lateral"] if v == v_lat)
    assert c["w_min"] < w_fast
    s0, s1 = c["segment"]
    assert s0 < -0.7 and s1 > 0.7  # the straight body's segment about its CoM


def test_field_charges_the_crawl_through_a_gap(table, lattice_settings) -> None:
    world = parse_map(GAP_WALL, "gap_wall_test.yaml", settings=load_world_settings())
    c = body_motion_classes(table.primitives)
    hb = BodyCostToGo(world, world.goal[:2], world.goal_tolerance, c, DistanceGrid(world, 0.02),
                      lattice_settings.margin_m, 0.1, 16, 0.03)
    v_ax = max(v for _, v in c["axial"])
    # behind the gap (1 m from the wall), whatever the heading: at least the body's length crawled,
    # far more than the distance at the fastest speed
    t = hb(np.array([[1.0, 0.0, a] for a in np.linspace(0, np.pi, 8, endpoint=False)]))
    assert np.all(t > 1.5 / v_ax)
    assert np.all(t > 5 * 2.5 / table.max_speed)
    # on the goal's side of the wall the field is the open-space time, no crawl
    assert hb(np.array([[-1.0, 0.0, 0.0]]))[0] < 0.3 / v_ax


def test_search_threads_the_gap_with_the_field_and_not_without(table, lattice_settings) -> None:
    world = parse_map(GAP_WALL, "gap_wall_test.yaml", settings=load_world_settings())
    ls = dataclasses.replace(lattice_settings, body_heuristic=True, time_budget_s=30.0, max_expansions=2000)
    out = search_lattice(world, table, ls)
    assert out.plan is not None, out.reason
    assert "forward" in out.plan.gaits or "backward" in out.plan.gaits  # it crawls through
    off = search_lattice(world, table, dataclasses.replace(ls, body_heuristic=False))
    assert off.plan is None or off.expansions > 2 * out.expansions
