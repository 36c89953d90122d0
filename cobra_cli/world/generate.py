"""Generated map families for batch evaluation (``cobra generate-map``).

Eight families, each drawn from ``numpy.random.default_rng([seed, attempt])`` so that a seed always gives
the same map:

- ``clutter``: discs and boxes scattered on flat ground (the paper's setting), start-goal 1.5-3 m apart,
  the start left open for the 1.7 m body;
- ``corridor``: a straight walled corridor with the goal ahead along the body (the paper's experiment);
- ``room-turn``: a corridor into a room, out through a second corridor at 90 degrees;
- ``gap``: a wall with one gap a little longer than the body, start body parallel to the wall;

and four to measure body-aware planning on, kept only when the straight body as a rigid box can make
the trip (:mod:`cobra_cli.world.feasibility`, an SE(2) check with OMPL; ``check_body``):

- ``gap-wall``: a wall with a gap narrower than the body, the start body at an angle to the wall;
- ``corridor-entry``: a narrow corridor (0.34-0.5 m) entered from a room or from open ground, then a
  wide second leg at an angle, the goal in it;
- ``l-corridor``: an L-shaped corridor 1.0-1.2 m wide;
- ``slalom``: walls with openings on alternating sides.

The map is returned as the YAML text of the bundled format and validated with the map loader
(:func:`cobra_cli.world.mapfile.parse_map`) plus a connectivity test (start and goal joined by free space
of a family-specific clearance) and, where the family asks, the rigid-box check; an invalid draw is
retried with the next attempt number, at most ``max_attempts`` times, then
:class:`~cobra_cli.errors.InvalidInput` is raised. The rejected draws are counted (``GeneratedMap``,
the map's comment header). The name is ``<kind>-<difficulty>-s<seed:04d>``; the batch reads the family
from it (the loader refuses extra keys).
"""

from __future__ import annotations

import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import yaml
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient
from shapely.ops import unary_union

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput
from cobra_cli.io import write_text
from cobra_cli.world.feasibility import BodyCheck, BodyCheckSettings, body_path_exists
from cobra_cli.world.mapfile import BodyExtent, body_extent, parse_map
from cobra_cli.world.model import World

KINDS = ("clutter", "corridor", "room-turn", "gap", "gap-wall", "corridor-entry", "l-corridor", "slalom")
BODY_KINDS = ("gap-wall", "corridor-entry", "l-corridor", "slalom")  # the families made to measure body-aware planning
DIFFICULTIES = ("easy", "moderate", "hard")
Range = tuple[float, float]


@dataclass(frozen=True)
class ClutterLevel:
    count: int
    size_m: Range  # disc radius / box half side, m
    on_line_fraction: float  # share of obstacles drawn near the start-goal segment
    min_gap_m: float  # free distance kept between obstacles, m
    goal_bearing_spread_deg: float = 90.0  # goal direction within this of the body's sideways axis


@dataclass(frozen=True)
class ClutterSettings:
    size_m: float = 5.0
    start_goal_distance_m: Range = (1.5, 3.0)
    start_clear_radius_m: float = 1.0
    start_body_margin_m: float = 0.3
    goal_clear_radius_m: float = 0.4
    boundary_margin_m: float = 0.3
    connect_clearance_m: float = 0.25
    check_body: bool = False
    # when set, the straight body with its CoM on the goal keeps this distance from every obstacle and
    # the map edges at one of goal_body_headings headings at least (off: None)
    goal_body_margin_m: float | None = None
    goal_body_headings: int = 72
    levels: dict[str, ClutterLevel] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.goal_body_margin_m is not None and self.goal_body_margin_m < 0:
            raise InvalidInput(f"generate settings: clutter.goal_body_margin_m: must be >= 0 or null, got {self.goal_body_margin_m!r}")
        if self.goal_body_headings < 1:
            raise InvalidInput(f"generate settings: clutter.goal_body_headings: must be >= 1, got {self.goal_body_headings!r}")


@dataclass(frozen=True)
class CorridorLevel:
    width_m: Range
    travel_m: Range


