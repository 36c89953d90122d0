"""Generated map families for batch evaluation (``cobra generate-map``).

Four families, each drawn from ``numpy.random.default_rng([seed, attempt])`` so that a seed always gives
the same map:

- ``clutter``: discs and boxes scattered on flat ground (the paper's setting), start-goal 1.5-3 m apart,
  the start left open for the 1.7 m body;
- ``corridor``: a straight walled corridor with the goal ahead along the body (the paper's experiment);
- ``room-turn``: a corridor into a room, out through a second corridor at 90 degrees;
- ``gap``: a wall with one gap a little longer than the body, start body parallel to the wall.

The map is returned as the YAML text of the bundled format (issue 2) and validated with the map loader
(:func:`cobra_cli.world.mapfile.parse_map`) plus a connectivity test (start and goal joined by free space
of a family-specific clearance); an invalid draw is retried with the next attempt number, at most
``max_attempts`` times, then :class:`~cobra_cli.errors.InvalidInput` is raised. The name is
``<kind>-<difficulty>-s<seed:04d>``; the batch reads the family from it (the loader refuses extra keys).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from shapely import affinity
from shapely.geometry import LineString, Point, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput
from cobra_cli.io import write_text
from cobra_cli.world.mapfile import BodyExtent, body_extent, parse_map
from cobra_cli.world.model import World

KINDS = ("clutter", "corridor", "room-turn", "gap")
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
    wall_min_m: float = 0.4  # shortest wall piece beside the gap
    edge_margin_m: float = 0.3  # start and goal at least this far inside the bounds
    levels: dict[str, GapLevel] = field(default_factory=dict)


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
    settings: GenerateSettings | None = None,
) -> GeneratedMap:
    """Draw a valid map of family ``kind`` from ``seed`` (same arguments, same text).

    ``size`` overrides the family's characteristic size (clutter and gap: square side; corridor:
    corridor length; room-turn: room side), m. Raises InvalidInput for bad arguments or when
    ``max_attempts`` draws were all invalid.
    """
    st = settings or load_generate_settings()
    if kind not in KINDS:
        raise InvalidInput(f"--kind: unknown family {kind!r}; valid: {', '.join(KINDS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInput(f"--seed: expected an integer >= 0, got {seed!r}")
    if size is not None and (not math.isfinite(size) or size <= 0):
        raise InvalidInput(f"--size: expected a positive number of metres, got {size!r}")
    fam = {"clutter": st.clutter, "corridor": st.corridor, "room-turn": st.room_turn, "gap": st.gap}[kind]
    if difficulty not in fam.levels:
        raise InvalidInput(
            f"--difficulty: unknown level {difficulty!r} for {kind}; valid: {', '.join(fam.levels) or 'none configured'}"
        )
    level = fam.levels[difficulty]
    ext = body_extent()
    name = f"{kind}-{difficulty}-s{int(seed):04d}"
    t = st.wall_thickness_m
    reasons: list[str] = []
    for attempt in range(st.max_attempts):
        rng = np.random.default_rng([int(seed), attempt])
        try:
            if kind == "clutter":
                data = _clutter(rng, st.clutter, level, size or st.clutter.size_m, ext)
            elif kind == "corridor":
                data = _corridor(rng, st.corridor, level, size or st.corridor.size_m or None, ext, t)
            elif kind == "room-turn":
                data = _room_turn(rng, st.room_turn, level, size or st.room_turn.size_m or None, ext, t)
            else:
                data = _gap(rng, st.gap, level, size or st.gap.size_m, ext, t)
        except _Reject as exc:
            reasons.append(str(exc))
            continue
        yaw = data["start"][2]
        data = _round({"name": name, **data}, st.decimals)
        data["start"][2] = round(float(yaw), 6)  # headings finer than positions: a 1.7 m body amplifies them
        if not _connected(
            data["bounds"], data["obstacles"], data["start"][:2], data["goal"], fam.connect_clearance_m
        ):
            reasons.append("goal not reachable with the connectivity clearance")
            continue
        comment = (
            f"Generated by `cobra generate-map --kind {kind} --seed {seed} --difficulty {difficulty}"
            f"{f' --size {size:g}' if size else ''}` (attempt {attempt})."
        )
        if kind == "clutter" and st.clutter.goal_body_margin_m is not None:
            comment += f" Settings: clutter.goal_body_margin_m {st.clutter.goal_body_margin_m:g}."
        text = map_text(data, comment)
        try:
            world = parse_map(text, f"{name}.yaml")
        except InvalidInput as exc:
            reasons.append(str(exc))
            continue
        return GeneratedMap(name, kind, difficulty, int(seed), attempt, text, world)
    last = reasons[-1] if reasons else "no draw"
    raise InvalidInput(f"{kind} seed {seed}: no valid map in {st.max_attempts} attempts (last: {last})")


def write_generated(gm: GeneratedMap, path: str | os.PathLike[str]) -> Path:
    """Write the map's YAML atomically."""
    return write_text(path, gm.text)


__all__ = [
    "DIFFICULTIES",
    "KINDS",
    "GenerateSettings",
    "GeneratedMap",
    "family_of",
    "generate_map",
    "load_generate_settings",
    "map_text",
    "write_generated",
]
