"""Goal-pose polygon (cobra_cli/planning/goal_pose.py): a last polygon that holds the body at the goal."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from shapely.geometry import LineString, Polygon

from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.goal_pose import goal_bodies
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.settings import PlanningSettings, load_planning_settings
from cobra_cli.world.mapfile import body_extent, load_map, parse_map
from tests.planning.test_planning_corridor import _assert_guarantees

ROOT = Path(__file__).resolve().parents[2]
ST = load_planning_settings()
OFF = dataclasses.replace(ST, corridor_goal_headings=0)

# The path comes up from below into a slot between four discs, with a fifth one above the goal: along
# the path (vertical) the body would hit the top disc, so the polygon grown along the last segment
# cannot hold the body at the goal; across it, between the discs, it can.
SLOT = """
bounds: [-2.5, -3.5, 2.5, 1.5]
start: [0.0, -2.2, 0.0]
goal: [0.0, 0.0]
obstacles:
  - circle: {center: [-0.5, 0.25], radius: 0.1}
  - circle: {center: [0.5, 0.25], radius: 0.1}
  - circle: {center: [-0.5, -0.25], radius: 0.1}
  - circle: {center: [0.5, -0.25], radius: 0.1}
  - circle: {center: [0.0, 0.55], radius: 0.15}
"""


def _holding(polygons, bodies: np.ndarray, clearance: float) -> np.ndarray:
    """(P, H) whether polygon p holds body h buffered by ``clearance`` (shapely, independently)."""
    caps = [LineString(B).buffer(clearance, quad_segs=32) for B in bodies]
    return np.array([[Polygon(P.vertices).buffer(1e-9).contains(c) for c in caps] for P in polygons])


def _corridor(world, settings: PlanningSettings):
    rec = plan_corridor(world, plan_path(world, settings), settings)
    assert rec.status == "corridor"
    return rec


def test_goal_polygon_holds_the_body_where_the_path_polygons_cannot() -> None:
    w = parse_map(SLOT, "slot.yaml")
    ext = body_extent()
    bodies = goal_bodies(np.asarray(w.goal), ext.front, ext.back, ST.corridor_goal_headings)
    before, after = _corridor(w, OFF), _corridor(w, ST)
    assert not _holding(before.corridor, bodies, ST.clearance_m).any()
    assert len(after.corridor) == len(before.corridor) + 1
    for p, q in zip(before.corridor, after.corridor[:-1], strict=True):  # the path polygons are unchanged
        assert np.array_equal(p.A, q.A) and np.array_equal(p.b, q.b)
    last = after.corridor[-1]
    held = _holding([last], bodies, ST.clearance_m)[0]
    assert held.any()
    # the chosen body keeps the clearance from every obstacle
    k = int(np.flatnonzero(held)[0])
    assert min(LineString(bodies[k]).distance(o.geometry) for o in w.obstacles) >= ST.clearance_m
    # its segment is the goal itself: the path repeats the goal; guarantees as for every polygon
    assert np.array_equal(after.nominal_path[-1], after.nominal_path[-2])
    assert np.allclose(after.nominal_path[-1], w.goal)
    from cobra_cli.planning.corridor import Corridor

    _assert_guarantees(Corridor(after.corridor, after.nominal_path), list(w.obstacles))


def test_no_goal_polygon_where_a_path_polygon_holds_the_body() -> None:
    for name in ("open_field", "scattered", "narrow_corridor"):
        w = load_map(ROOT / "maps" / f"{name}.yaml")
        a, b = _corridor(w, ST), _corridor(w, OFF)
        assert len(a.corridor) == len(b.corridor), name
        assert np.array_equal(a.nominal_path, b.nominal_path), name


def test_no_goal_polygon_where_the_body_fits_nowhere() -> None:
    # a disc ring 0.35 m around the goal: the 1.7 m body at the goal hits it at every heading
    ring = "\n".join(
        f"  - circle: {{center: [{0.35 * np.cos(a):.4f}, {0.35 * np.sin(a):.4f}], radius: 0.05}}"
        for a in np.linspace(0, 2 * np.pi, 12, endpoint=False) if abs(np.sin(a)) > 0.3 or np.cos(a) > 0
    )
    text = "bounds: [-3, -3, 3, 3]\nstart: [-2.0, 0.0, 1.5708]\ngoal: [0.0, 0.0]\ngoal_tolerance: 0.05\nobstacles:\n" + ring
    w = parse_map(text, "ring.yaml", clearance=0.05)
    a, b = _corridor(w, ST), _corridor(w, OFF)
    ext = body_extent()
    bodies = goal_bodies(np.asarray(w.goal), ext.front, ext.back, ST.corridor_goal_headings)
    assert not _holding(b.corridor, bodies, ST.clearance_m).any()  # so not the "already held" case
    obs = ObstacleSet.from_world(w)
    assert max(obs.distance_segment(*B) for B in bodies) < ST.clearance_m
    assert len(a.corridor) == len(b.corridor)
