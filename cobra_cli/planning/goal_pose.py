"""Goal-pose polygon: a last corridor polygon that holds the 1.7 m body at the goal.

The Liu decomposition grows each polygon along its path segment, so the last polygon is shaped by the
last segment's direction; near obstacles it may hold the goal point but not the straight body at any
heading with the CoM at the goal, and then no motion of the robot can end at the goal with its box
inside the corridor. When that is so (no polygon holds the body, buffered by the planning clearance, at
any of ``corridor_goal_headings`` headings, or on the axis of the map's goal heading when it gives one:
the loop pulls the box toward that axis), the straight body at the goal is placed at the candidate
heading where it keeps the largest distance from the obstacles and the map edges, and one more polygon
is grown along that body (the same decomposition, the body as its segment and kept inside like the
start body). Its path segment is the goal itself (the corridor's path repeats the goal), so each polygon
still contains its segment; it overlaps the last path polygon around the goal, which both keep free
(``corridor_keep_radius_m``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cobra_cli.planning.corridor import Corridor, CorridorPolygon, decompose, start_body_segment
from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.settings import PlanningSettings


def goal_headings(headings: int) -> np.ndarray:
    """``headings`` headings (rad) evenly spaced over the full turn [0, 2 pi): the CoM is not the body's
    middle (head and tail are at different distances from it), so h and h + pi are different bodies."""
    return np.linspace(0.0, 2.0 * np.pi, headings, endpoint=False)


def candidate_headings(headings: int, heading: float | None = None) -> np.ndarray:
    """Headings (rad) at which the body may end at the goal: with a map's goal heading h, h and h + pi
    (the loop pulls the box's axis toward it, nmpc.py's sin^2 term, so either end may lead); otherwise
    the ``headings`` :func:`goal_headings`."""
    if heading is None:
        return goal_headings(headings)
    return np.array([float(heading), float(heading) + np.pi])


def goal_bodies(goal: np.ndarray, front: float, back: float, headings: int, heading: float | None = None) -> np.ndarray:
    """(H, 2, 2) head/tail points of the straight body with its CoM at ``goal`` (2,), at the
    :func:`candidate_headings`."""
    return np.stack([start_body_segment((goal[0], goal[1], h), front, back) for h in candidate_headings(headings, heading)])


def _holds(polygons: tuple[CorridorPolygon, ...], bodies: np.ndarray, clearance: float) -> bool:
    """Whether some polygon holds some body (H, 2, 2) with ``clearance`` to spare (convex: both ends)."""
    return any(np.any(np.all(bodies @ P.A.T <= P.b - clearance, axis=(1, 2))) for P in polygons)


def body_clearance(body: np.ndarray, obs: ObstacleSet, bounds: tuple[float, float, float, float]) -> float:
    """Distance (m) from the body segment (2, 2) to the nearest obstacle or map edge."""
    xmin, ymin, xmax, ymax = bounds
    edge = min(body[:, 0].min() - xmin, xmax - body[:, 0].max(), body[:, 1].min() - ymin, ymax - body[:, 1].max())
    return min(float(obs.distance_segment(body[0], body[1])), float(edge))


def _roomiest(bodies: np.ndarray, obs: ObstacleSet, bounds: tuple[float, float, float, float]) -> tuple[float, int]:
    """The largest clearance (m) of the bodies (H, 2, 2) from the obstacles and map edges, and its index."""
    clear = [body_clearance(B, obs, bounds) for B in bodies]
    k = int(np.argmax(clear))
    return float(clear[k]), k


def body_room(
    point: np.ndarray,
    obstacles: ObstacleSet,
    bounds: tuple[float, float, float, float],
    front: float,
    back: float,
    headings: int,
) -> tuple[float, float]:
    """Room for the straight body with its CoM at ``point`` (2,): over the :func:`goal_headings`, the
    largest distance (m) the body segment keeps from the obstacles and the map edges, and the heading
    (rad) where it does (0: it touches or crosses an obstacle at every heading; negative: it reaches
    beyond a map edge at every heading that clears the obstacles)."""
    return _goal_room(np.asarray(point, dtype=float), obstacles, bounds, headings, front, back, None)


def add_goal_polygon(
    corridor: Corridor,
    goal: np.ndarray,
    obstacles: ObstacleSet,
    bounds: tuple[float, float, float, float],
    settings: PlanningSettings,
    front: float,
    back: float,
    heading: float | None = None,
    room: tuple[float, float] | None = None,
) -> Corridor:
    """``corridor`` with the goal-pose polygon appended (module docstring), or unchanged when a polygon
    already holds the body at the goal, when the setting is off, or when the straight body at the goal
    comes closer than the planning clearance to an obstacle at every candidate heading (then no polygon
    can hold it either). heading: the map's goal heading (then only that axis is a candidate,
    :func:`candidate_headings`); room: (room m, heading rad) from :func:`goal_room`, when already known."""
    n = settings.corridor_goal_headings
    if n <= 0 or corridor.prescribed or not corridor.polygons:
        return corridor
    goal = np.asarray(goal, dtype=float)
    c = settings.clearance_m
    if _holds(corridor.polygons, goal_bodies(goal, front, back, n, heading), c):
        return corridor
    room_m, h = room if room is not None else _goal_room(goal, obstacles, bounds, n, front, back, heading)
    if room_m < c:
        return corridor
    body = start_body_segment((goal[0], goal[1], h), front, back)
    one = dataclasses.replace(settings, corridor_max_segment_m=2.0 * (front + back))
    grown = decompose(body[::-1].copy(), obstacles, bounds, one, body).polygons
    if len(grown) != 1:  # the body segment was split (it cannot keep the clearance): leave the corridor
        return corridor
    g = grown[0]
    poly = CorridorPolygon(g.A, g.b, g.vertices, len(corridor.path) - 1)
    return Corridor((*corridor.polygons, poly), np.vstack([corridor.path, goal[None, :]]), corridor.prescribed)


def _goal_room(goal: np.ndarray, obs: ObstacleSet, bounds, headings: int, front: float, back: float,
               heading: float | None) -> tuple[float, float]:
    """Room (m) of the roomiest body at the goal over the :func:`candidate_headings`, and that heading."""
    room, k = _roomiest(goal_bodies(goal, front, back, headings, heading), obs, bounds)
    return room, float(candidate_headings(headings, heading)[k])


def goal_room(world, obs: ObstacleSet, settings: PlanningSettings, front: float, back: float) -> tuple[float, float]:
    """Room (m) the straight body has with its CoM on the world's goal, and at which heading (rad): the
    roomier end of the map's goal heading axis when it gives one, else the roomiest of the
    ``corridor_goal_headings`` headings (:func:`body_room`)."""
    return _goal_room(np.asarray(world.goal[:2], dtype=float), obs, world.bounds,
                      max(1, settings.corridor_goal_headings), front, back, world.goal_heading)


def room_summary(world, settings: PlanningSettings, front: float, back: float) -> str:
    """A line for ``cobra check-map``: how far the straight body keeps from the obstacles and map edges
    at the start (at its yaw) and at the goal (:func:`goal_room`); 0 where it touches or crosses an
    obstacle, negative where it reaches beyond a map edge."""
    obs = ObstacleSet.from_world(world)
    room, h = goal_room(world, obs, settings, front, back)
    at = "goal heading" if world.goal_heading is not None else f"roomiest heading {np.degrees(h):.0f} deg"
    s = body_clearance(start_body_segment(tuple(world.start), front, back), obs, world.bounds)
    return f"  body room  start {s:.3f} m (start yaw), goal {room:.3f} m ({at}); straight body to obstacles and edges"