@dataclass(frozen=True)
class CorridorSettings:
    size_m: float = 0.0
    end_margin_m: float = 0.2
    connect_clearance_m: float = 0.1
    check_body: bool = False
    levels: dict[str, CorridorLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class RoomTurnLevel:
    width_m: Range
    room_m: Range
    approach_m: Range
    goal_depth_m: Range


@dataclass(frozen=True)
class RoomTurnSettings:
    size_m: float = 0.0
    connect_clearance_m: float = 0.1
    check_body: bool = False
    tail_margin_m: float = 0.2  # free length behind the tail in the first corridor
    entry_fraction: Range = (0.3, 0.6)  # first corridor's axis above the room bottom, share of the room side
    wall_margin_m: float = 0.2  # corridor mouths at least this far from the room's corners
    exit_offset_m: Range = (0.2, 0.6)  # second corridor's wall from the room's far wall
    exit_length_m: float = 0.8  # second corridor's length beyond the goal
    levels: dict[str, RoomTurnLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class GapLevel:
    gap_extra_m: Range
    approach_m: Range
    beyond_m: Range
    offset_m: Range


@dataclass(frozen=True)
class GapSettings:
    size_m: float = 5.0
    connect_clearance_m: float = 0.1
    check_body: bool = False
    wall_min_m: float = 0.4  # shortest wall piece beside the gap
    edge_margin_m: float = 0.3  # start and goal at least this far inside the bounds
    levels: dict[str, GapLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class GapWallLevel:
    gap_m: Range  # gap width (narrower than the body: it must pass lengthwise)
    beyond_m: Range  # goal beyond the wall's far face
    offset_m: Range  # start CoM beside the gap centre, along the wall


@dataclass(frozen=True)
class GapWallSettings:
    size_m: float = 5.0
    connect_clearance_m: float = 0.15
    check_body: bool = True
    wall_min_m: float = 0.4
    start_angle_deg: Range = (30.0, 90.0)  # start body's angle to the wall
    start_clearance_m: Range = (0.15, 0.5)  # start box's nearest corner from the wall
    goal_dx_m: float = 0.3  # goal within this of the gap centre, along the wall
    levels: dict[str, GapWallLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class CorridorEntryLevel:
    width_m: Range  # narrow corridor's width
    length_m: Range  # narrow corridor's length
    turn_deg: Range  # the second leg's angle to the corridor
    turn_width_m: Range  # the second leg's width
    goal_depth_m: Range  # goal along the second leg from the corridor's axis


@dataclass(frozen=True)
class CorridorEntrySettings:
    connect_clearance_m: float = 0.15
    check_body: bool = True
    room_fraction: float = 0.5  # share of seeds entering from a room (the others from open ground)
    room_m: Range = (2.3, 2.7)  # room side
    entry_fraction: Range = (0.3, 0.7)  # corridor axis above the room bottom, share of the room side
    open_depth_m: Range = (2.6, 3.2)  # open ground in front of the corridor, along it
    open_width_m: Range = (3.0, 4.0)  # open ground across the corridor
    goal_beyond_m: float = 1.2  # second leg beyond the goal
    start_tries: int = 100
    levels: dict[str, CorridorEntryLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class LCorridorLevel:
    width_m: Range
    first_m: Range  # first leg, closed end to the corner's far wall
    goal_depth_m: Range  # goal in the second leg beyond the first leg's wall
    heading_dev_deg: float  # start heading off the first leg's axis


@dataclass(frozen=True)
class LCorridorSettings:
    connect_clearance_m: float = 0.15
    check_body: bool = True
    tail_room_m: Range = (0.05, 0.3)  # free length behind the start box in the first leg
    goal_beyond_m: float = 1.2  # second leg beyond the goal
    levels: dict[str, LCorridorLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class SlalomLevel:
    opening_m: Range
    width_m: Range  # field width across the walls
    spacing_m: Range  # wall to wall (centre lines)


@dataclass(frozen=True)
class SlalomSettings:
    connect_clearance_m: float = 0.15
    check_body: bool = True
    walls: int = 3
    start_m: Range = (1.2, 1.6)  # start CoM before the first wall
    goal_m: Range = (0.8, 1.2)  # goal after the last wall
    end_room_m: float = 1.1  # field beyond the start and the goal
    start_tries: int = 100
    levels: dict[str, SlalomLevel] = field(default_factory=dict)


@dataclass(frozen=True)
class SeedSettings:
    """Seed ranges of the generated benchmark maps (inclusive): ``tuning`` for choosing settings,
    ``held_out`` only for reporting them."""

    tuning: tuple[int, int] = (0, 49)
    held_out: tuple[int, int] = (1000, 1049)

    def seeds(self, which: str) -> range:
        lo, hi = getattr(self, which)
        return range(lo, hi + 1)


@dataclass(frozen=True)
class GenerateSettings:
    """Tunables of the map families (``configs/generate.yaml``)."""

    max_attempts: int = 25
    decimals: int = 3
    wall_thickness_m: float = 0.15
    clutter: ClutterSettings = field(default_factory=ClutterSettings)
    corridor: CorridorSettings = field(default_factory=CorridorSettings)
    room_turn: RoomTurnSettings = field(default_factory=RoomTurnSettings)
    gap: GapSettings = field(default_factory=GapSettings)
    gap_wall: GapWallSettings = field(default_factory=GapWallSettings)
    corridor_entry: CorridorEntrySettings = field(default_factory=CorridorEntrySettings)
    l_corridor: LCorridorSettings = field(default_factory=LCorridorSettings)
    slalom: SlalomSettings = field(default_factory=SlalomSettings)
    body_check: BodyCheckSettings = field(default_factory=BodyCheckSettings)
    seeds: SeedSettings = field(default_factory=SeedSettings)


def load_generate_settings(path: str | os.PathLike[str] | None = None) -> GenerateSettings:
    return load_settings(GenerateSettings, "generate", path)


@dataclass(frozen=True)
class GeneratedMap:
    """One generated map: its YAML ``text`` (bundled format), the validated ``world``, and how it was drawn
    (``attempt`` = how many invalid draws were skipped before it)."""

    name: str
    kind: str
    difficulty: str
    seed: int
    attempt: int
    text: str
    world: World
    body_rejects: int = 0  # draws of the attempts refused by the rigid-box check
    body_check: BodyCheck | None = None  # the accepted map's check (None: the family skips it)
    seconds: float = 0.0  # wall time of the whole generation

    @property
    def rejected(self) -> int:
        """Draws refused before this one (any reason)."""
        return self.attempt


class _Reject(Exception):
    """An invalid draw: retried with the next attempt number."""


# ------------------------------------------------------------------------------------------------------
# geometry helpers


def _box(cx: float, cy: float, w: float, h: float, yaw: float = 0.0) -> dict[str, Any]:
    return {"box": {"center": [cx, cy], "size": [w, h], "yaw": yaw}}


def _geometry(obs: dict[str, Any]) -> BaseGeometry:
    if "circle" in obs:
        c = obs["circle"]
        return Point(c["center"]).buffer(c["radius"], quad_segs=16)
    if "polygon" in obs:
        return Polygon(obs["polygon"])
    b = obs["box"]
    (cx, cy), (w, h) = b["center"], b["size"]
    g = box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
    return affinity.rotate(g, b.get("yaw", 0.0), origin=(cx, cy), use_radians=True)


def _body_segment(start: tuple[float, float, float], ext: BodyExtent) -> LineString:
    x, y, yaw = start
    c, s = math.cos(yaw), math.sin(yaw)
    return LineString([(x + ext.front * c, y + ext.front * s), (x - ext.back * c, y - ext.back * s)])


def _connected(bounds, obstacles: list[dict], a, b, clearance: float) -> bool:
    """Whether points a and b lie in one piece of the free space shrunk by ``clearance``."""
    free = box(*bounds).buffer(-clearance, join_style="mitre")
    if obstacles:
        free = free.difference(unary_union([_geometry(o) for o in obstacles]).buffer(clearance))
    pa, pb = Point(a), Point(b)
    for piece in getattr(free, "geoms", [free]):
        if piece.covers(pa):
            return bool(piece.covers(pb))
    return False


def _complement_boxes(bounds, free_rects: list[tuple[float, float, float, float]]) -> list[dict]:
    """The bounds minus a union of axis-aligned free rectangles, as axis-aligned boxes (row bands merged)."""
    xs = sorted({bounds[0], bounds[2], *(r[0] for r in free_rects), *(r[2] for r in free_rects)})
    ys = sorted({bounds[1], bounds[3], *(r[1] for r in free_rects), *(r[3] for r in free_rects)})
    xs = [x for x in xs if bounds[0] <= x <= bounds[2]]
    ys = [y for y in ys if bounds[1] <= y <= bounds[3]]

    def is_free(x: float, y: float) -> bool:
        return any(r[0] < x < r[2] and r[1] < y < r[3] for r in free_rects)

    runs: list[list[float]] = []  # [x0, x1, y0, y1]
    for y0, y1 in zip(ys[:-1], ys[1:], strict=True):
        ym = 0.5 * (y0 + y1)
        row: list[list[float]] = []
        for x0, x1 in zip(xs[:-1], xs[1:], strict=True):
            if is_free(0.5 * (x0 + x1), ym):
                continue
            if row and math.isclose(row[-1][1], x0):
                row[-1][1] = x1
            else:
                row.append([x0, x1, y0, y1])
        for r in row:  # merge with an identical run of the band below
            below = next(
                (
                    q
                    for q in runs
                    if math.isclose(q[0], r[0]) and math.isclose(q[1], r[1]) and math.isclose(q[3], r[2])
                ),
                None,
            )
            if below is not None:
                below[3] = r[3]
            else:
                runs.append(r)
    return [_box(0.5 * (x0 + x1), 0.5 * (y0 + y1), x1 - x0, y1 - y0) for x0, x1, y0, y1 in runs]


def _rotate_map(m: dict[str, Any], quarter_turns: int) -> dict[str, Any]:
    """Rotate a map (bounds, start, goal, boxes) about the origin by a multiple of 90 degrees."""
    k = quarter_turns % 4
    if k == 0:
        return m
    ang = k * math.pi / 2
    c, s = round(math.cos(ang)), round(math.sin(ang))

    def rot(p):
        return [c * p[0] - s * p[1], s * p[0] + c * p[1]]

    xmin, ymin, xmax, ymax = m["bounds"]
    corners = [rot(p) for p in ((xmin, ymin), (xmax, ymax))]
    out = dict(m)
    out["bounds"] = [
        min(corners[0][0], corners[1][0]),
        min(corners[0][1], corners[1][1]),
        max(corners[0][0], corners[1][0]),
        max(corners[0][1], corners[1][1]),
    ]
    sx, sy, syaw = m["start"]
    out["start"] = [*rot((sx, sy)), math.atan2(math.sin(syaw + ang), math.cos(syaw + ang))]
    out["goal"] = rot(m["goal"])
    obs = []
    for o in m["obstacles"]:
        b = o["box"]
        w, h = b["size"]
        if k % 2:
            w, h = h, w
        obs.append(_box(*rot(b["center"]), w, h, b.get("yaw", 0.0)))
    out["obstacles"] = obs
    return out


def _u(rng: np.random.Generator, r: Range) -> float:
    lo, hi = r
    return float(lo) if hi <= lo else float(rng.uniform(lo, hi))


def _goal_bodies(st: ClutterSettings, bounds, goal: tuple[float, float], ext: BodyExtent) -> list[LineString] | None:
    """With ``goal_body_margin_m`` set, the straight bodies with their CoM on ``goal`` at the
    ``goal_body_headings`` headings (over the full turn: head and tail are at different distances from
    the CoM) that keep the margin from the map edges; None when the option is off. Raises _Reject when
    no heading keeps it."""
    if st.goal_body_margin_m is None:
        return None
    xmin, ymin, xmax, ymax = bounds
    m = st.goal_body_margin_m
    bodies = []
    for h in np.linspace(0.0, 2.0 * math.pi, st.goal_body_headings, endpoint=False):
        b = _body_segment((goal[0], goal[1], float(h)), ext)
        x0, y0, x1, y1 = b.bounds
        if min(x0 - xmin, y0 - ymin, xmax - x1, ymax - y1) >= m:
            bodies.append(b)
    if not bodies:
        raise _Reject("the goal body reaches within goal_body_margin_m of an edge at every heading")
    return bodies


# ------------------------------------------------------------------------------------------------------
# families (each returns a map mapping without the name, or raises _Reject)


def _clutter(rng, st: ClutterSettings, level: ClutterLevel, size: float, ext: BodyExtent) -> dict[str, Any]:
    half = size / 2
    bounds = [-half, -half, half, half]
    r_start = max(st.start_clear_radius_m, max(ext.front, ext.back) + 0.1)
    if size < 2 * r_start + 0.5:
        raise InvalidInput(
            f"--size: a clutter map must be at least {2 * r_start + 0.5:.2f} m wide, got {size:g}"
        )
    sx, sy = (float(v) for v in rng.uniform(-half + r_start, half - r_start, size=2))
    syaw = float(rng.uniform(-math.pi, math.pi))
    start = (sx, sy, syaw)
    m = st.boundary_margin_m
    for _ in range(200):
        d = _u(rng, st.start_goal_distance_m)
        # sidewinding moves the body sideways (~0.2 m/s), crawling along it is ~10x slower: the goal
        # bearing is drawn around the start body's sideways axis (either side)
        side = math.pi / 2 if rng.uniform() < 0.5 else -math.pi / 2
        spread = math.radians(level.goal_bearing_spread_deg)
        a = syaw + side + float(rng.uniform(-spread, spread))
        gx, gy = sx + d * math.cos(a), sy + d * math.sin(a)
        if -half + m < gx < half - m and -half + m < gy < half - m:
            break
    else:
        raise _Reject("no goal inside the bounds")
    body = _body_segment(start, ext)
    goal_bodies = _goal_bodies(st, bounds, (gx, gy), ext)
    p_start, p_goal = Point(sx, sy), Point(gx, gy)
    seg = LineString([(sx, sy), (gx, gy)])
    inner = box(*bounds)
    placed: list[tuple[dict, BaseGeometry]] = []
    for _ in range(level.count):
        for _try in range(60):
            if rng.uniform() < level.on_line_fraction:
                p = seg.interpolate(float(rng.uniform(0.2, 0.8)), normalized=True)
                cx, cy = p.x + rng.normal(0.0, 0.25), p.y + rng.normal(0.0, 0.25)
            else:
                cx, cy = rng.uniform(-half, half, size=2)
            r = _u(rng, level.size_m)
            if rng.uniform() < 0.5:
                obs = {"circle": {"center": [float(cx), float(cy)], "radius": r}}
            else:
                w, h = 2 * r, 2 * _u(rng, level.size_m)
                obs = _box(float(cx), float(cy), w, h, float(rng.uniform(-math.pi / 2, math.pi / 2)))
            g = _geometry(obs)
            if (
                not inner.contains(g)
                or g.distance(p_start) < st.start_clear_radius_m
                or g.distance(body) < st.start_body_margin_m
                or g.distance(p_goal) < st.goal_clear_radius_m
                or any(g.distance(q) < level.min_gap_m for _, q in placed)
            ):
                continue
            if goal_bodies is not None:
                room = [b for b in goal_bodies if g.distance(b) >= st.goal_body_margin_m]
                if not room:  # this obstacle would leave the goal body no heading with the margin
                    continue
                goal_bodies = room
            placed.append((obs, g))
            break
    obstacles = [o for o, _ in placed]
    if not _connected(bounds, obstacles, (sx, sy), (gx, gy), st.connect_clearance_m):
        raise _Reject("goal not reachable with the connectivity clearance")
    return {"bounds": bounds, "start": list(start), "goal": [gx, gy], "obstacles": obstacles}


def _corridor(rng, st: CorridorSettings, level: CorridorLevel, size: float | None, ext: BodyExtent, t: float):
    w = _u(rng, level.width_m)
    travel = _u(rng, level.travel_m)
    need = st.end_margin_m + ext.back + travel + ext.front + st.end_margin_m
    length = size if size else need
    if length < need - 1e-9:
        raise InvalidInput(
            f"--size: the corridor must be at least {need:.2f} m long for its travel, got {length:g}"
        )
    sx = st.end_margin_m + ext.back
    m = {
        "bounds": [0.0, -w / 2 - t, length, w / 2 + t],
        "start": [sx, 0.0, 0.0],
        "goal": [sx + travel, 0.0],
        "obstacles": [
            _box(length / 2, w / 2 + t / 2, length, t),
            _box(length / 2, -w / 2 - t / 2, length, t),
        ],
    }
    m = _rotate_map(m, int(rng.integers(4)))
    return m


def _room_turn(
    rng, st: RoomTurnSettings, level: RoomTurnLevel, size: float | None, ext: BodyExtent, t: float
):
    w = _u(rng, level.width_m)
    room = size if size else _u(rng, level.room_m)
    need = 2 * max(ext.front, ext.back) + 0.2  # the body turning about its CoM sweeps a disc this wide
    if room < need:
        raise InvalidInput(
            f"--size: the room must be at least {need:.2f} m wide to turn the body, got {room:g}"
        )
    approach = _u(rng, level.approach_m)
    depth = _u(rng, level.goal_depth_m)
    c1 = approach + ext.front + ext.back + st.tail_margin_m  # first corridor's length
    y0 = -_u(rng, st.entry_fraction) * room  # room bottom; the first corridor's axis is y = 0
    y0 = min(y0, -w / 2 - st.wall_margin_m)
    y0 = max(y0, w / 2 + st.wall_margin_m - room)
    x2 = room - w / 2 - _u(rng, st.exit_offset_m)  # second corridor's centre line
    c2 = depth + st.exit_length_m
    top = y0 + room
    bounds = [-c1, y0 - t, room + t, top + c2]
    free = [(-c1, -w / 2, 0.0, w / 2), (0.0, y0, room, top), (x2 - w / 2, top, x2 + w / 2, top + c2)]
    m = {
        "bounds": bounds,
        "start": [-approach - ext.front, 0.0, 0.0],
        "goal": [x2, top + depth],
        "obstacles": _complement_boxes(bounds, free),
    }
    return _rotate_map(m, int(rng.integers(4)))


def _gap(rng, st: GapSettings, level: GapLevel, size: float, ext: BodyExtent, t: float):
    half = size / 2
    gw = ext.length + _u(rng, level.gap_extra_m)
    offset = _u(rng, level.offset_m) * (1 if rng.uniform() < 0.5 else -1)
    need = gw + 2 * abs(offset) + 2 * st.wall_min_m + 0.2
    if size < need:
        raise InvalidInput(f"--size: a gap map must be at least {need:.2f} m wide, got {size:g}")
    lo, hi = -half + st.wall_min_m + gw / 2 + abs(offset), half - st.wall_min_m - gw / 2 - abs(offset)
    xc = float(rng.uniform(lo, hi)) if hi > lo else 0.0
    approach = _u(rng, level.approach_m)
    beyond = _u(rng, level.beyond_m)
    yaw = 0.0 if rng.uniform() < 0.5 else math.pi
    # the straight body's middle on the gap centre (minus the offset); the middle is (front - back) / 2
    # ahead of the CoM along the heading
    com_to_mid = (ext.front - ext.back) / 2 * math.cos(yaw)
    sx = xc - offset - com_to_mid
    if approach > half - st.edge_margin_m or beyond > half - st.edge_margin_m:
        raise InvalidInput(
            f"--size: a gap map of {size:g} m is too small for the approach and goal distances"
        )
    m = {
        "bounds": [-half, -half, half, half],
        "start": [sx, -approach, yaw],
        "goal": [xc, beyond],
        "obstacles": [
            _box((-half + xc - gw / 2) / 2, 0.0, xc - gw / 2 + half, t),
            _box((xc + gw / 2 + half) / 2, 0.0, half - xc - gw / 2, t),
        ],
    }
    return _rotate_map(m, int(rng.integers(4)))


def _box_polygon(ext: BodyExtent, bc: BodyCheckSettings, pose, grow: float = 0.0) -> BaseGeometry:
    """The rigid box of the body check at ``pose`` (x, y, yaw), grown by ``grow``."""
    m = bc.end_margin_m + grow
    hw = bc.half_width_m + grow
    local = np.array([[ext.front + m, -hw], [ext.front + m, hw], [-ext.back - m, hw], [-ext.back - m, -hw]])
    c, s_ = math.cos(pose[2]), math.sin(pose[2])
    return Polygon(local @ np.array([[c, s_], [-s_, c]]) + (pose[0], pose[1]))


def _solid_polygons(bounds, free: BaseGeometry, decimals: int) -> list[dict]:
    """The bounds minus the free region, as polygon obstacles without holes (a piece with a hole is cut
    in two through the hole), on the output grid so that the written map is what was built."""
    solid = shapely.set_precision(box(*bounds).difference(free), 10.0**-decimals)
    pieces = [g for g in getattr(solid, "geoms", [solid]) if isinstance(g, Polygon)]
    out: list[Polygon] = []
    while pieces:
        g = pieces.pop()
        if g.is_empty or g.area < 1e-6:
            continue
        if not g.interiors:
            out.append(g)
            continue
        hx = Polygon(g.interiors[0]).centroid.x
        x0, y0, x1, y1 = g.bounds
        halves = [box(x0 - 1, y0 - 1, hx, y1 + 1), box(hx, y0 - 1, x1 + 1, y1 + 1)]
        for h in halves:
            part = shapely.set_precision(g.intersection(h), 10.0**-decimals)
            pieces.extend(q for q in getattr(part, "geoms", [part]) if isinstance(q, Polygon))
    obs = []
    for g in out:
        g = orient(g.simplify(0.0), 1.0)
        obs.append({"polygon": [[float(x), float(y)] for x, y in g.exterior.coords[:-1]]})
    return obs


def _rotate_free(geoms: dict[str, Any], points: dict[str, Any], k: int):
    """Rotate shapely geometries and poses/points about the origin by k quarter turns."""
    ang = (k % 4) * math.pi / 2
    g2 = {n: affinity.rotate(g, ang, origin=(0, 0), use_radians=True) for n, g in geoms.items()}
    c, s_ = round(math.cos(ang)), round(math.sin(ang))

    def rot(p):
        q = [c * p[0] - s_ * p[1], s_ * p[0] + c * p[1]]
        return q + [math.atan2(math.sin(p[2] + ang), math.cos(p[2] + ang))] if len(p) == 3 else q

    p2 = {n: ([rot(v) for v in p] if n == "_via" else rot(p)) for n, p in points.items()}
    return g2, p2


def _gap_wall(rng, st: GapWallSettings, level: GapWallLevel, size: float, ext: BodyExtent, bc, t: float):
    half = size / 2
    g = _u(rng, level.gap_m)
    need = g + 2 * st.wall_min_m + 0.2
    if size < need:
        raise InvalidInput(f"--size: a gap-wall map must be at least {need:.2f} m wide, got {size:g}")
    xc = float(rng.uniform(-half + st.wall_min_m + g / 2, half - st.wall_min_m - g / 2))
    # the start body at an angle to the wall (not parallel), either end toward it
    alpha = math.radians(_u(rng, st.start_angle_deg)) * (1 if rng.uniform() < 0.5 else -1)
    yaw = alpha + (0.0 if rng.uniform() < 0.5 else math.pi)
    sx = xc + _u(rng, level.offset_m) * (1 if rng.uniform() < 0.5 else -1)
    top = float(np.max(np.asarray(_box_polygon(ext, bc, (0.0, 0.0, yaw)).exterior.coords)[:, 1]))
    sy = -t / 2 - top - _u(rng, st.start_clearance_m)
    gx = xc + float(rng.uniform(-st.goal_dx_m, st.goal_dx_m))
    gy = t / 2 + _u(rng, level.beyond_m)
    if not (box(-half, -half, half, half).contains(_box_polygon(ext, bc, (sx, sy, yaw), 0.05)) and gy < half - 0.2):
        raise _Reject("the start box or the goal leaves the bounds")
    m = {
        "bounds": [-half, -half, half, half],
        "start": [sx, sy, yaw],
        "goal": [gx, gy],
        "obstacles": [
            _box((-half + xc - g / 2) / 2, 0.0, xc - g / 2 + half, t),
            _box((xc + g / 2 + half) / 2, 0.0, half - xc - g / 2, t),
        ],
    }
    return _rotate_map(m, int(rng.integers(4)))


def _corridor_entry(rng, st: CorridorEntrySettings, level: CorridorEntryLevel, ext: BodyExtent, bc, t: float, decimals: int):
    # local frame: the narrow corridor along +x from its mouth at x = 0 to x = n
    w = _u(rng, level.width_m)
    n = _u(rng, level.length_m)
    room = rng.uniform() < st.room_fraction
    box_front = ext.front + bc.end_margin_m
    box_back = ext.back + bc.end_margin_m
    if room:
        side = _u(rng, st.room_m)
        y0 = -_u(rng, st.entry_fraction) * side
        y0 = min(max(y0, w / 2 + 0.2 - side), -w / 2 - 0.2)
        entry = box(-side, y0, 0.0, y0 + side)
    else:
        depth, across = _u(rng, st.open_depth_m), _u(rng, st.open_width_m)
        y0 = -float(rng.uniform(0.3, 0.7)) * across
        entry = box(-depth, y0, 0.0, y0 + across)
    theta = math.radians(_u(rng, level.turn_deg)) * (1 if rng.uniform() < 0.5 else -1)
    w2 = _u(rng, level.turn_width_m)
    depth2 = _u(rng, level.goal_depth_m)
    u = (math.cos(theta), math.sin(theta))
    leg2_len = depth2 + st.goal_beyond_m
    # the second leg: its centre line from w2/2 behind the corner point C to leg2_len past it; C is
    # placed so that the corridor's axis enters the second leg at x = n
    rect = Polygon([(-w2 / 2, -w2 / 2), (leg2_len, -w2 / 2), (leg2_len, w2 / 2), (-w2 / 2, w2 / 2)])
    rect = affinity.rotate(rect, theta, origin=(0, 0), use_radians=True)
    inside = rect.intersection(LineString([(0.0, 0.0), (-10.0, 0.0)]))
    cx = n + float(inside.length)
    leg2 = affinity.translate(rect, cx, 0.0)
    leg1 = box(-0.01, -w / 2, cx, w / 2)
    goal = (cx + depth2 * u[0], depth2 * u[1])
    # the start: a random pose whose box (with a margin) lies in the entry region
    for _ in range(st.start_tries):
        x0, ey0, x1, ey1 = entry.bounds
        pose = (float(rng.uniform(x0, x1)), float(rng.uniform(ey0, ey1)), float(rng.uniform(-math.pi, math.pi)))
        if entry.contains(_box_polygon(ext, bc, pose, 0.05)):
            break
    else:
        raise _Reject("no start pose fits the entry region")
    via = [(-box_front - 0.03, 0.0, 0.0)]  # head first into the mouth, the box still outside
    # the box on the axis just past the narrow part (the second leg's edge may cross the corridor aslant)
    grow = 0.5 * bc.step_m + 0.005
    region = unary_union([entry, leg1, leg2])
    past = next(
        (
            (float(x), 0.0, 0.0)
            for x in n + box_back + np.arange(0.0, 0.8, 0.02)
            if region.contains(_box_polygon(ext, bc, (float(x), 0.0, 0.0), grow))
        ),
        None,
    )
    if past is None:
        # it would have to turn with its tail still in the corridor, which leaves it a few cm
        raise _Reject("the box cannot leave the corridor straight into the second leg")
    via.append(past)
    free = unary_union([entry, leg1, leg2])
    xmin, ymin, xmax, ymax = free.bounds
    bounds = box(xmin - t, ymin - t, xmax + t, ymax + t)
    if not room:  # open ground: all of the map before the wall face, to the map's edges
        free = free.union(box(xmin - t, ymin - t, 0.0, ymax + t))
    k = int(rng.integers(4))
    geoms, pts = _rotate_free({"free": free, "bounds": bounds}, {"start": pose, "goal": goal, "_via": via}, k)
    bounds = [float(v) for v in geoms["bounds"].bounds]
    return {
        "bounds": bounds,
        "start": list(pts["start"]),
        "goal": pts["goal"],
        "obstacles": _solid_polygons(bounds, geoms["free"], decimals),
        "_via": pts["_via"],
        "_variant": "room" if room else "open ground",
    }


def _l_corridor(rng, st: LCorridorSettings, level: LCorridorLevel, ext: BodyExtent, bc, t: float):
    w = _u(rng, level.width_m)
    first = _u(rng, level.first_m)
    depth = _u(rng, level.goal_depth_m)
    second = depth + st.goal_beyond_m
    box_front = ext.front + bc.end_margin_m
    box_back = ext.back + bc.end_margin_m
    # first leg along +x (closed end at x = 0), second leg up along +y at its far end
    free = [(0.0, -w / 2, first, w / 2), (first - w, w / 2 - 0.01, first, w / 2 + second)]
    head_first = rng.uniform() < 0.5
    dev = math.radians(float(rng.uniform(-level.heading_dev_deg, level.heading_dev_deg)))
    yaw = dev if head_first else math.pi + dev
    behind = box_back if head_first else box_front  # box length behind the CoM, toward the closed end
    sx = behind * abs(math.cos(dev)) + bc.half_width_m * abs(math.sin(dev)) + _u(rng, st.tail_room_m)
    start = [sx, float(rng.uniform(-0.1, 0.1)) * w, yaw]
    goal = [first - w / 2 + float(rng.uniform(-0.15, 0.15)) * w, w / 2 + depth]
    bounds = [-t, -w / 2 - t, first + t, w / 2 + second + t]
    if not box(0.0, -w / 2, first, w / 2).contains(_box_polygon(ext, bc, start, 0.03)):
        raise _Reject("the start box does not fit the first leg")
    m = {"bounds": bounds, "start": start, "goal": goal, "obstacles": _complement_boxes(bounds, free)}
    if rng.uniform() < 0.5:  # turn right instead: mirror y
        m = _mirror_y(m)
    return _rotate_map(m, int(rng.integers(4)))


def _mirror_y(m: dict[str, Any]) -> dict[str, Any]:
    xmin, ymin, xmax, ymax = m["bounds"]
    out = dict(m)
    out["bounds"] = [xmin, -ymax, xmax, -ymin]
    sx, sy, syaw = m["start"]
    out["start"] = [sx, -sy, -syaw]
    out["goal"] = [m["goal"][0], -m["goal"][1]]
    out["obstacles"] = [
        _box(o["box"]["center"][0], -o["box"]["center"][1], *o["box"]["size"], -o["box"].get("yaw", 0.0))
        for o in m["obstacles"]
    ]
    return out


def _slalom(rng, st: SlalomSettings, level: SlalomLevel, ext: BodyExtent, bc, t: float):
    width = _u(rng, level.width_m)
    left = rng.uniform() < 0.5  # the first wall's opening on the left (x = 0) side
    obstacles = []
    y = 0.0
    walls = []
    for i in range(st.walls):
        o = _u(rng, level.opening_m)
        if i:
            y += _u(rng, level.spacing_m)
        walls.append(y)
        on_left = left if i % 2 == 0 else not left
        x0, x1 = (o, width) if on_left else (0.0, width - o)
        obstacles.append(_box((x0 + x1) / 2, y, x1 - x0, t))
    sy = -_u(rng, st.start_m)
    gy = walls[-1] + _u(rng, st.goal_m)
    bounds = [0.0, sy - st.end_room_m, width, gy + st.end_room_m]
    below = box(0.0, bounds[1], width, -t / 2)
    for _ in range(st.start_tries):
        pose = (float(rng.uniform(0.0, width)), sy, float(rng.uniform(-math.pi, math.pi)))
        if below.contains(_box_polygon(ext, bc, pose, 0.05)):
            break
    else:
        raise _Reject("no start pose fits before the first wall")
    goal = [float(rng.uniform(0.3, width - 0.3)), gy]
    m = {"bounds": bounds, "start": list(pose), "goal": goal, "obstacles": obstacles}
    return _rotate_map(m, int(rng.integers(4)))


# ------------------------------------------------------------------------------------------------------


def _round(obj: Any, decimals: int) -> Any:
    if isinstance(obj, dict):
        return {k: _round(v, decimals) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_round(v, decimals) for v in obj]
    if isinstance(obj, (float, np.floating)):
        v = round(float(obj), decimals)
        return 0.0 if v == 0 else v
    return obj


def map_text(data: dict[str, Any], comment: str = "") -> str:
    """YAML text of a map mapping in the bundled format (one obstacle per line, points as flow lists)."""

    def flow(v: Any) -> str:
        return yaml.safe_dump(v, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()

    lines = [f"# {line}" for line in comment.splitlines()]
    for key, value in data.items():
        if key == "obstacles":
            lines.append("obstacles:" if value else "obstacles: []")
            for o in value:
                ((kind, spec),) = o.items()
                lines.append(f"  - {kind}: {flow(spec)}")
        else:
            lines.append(f"{key}: {flow(value)}")
    return "\n".join(lines) + "\n"


FAMILY_RE = re.compile(r"^(?P<family>.+)-s\d+$")


def family_of(name: str) -> str:
    """Map family from a map name: ``clutter-moderate-s0007`` -> ``clutter-moderate``; other names are
    their own family."""
    m = FAMILY_RE.match(name)
    return m.group("family") if m else name


def generate_map(
    kind: str,
    seed: int,
    *,
    size: float | None = None,
    difficulty: str = "moderate",
    settings: GenerateSettings,
    world_settings,
) -> GeneratedMap:
    """Draw a valid map of family ``kind`` from ``seed`` (same arguments, same text).

    ``size`` overrides the family's characteristic size (clutter, gap and gap-wall: square side;
    corridor: corridor length; room-turn: room side; corridor-entry, l-corridor, slalom: none), m.
    Families with ``check_body`` keep a draw only when the rigid box of ``body_check`` can make the
    trip (:func:`cobra_cli.world.feasibility.body_path_exists`). Raises InvalidInput for bad arguments
    or when ``max_attempts`` draws were all invalid. ``settings``: GenerateSettings (configs/generate.yaml) and
    ``world_settings`` (WorldSettings, the maps' validation), built by the caller.
    """
    t_start = time.monotonic()
    st = settings
    if kind not in KINDS:
        raise InvalidInput(f"--kind: unknown family {kind!r}; valid: {', '.join(KINDS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInput(f"--seed: expected an integer >= 0, got {seed!r}")
    if size is not None and (not math.isfinite(size) or size <= 0):
        raise InvalidInput(f"--size: expected a positive number of metres, got {size!r}")
    fam = {
        "clutter": st.clutter,
        "corridor": st.corridor,
        "room-turn": st.room_turn,
        "gap": st.gap,
        "gap-wall": st.gap_wall,
        "corridor-entry": st.corridor_entry,
        "l-corridor": st.l_corridor,
        "slalom": st.slalom,
    }[kind]
    if size is not None and kind in ("corridor-entry", "l-corridor", "slalom"):
        raise InvalidInput(f"--size: the {kind} family has no size to set")
    if difficulty not in fam.levels:
        raise InvalidInput(
            f"--difficulty: unknown level {difficulty!r} for {kind}; valid: {', '.join(fam.levels) or 'none configured'}"
        )
    level = fam.levels[difficulty]
    ext = body_extent()
    bc = st.body_check
    name = f"{kind}-{difficulty}-s{int(seed):04d}"
    t = st.wall_thickness_m
    reasons: list[str] = []
    body_rejects = 0
    for attempt in range(st.max_attempts):
        rng = np.random.default_rng([int(seed), attempt])
        try:
            if kind == "clutter":
                data = _clutter(rng, st.clutter, level, size or st.clutter.size_m, ext)
            elif kind == "corridor":
                data = _corridor(rng, st.corridor, level, size or st.corridor.size_m or None, ext, t)
            elif kind == "room-turn":
                data = _room_turn(rng, st.room_turn, level, size or st.room_turn.size_m or None, ext, t)
            elif kind == "gap":
                data = _gap(rng, st.gap, level, size or st.gap.size_m, ext, t)
            elif kind == "gap-wall":
                data = _gap_wall(rng, st.gap_wall, level, size or st.gap_wall.size_m, ext, bc, t)
            elif kind == "corridor-entry":
                data = _corridor_entry(rng, st.corridor_entry, level, ext, bc, t, st.decimals)
            elif kind == "l-corridor":
                data = _l_corridor(rng, st.l_corridor, level, ext, bc, t)
            else:
                data = _slalom(rng, st.slalom, level, ext, bc, t)
        except _Reject as exc:
            reasons.append(str(exc))
            continue
        via = data.pop("_via", ())
        variant = data.pop("_variant", None)
        yaw = data["start"][2]
        data = _round({"name": name, **data}, st.decimals)
        data["start"][2] = round(float(yaw), 6)  # headings finer than positions: a 1.7 m body amplifies them
        if not _connected(
            data["bounds"], data["obstacles"], data["start"][:2], data["goal"], fam.connect_clearance_m
        ):
            reasons.append("goal not reachable with the connectivity clearance")
            continue
        try:
            world = parse_map(map_text(data), f"{name}.yaml", settings=world_settings)
        except InvalidInput as exc:
            reasons.append(str(exc))
            continue
        check = None
        if fam.check_body:
            check = body_path_exists(world, bc, ext, via=via)
            if not check.found:
                body_rejects += 1
                reasons.append(f"rigid-box check: {check.reason}")
                continue
        comment = (
            f"Generated by `cobra generate-map --kind {kind} --seed {seed} --difficulty {difficulty}"
            f"{f' --size {size:g}' if size else ''}` (attempt {attempt})."
        )
        if variant:
            comment += f" Entered from {variant}."
        if kind == "clutter" and st.clutter.goal_body_margin_m is not None:
            comment += f" Settings: clutter.goal_body_margin_m {st.clutter.goal_body_margin_m:g}."
        if check is not None:
            box_w = 2 * bc.half_width_m
            box_l = ext.length + 2 * bc.end_margin_m
            comment += (
                f"\nRigid-box check ({box_l:.2f} m x {box_w:.2f} m, OMPL RRTConnect in SE(2)): path found in"
                f" {check.iterations} iterations; {attempt} rejected draws before this one, {body_rejects} of them"
                " by the box check."
            )
        text = map_text(data, comment)
        world = parse_map(text, f"{name}.yaml", settings=world_settings)
        return GeneratedMap(
            name, kind, difficulty, int(seed), attempt, text, world, body_rejects, check, time.monotonic() - t_start
        )
    last = reasons[-1] if reasons else "no draw"
    raise InvalidInput(
        f"{kind} seed {seed}: no valid map in {st.max_attempts} attempts ({body_rejects} refused by the"
        f" rigid-box check; last: {last})"
    )


def generation_summary(maps: list[GeneratedMap]) -> str:
    """One line per family: maps, rejected draws (all, by the box check), box-check iterations and the
    generation time per map."""
    lines = []
    fams: dict[str, list[GeneratedMap]] = {}
    for gm in maps:
        fams.setdefault(f"{gm.kind}-{gm.difficulty}", []).append(gm)
    for fam, ms in fams.items():
        secs = np.array([m.seconds for m in ms])
        rej = sum(m.rejected for m in ms)
        box_rej = sum(m.body_rejects for m in ms)
        checked = [m.body_check.iterations for m in ms if m.body_check is not None]
        its = f", box path in median {np.median(checked):.0f} / max {max(checked)} iterations" if checked else ""
        lines.append(
            f"{fam}: {len(ms)} maps, {rej} rejected draws ({box_rej} by the rigid-box check; most for one map"
            f" {max(m.rejected for m in ms)}){its}; {np.median(secs):.2f} s median, {secs.max():.2f} s max per map"
        )
    return "\n".join(lines)


def write_generated(gm: GeneratedMap, path: str | os.PathLike[str]) -> Path:
    """Write the map's YAML atomically."""
    return write_text(path, gm.text)


__all__ = [
    "BODY_KINDS",
    "DIFFICULTIES",
    "KINDS",
    "GenerateSettings",
    "GeneratedMap",
    "family_of",
    "generate_map",
    "generation_summary",
    "load_generate_settings",
    "map_text",
    "write_generated",
]
