"""Goal-pose polygon (cobra_cli/planning/goal_pose.py): a last polygon that holds the body at the goal."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from shapely.geometry import LineString, Polygon

from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.goal_pose import body_room, goal_bodies
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.settings import PlanningSettings, load_planning_settings
from cobra_cli.world.mapfile import body_extent, load_map, load_world_settings, parse_map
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
    w = parse_map(SLOT, "slot.yaml", settings=load_world_settings())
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
        w = load_map(ROOT / "maps" / f"{name}.yaml", settings=load_world_settings())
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
    w = parse_map(text, "ring.yaml", clearance=0.05, settings=load_world_settings())
    a, b = _corridor(w, ST), _corridor(w, OFF)
    ext = body_extent()
    bodies = goal_bodies(np.asarray(w.goal), ext.front, ext.back, ST.corridor_goal_headings)
    assert not _holding(b.corridor, bodies, ST.clearance_m).any()  # so not the "already held" case
    obs = ObstacleSet.from_world(w)
    assert max(obs.distance_segment(*B) for B in bodies) < ST.clearance_m
    assert len(a.corridor) == len(b.corridor)


def test_body_room_in_an_empty_square_is_best_on_the_diagonal() -> None:
    """Only the map edges bound it: along an axis the longer half-body reaches max(front, back) towards an
    edge, on the diagonal only max(front, back) / sqrt(2)."""
    w = parse_map("bounds: [-2, -2, 2, 2]\nstart: [0, 0, 0]\ngoal: [0.0, 0.0]\n", "square.yaml", settings=load_world_settings())
    ext = body_extent()
    room, heading = body_room(np.asarray(w.goal), ObstacleSet.from_world(w), w.bounds, ext.front, ext.back, 72)
    reach = max(ext.front, ext.back)
    assert np.isclose(heading % (np.pi / 2), np.pi / 4)
    assert np.isclose(room, 2.0 - reach / np.sqrt(2.0))
    # a disc above the goal makes the horizontal body the roomiest: 0.8 - r from the disc
    w2 = parse_map(
        "bounds: [-5, -5, 5, 5]\nstart: [0, -3, 0]\ngoal: [0.0, 0.0]\nobstacles:\n"
        "  - circle: {center: [0.0, 1.0], radius: 0.2}\n  - circle: {center: [0.0, -1.0], radius: 0.2}\n",
        "discs.yaml", settings=load_world_settings()
    )
    room2, heading2 = body_room(np.asarray(w2.goal), ObstacleSet.from_world(w2), w2.bounds, ext.front, ext.back, 72)
    assert heading2 == 0.0 and np.isclose(room2, 0.8)


def test_check_map_reports_the_body_room(tmp_path: Path) -> None:
    """`cobra check-map` prints the room at the start and the goal; a goal 0.2 m from a corner gets a
    negative one: at best the shorter half-body points diagonally into the corner."""
    import subprocess

    f = tmp_path / "corner.yaml"
    f.write_text("bounds: [-2, -2, 2, 2]\nstart: [0, 0, 0]\ngoal: [1.8, 1.8]\n")
    cobra = ROOT / ".venv" / "bin" / "cobra"
    res = subprocess.run([str(cobra), "check-map", str(f)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "body room" in ln)
    goal_room = float(line.split("goal ")[1].split(" m")[0])
    ext = body_extent()
    assert goal_room < 0 and np.isclose(goal_room, 0.2 - min(ext.front, ext.back) / np.sqrt(2), atol=1e-3)


def test_plan_json_records_the_goal_body_room() -> None:
    """The corridor stage writes map.goal_body_room_m, the same number as body_room at the goal."""
    w = parse_map(SLOT, "slot.yaml", settings=load_world_settings())
    rec = _corridor(w, ST)
    ext = body_extent()
    room, _ = body_room(np.asarray(w.goal), ObstacleSet.from_world(w), w.bounds, ext.front, ext.back,
                        ST.corridor_goal_headings)
    assert rec.map["goal_body_room_m"] == room
    assert 0.0 < room < 0.5  # the discs around the slot leave the body little room


def test_goal_room_uses_the_goal_heading_when_the_map_gives_one() -> None:
    """With a goal heading only that orientation counts: along x in a 4 m square the longer half-body
    reaches max(front, back) towards an edge, less room than on the diagonal."""
    from cobra_cli.planning.goal_pose import goal_room

    ext = body_extent()
    w = parse_map("bounds: [-2, -2, 2, 2]\nstart: [0, 0, 0]\ngoal: [0.0, 0.0, 0.0]\n", "square.yaml", settings=load_world_settings())
    room, h = goal_room(w, ObstacleSet.from_world(w), ST, ext.front, ext.back)
    assert h == 0.0 and np.isclose(room, 2.0 - max(ext.front, ext.back))
    free = parse_map("bounds: [-2, -2, 2, 2]\nstart: [0, 0, 0]\ngoal: [0.0, 0.0]\n", "square.yaml", settings=load_world_settings())
    assert goal_room(free, ObstacleSet.from_world(free), ST, ext.front, ext.back)[0] > room


def test_goal_polygon_is_grown_at_the_maps_goal_heading() -> None:
    """With a goal heading the goal-pose polygon holds the body on that axis (either end leading, as the
    loop's heading pull), not at the roomiest heading; without one, at the roomiest."""
    from cobra_cli.planning.corridor import Corridor, polygon_from_vertices
    from cobra_cli.planning.goal_pose import add_goal_polygon, body_room

    text = ("bounds: [-3, -3, 3, 3]\nstart: [0, -2, 1.57]\ngoal: [0.0, 0.0]\nobstacles:\n"
            "  - circle: {center: [1.0, 0.3], radius: 0.2}\n  - circle: {center: [-1.0, -0.3], radius: 0.2}\n")
    w = parse_map(text, "discs.yaml", settings=load_world_settings())
    obs, ext = ObstacleSet.from_world(w), body_extent()
    small = Corridor((polygon_from_vertices(np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]]), 0),),
                     np.array([[0.0, -0.1], [0.0, 0.0]]))
    _, roomiest = body_room(np.zeros(2), obs, w.bounds, ext.front, ext.back, ST.corridor_goal_headings)

    def holds_axis(poly, h: float) -> bool:
        bodies = goal_bodies(np.zeros(2), ext.front, ext.back, 0, h)
        return bool(np.any(np.all(bodies @ poly.A.T <= poly.b - 1e-3, axis=(1, 2))))

    for h in (0.0, np.pi / 2, 1.0):
        assert abs(np.sin(h - roomiest)) > 0.1  # so the roomiest polygon is not the answer by chance
        cor = add_goal_polygon(small, np.zeros(2), obs, w.bounds, ST, ext.front, ext.back, heading=h)
        assert len(cor) == 2
        assert holds_axis(cor.polygons[-1], h), h
        _assert_guarantees(cor, list(w.obstacles))
    plain = add_goal_polygon(small, np.zeros(2), obs, w.bounds, ST, ext.front, ext.back)
    assert holds_axis(plain.polygons[-1], roomiest) and not holds_axis(plain.polygons[-1], 0.0)
