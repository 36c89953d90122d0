"""Map files (YAML) -> :class:`~cobra_cli.world.model.World`, refusing every invalid map with one line.

Format (see ``maps/*.yaml``)::

    name: narrow-corridor            # optional, default: file stem
    bounds: [xmin, ymin, xmax, ymax] # metres, required
    start: [x, y, yaw]               # CoM and heading of the straight body (head along +yaw), required
    goal: [x, y]                     # CoM goal, required; an optional third value is a goal heading
    goal_tolerance: 0.15             # metres, optional
    obstacles:                       # optional
      - polygon: [[x, y], [x, y], [x, y], ...]
      - circle: {center: [x, y], radius: r}
      - box: {center: [x, y], size: [w, h], yaw: 0.0}
    corridor:                        # optional prescribed safety corridor: convex polygons
      - [[x, y], [x, y], [x, y], ...]

The file is parsed with safe_load semantics only (libyaml's parser where PyYAML has it); the composed node tree is kept
so that every message names the line of the offending key or list item:
``FILE:LINE: field: what is wrong`` (:class:`~cobra_cli.errors.InvalidInput`, exit code 2).

Beyond the format, a map is refused when the robot cannot stand at its start: start and goal must lie
inside the bounds, outside every obstacle and at least the planning clearance (``configs/planning.yaml``
``clearance_m``) away from each, and the initial straight body (head-to-tail segment through the CoM
along the start heading, lengths from ``configs/cobra.yaml``, buffered by ``body_margin_m``) must not
touch an obstacle nor leave the bounds.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import shapely
import yaml
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from cobra_cli.config import config_path, load_settings, read_yaml, suggest
from cobra_cli.errors import InvalidInput, yaml_number_hint
from cobra_cli.io import read_input_bytes
from cobra_cli.world.model import Obstacle, World

TOP_KEYS = ("name", "bounds", "start", "goal", "goal_tolerance", "obstacles", "corridor")
REQUIRED_KEYS = ("bounds", "start", "goal")
OBSTACLE_KINDS = ("polygon", "circle", "box")
CIRCLE_KEYS = ("center", "radius")
BOX_KEYS = ("center", "size", "yaw")


@dataclass(frozen=True)
class WorldSettings:
    """Tunables of map validation (``configs/world.yaml``)."""

    default_goal_tolerance_m: float = 0.15
    body_margin_m: float = 0.05
    circle_quad_segs: int = 32
    max_abs_coordinate_m: float = 1.0e4


def load_world_settings(path: str | os.PathLike[str] | None = None) -> WorldSettings:
    return load_settings(WorldSettings, "world", path)


def planning_clearance(path: str | os.PathLike[str] | None = None) -> float:
    """``clearance_m`` of ``configs/planning.yaml`` (only that key is read; the file has others)."""
    p = Path(path) if path is not None else config_path("planning")
    data = read_yaml(p, what="config file")
    if not isinstance(data, dict) or "clearance_m" not in data:
        raise InvalidInput(f"{p}: clearance_m: missing")
    c = data["clearance_m"]
    if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or c < 0:
        raise InvalidInput(f"{p}: clearance_m: expected a finite number >= 0, got {c!r}")
    return float(c)


@dataclass(frozen=True)
class BodyExtent:
    """Straight body along its axis, relative to the CoM: head ``front`` m ahead, tail ``back`` m behind."""

    front: float
    back: float

    @property
    def length(self) -> float:
        return self.front + self.back


@lru_cache(maxsize=4)
def _body_extent_cached(robot_path: str | None) -> BodyExtent:
    from cobra_cli.robot.description import load_description

    desc = load_description(robot_path)
    # Link origins of the straight body along its axis (head at 0, tail at -length); CoM as eq. (2).
    x = -np.concatenate([[0.0], np.cumsum(desc.spacing)])
    x_com = float(desc.mass @ x / desc.mass.sum())
    return BodyExtent(front=-x_com, back=float(x_com - x[-1]))


def body_extent(robot_path: str | os.PathLike[str] | None = None) -> BodyExtent:
    """Head/tail distances of the straight body from its CoM, from the robot file (configs/cobra.yaml)."""
    return _body_extent_cached(None if robot_path is None else str(robot_path))


def body_footprint(start: Sequence[float], extent: BodyExtent, margin: float) -> Polygon:
    """Footprint of the straight body at ``start`` = (x, y, yaw): head-to-tail segment buffered by margin."""
    x, y, yaw = (float(v) for v in start[:3])
    c, s = math.cos(yaw), math.sin(yaw)
    seg = LineString(
        [(x + extent.front * c, y + extent.front * s), (x - extent.back * c, y - extent.back * s)]
    )
    return seg.buffer(margin, quad_segs=8)


def signed_distance(obstacle: Obstacle, x: float, y: float) -> float:
    """Exact distance from (x, y) to the obstacle, m; negative inside (depth for circles, -0.0 otherwise
    is reported as minus the distance to the boundary)."""
    if obstacle.kind == "circle":
        cx, cy = obstacle.params["center"]
        return math.hypot(x - cx, y - cy) - obstacle.params["radius"]
    geom = obstacle.geometry
    p = Point(x, y)
    if geom.contains(p):
        return -geom.exterior.distance(p)
    return geom.distance(p)


def signed_distances(obstacles: Sequence[Obstacle], x: float, y: float) -> np.ndarray:
    """:func:`signed_distance` from (x, y) to every obstacle, (O,) m, vectorised (circles analytically,
    the others by GEOS on the whole array at once)."""
    d = np.empty(len(obstacles))
    circ = np.array([o.kind == "circle" for o in obstacles], dtype=bool)
    if circ.any():
        c = np.array([o.params["center"] for o, k in zip(obstacles, circ, strict=True) if k], float).reshape(-1, 2)
        r = np.array([o.params["radius"] for o, k in zip(obstacles, circ, strict=True) if k], float)
        d[circ] = np.hypot(x - c[:, 0], y - c[:, 1]) - r
    if not circ.all():
        geoms = np.array([o.geometry for o, k in zip(obstacles, circ, strict=True) if not k], dtype=object)
        p = Point(x, y)
        dist = shapely.distance(geoms, p)
        inside = np.flatnonzero(shapely.contains(geoms, p))
        if inside.size:
            dist[inside] = -shapely.distance(shapely.get_exterior_ring(geoms[inside]), p)
        d[~circ] = dist
    return d


def clearance(world: World, x: float, y: float) -> float:
    """Smallest exact signed distance from (x, y) to any obstacle of ``world`` (inf without obstacles)."""
    return float(signed_distances(world.obstacles, x, y).min()) if world.obstacles else math.inf


def free_area(world: World) -> float:
    """Area of the bounds not covered by obstacles, m^2. Only obstacles that overlap another or the bounds'
    edge are unioned or clipped (a union of 20,000 discs took 6 s); the others add their own area."""
    b = box(*world.bounds)
    if not world.obstacles:
        return float(b.area)
    geoms = np.array([o.geometry for o in world.obstacles], dtype=object)
    n = len(geoms)
    i, j = shapely.STRtree(geoms).query(geoms, predicate="intersects")
    keep = i < j
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, label = connected_components(coo_matrix((np.ones(int(keep.sum())), (i[keep], j[keep])), shape=(n, n)),
                                    directed=False)
    inside = shapely.within(geoms, b)
    covered = 0.0
    order = np.argsort(label, kind="stable")
    cuts = np.flatnonzero(np.diff(label[order])) + 1
    for group in np.split(order, cuts):
        if len(group) == 1 and inside[group[0]]:
            covered += float(shapely.area(geoms[group[0]]))
        else:
            u = shapely.union_all(geoms[group])
            covered += float((u if inside[group].all() else u.intersection(b)).area)
    return float(b.area - covered)


# ------------------------------------------------------------------------------------------------------
# parsing with line numbers


class _Ctx:
    """The file name, the composed YAML node tree (for line numbers) and the validation settings."""

    def __init__(self, file: str, root: yaml.Node | None, settings: WorldSettings):
        self.file = file
        self.root = root
        self.settings = settings

    def _node(self, path: Sequence[Any], key: bool) -> yaml.Node | None:
        node = self.root
        for i, part in enumerate(path):
            if isinstance(node, yaml.MappingNode):
                nxt = None
                for k, v in node.value:
                    if isinstance(k, yaml.ScalarNode) and k.value == str(part):
                        nxt = k if (key and i == len(path) - 1) else v
                if nxt is None:
                    return node
                node = nxt
            elif (
                isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value)
            ):
                node = node.value[part]
            else:
                return node
        return node

    def line(self, path: Sequence[Any], key: bool = False) -> int | None:
        node = self._node(path, key)
        return None if node is None else node.start_mark.line + 1

    def fail(self, path: Sequence[Any], what: str, key: bool = True, line: bool = True) -> NoReturn:
        ln = self.line(path, key) if (line and path) else None
        where = f"{self.file}:{ln}" if ln is not None else self.file
        field = _field(path)
        raise InvalidInput(f"{where}: {field}: {what}" if field else f"{where}: {what}")


def _field(path: Sequence[Any]) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        s = value if len(value) <= 30 else value[:27] + "..."
        return f"the string {s!r}"
    if isinstance(value, float):
        return repr(value)
    r = repr(value)
    return r if len(r) <= 30 else r[:27] + "..."


def _number(ctx: _Ctx, value: Any, path: Sequence[Any]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        ctx.fail(path, f"expected a number, got {_describe(value)}{yaml_number_hint(value)}")
    v = float(value)
    if not math.isfinite(v):
        ctx.fail(path, f"must be a finite number, got {'nan' if math.isnan(v) else repr(v)}")
    lim = ctx.settings.max_abs_coordinate_m
    if abs(v) > lim:
        ctx.fail(path, f"magnitude must be at most {lim:g}, got {v:g}")
    return v


def _numbers(
    ctx: _Ctx, value: Any, path: Sequence[Any], counts: Sequence[int], what: str
) -> tuple[float, ...]:
    if not isinstance(value, list):
        ctx.fail(path, f"expected {what}, got {_describe(value)}")
    if len(value) not in counts:
        n = " or ".join(str(c) for c in counts)
        ctx.fail(
            path, f"expected {what} ({n} numbers), got {len(value)} value{'s' if len(value) != 1 else ''}"
        )
    return tuple(_number(ctx, v, [*path, i]) for i, v in enumerate(value))


def _point(ctx: _Ctx, value: Any, path: Sequence[Any]) -> tuple[float, float]:
    x, y = _numbers(ctx, value, path, (2,), "a point [x, y]")
    return x, y


def _mapping(
    ctx: _Ctx, value: Any, path: Sequence[Any], keys: Sequence[str], required: Sequence[str], what: str
):
    if not isinstance(value, dict):
        ctx.fail(path, f"expected {what}, got {_describe(value)}")
    for k in value:
        if not isinstance(k, str) or k not in keys:
            ctx.fail(
                [*path, str(k)],
                f"unknown key{suggest(str(k), keys)}; valid keys: {', '.join(keys)}",
                key=True,
            )
    for k in required:
        if k not in value:
            ctx.fail(path, f"missing key '{k}'")
    return value


def _polygon(ctx: _Ctx, value: Any, path: Sequence[Any], what: str = "polygon") -> Polygon:
    if not isinstance(value, list):
        ctx.fail(path, f"expected a {what} [[x, y], [x, y], [x, y], ...], got {_describe(value)}")
    pts = [_point(ctx, p, [*path, i]) for i, p in enumerate(value)]
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts = pts[:-1]  # an explicitly closed ring
    if len(set(pts)) < 3:
        ctx.fail(path, f"a {what} needs at least 3 distinct points, got {len(set(pts))}")
    poly = Polygon(pts)
    if not poly.is_valid:
        reason = explain_validity(poly)
        if "[" in reason:
            name, at = reason.split("[", 1)
            coords = at.rstrip("]").split()
            reason = f"{name.strip().lower()} at ({', '.join(f'{float(c):.6g}' for c in coords)})"
        ctx.fail(path, f"not a simple {what}: {reason}")
    if poly.area <= 0.0:
        ctx.fail(path, f"{what} has zero area")
    return poly


def _obstacle(ctx: _Ctx, item: Any, i: int, line: int | None) -> Obstacle:
    """Obstacle i (map line ``line``); a circle's geometry is left None (:func:`_circle_geometries`)."""
    path: list[Any] = ["obstacles", i]
    if not isinstance(item, dict) or len(item) != 1:
        if isinstance(item, dict) and len(item) > 1:
            ctx.fail(
                path,
                f"expected exactly one of {', '.join(OBSTACLE_KINDS)} per item, got {', '.join(map(str, item))}",
            )
        ctx.fail(
            path, f"expected a mapping with one key ({', '.join(OBSTACLE_KINDS)}), got {_describe(item)}"
        )
    kind, spec = next(iter(item.items()))
    if kind not in OBSTACLE_KINDS:
        ctx.fail(
            [*path, str(kind)],
            f"unknown obstacle kind{suggest(str(kind), OBSTACLE_KINDS)}; valid kinds: {', '.join(OBSTACLE_KINDS)}",
            key=True,
        )
    path.append(kind)
    if kind == "polygon":
        poly = orient(_polygon(ctx, spec, path), 1.0)
        return Obstacle("polygon", {"points": [list(c) for c in poly.exterior.coords[:-1]]}, poly, line)
    if kind == "circle":
        _mapping(ctx, spec, path, CIRCLE_KEYS, CIRCLE_KEYS, "a mapping {center: [x, y], radius: r}")
        c = _point(ctx, spec["center"], [*path, "center"])
        r = _number(ctx, spec["radius"], [*path, "radius"])
        if r <= 0:
            ctx.fail([*path, "radius"], f"must be > 0, got {r:g}")
        return Obstacle("circle", {"center": c, "radius": r}, None, line)
    _mapping(
        ctx, spec, path, BOX_KEYS, ("center", "size"), "a mapping {center: [x, y], size: [w, h], yaw: rad}"
    )
    c = _point(ctx, spec["center"], [*path, "center"])
    w, h = _numbers(ctx, spec["size"], [*path, "size"], (2,), "a size [w, h]")
    if w <= 0 or h <= 0:
        ctx.fail([*path, "size"], f"width and height must be > 0, got [{w:g}, {h:g}]")
    yaw = _number(ctx, spec["yaw"], [*path, "yaw"]) if "yaw" in spec else 0.0
    geom = affinity.rotate(
        box(c[0] - w / 2, c[1] - h / 2, c[0] + w / 2, c[1] + h / 2), yaw, origin=c, use_radians=True
    )
    return Obstacle("box", {"center": c, "size": (w, h), "yaw": yaw}, orient(geom, 1.0), line)


_Y = "tag:yaml.org,2002:"
_FLOAT, _INT, _STR, _MAP, _SEQ = _Y + "float", _Y + "int", _Y + "str", _Y + "map", _Y + "seq"
_CLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when PyYAML has it
_DECIMAL_INT = re.compile(r"[-+]?(?:0|[1-9][0-9_]*)\Z")  # int() reads these as the int resolver means them


def _construct(loader: yaml.SafeLoader, root: yaml.Node, file: str) -> Any:
    """The Python value of the composed ``root`` as ``loader.construct_document`` would build it, with plain
    floats, ints, strings, lists and mappings built directly (the SafeLoader's constructor costs ~5 us a
    node) and anything else (null, bool, timestamps, merge keys, .inf, 0x..) by the constructor. A mapping
    with two equal keys is refused (yaml.safe_load silently keeps the last)."""
    memo: dict[int, Any] = {}

    def conv(node: yaml.Node) -> Any:
        key = id(node)
        if key in memo:  # an alias: the same object, as the constructor gives it
            return memo[key]
        tag = node.tag
        if tag == _MAP and not any(k.tag == _Y + "merge" for k, _ in node.value):
            out: dict = {}
            memo[key] = out
            for k, v in node.value:
                kk = conv(k)
                if kk in out:
                    raise InvalidInput(f"{file}:{k.start_mark.line + 1}: {k.value}: duplicate key")
                out[kk] = conv(v)
            return out
        if tag == _SEQ:
            lst: list = []
            memo[key] = lst
            lst.extend(conv(v) for v in node.value)
            return lst
        if tag == _STR and isinstance(node, yaml.ScalarNode):
            val: Any = node.value
        else:
            try:
                val = (float(node.value) if tag == _FLOAT else
                       int(node.value) if tag == _INT and _DECIMAL_INT.match(node.value) else None)
            except ValueError:  # YAML 1.1 forms Python does not read (.inf, 0x1f, 1:30): the constructor's value
                val = None
            if val is None:
                if tag == _MAP:
                    _refuse_duplicate_keys(node, file)
                val = loader.construct_object(node, deep=True)
        memo[key] = val
        return val

    return conv(root)


def _circle_geometries(obstacles: list[Obstacle], quad_segs: int) -> tuple[Obstacle, ...]:
    """The obstacles with every circle's geometry: the polygon circumscribing it (its edges' midpoints lie
    on the circle: conservative), built for all circles in one shapely call."""
    k = [i for i, o in enumerate(obstacles) if o.kind == "circle"]
    if k:
        c = np.array([obstacles[i].params["center"] for i in k], float)
        r = np.array([obstacles[i].params["radius"] for i in k], float) / math.cos(math.pi / (4 * quad_segs))
        for i, g in zip(k, shapely.buffer(shapely.points(c), r, quad_segs=quad_segs), strict=True):
            o = obstacles[i]
            obstacles[i] = Obstacle(o.kind, o.params, g, o.line)
    return tuple(obstacles)


def _compose(text: str, file: str) -> tuple[yaml.Node | None, Any]:
    try:
        loader = _CLoader(text)
        try:
            node = loader.get_single_node()
            data = _construct(loader, node, file) if node is not None else None
        finally:
            loader.dispose()
    except InvalidInput:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = exc.problem or exc.context or "syntax error"
        raise InvalidInput(f"{file}{line}: not valid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise InvalidInput(
            f"{file}: not valid YAML: {str(exc).splitlines()[0] if str(exc) else 'error'}"
        ) from None
    except RecursionError:
        raise InvalidInput(f"{file}: not valid YAML: nested too deeply") from None
    except Exception as exc:
        # PyYAML's constructors raise plain exceptions: a date 2001-02-30 (ValueError), "!!float ''" (IndexError)
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InvalidInput(f"{file}: not valid YAML: {detail}") from None
    return node, data


def _refuse_duplicate_keys(root: yaml.Node | None, file: str) -> None:
    """yaml.safe_load silently keeps the last of two equal keys; a map with one is refused instead."""
    stack = [root] if root is not None else []
    seen_nodes: set[int] = set()
    while stack:
        node = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            keys: set[str] = set()
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode):
                    if k.value in keys and k.value != "<<":
                        raise InvalidInput(f"{file}:{k.start_mark.line + 1}: {k.value}: duplicate key")
                    keys.add(k.value)
                stack.extend((k, v))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)


def parse_map(
    text: str,
    file: str = "<map>",
    clearance: float | None = None,
    *,
    settings: WorldSettings,
    robot: str | os.PathLike[str] | None = None,
) -> World:
    """Validate map ``text`` (YAML) into a World with ``settings`` (WorldSettings, built by the caller);
    ``file`` names it in messages (and its stem is the default name). ``clearance`` defaults to
    ``configs/planning.yaml`` clearance_m."""
    if clearance is None:
        clearance = planning_clearance()
    if not text.strip():
        raise InvalidInput(f"{file}: empty file, expected a YAML map")
    simple = _simple_circles(text)
    if simple is not None:
        try:
            return _parse_map(simple[0], file, clearance, settings, robot, simple[1])
        except InvalidInput:
            pass  # the full parse below names the line and field of what is wrong
    return _parse_map(text, file, clearance, settings, robot)


_NUM = r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?"  # YAML reads these as float() does (no 017, 1e5, .inf forms)
_CIRCLE_LINE = re.compile(rf"( *)- circle: \{{center: \[({_NUM}), ({_NUM})\], radius: ({_NUM})\}}[ \t]*(?:#.*)?\r?")
_OBSTACLES_KEY = re.compile(r"obstacles:[ \t]*(?:#.*)?\r?")
_BLANK = re.compile(r"[ \t]*(?:#.*)?\r?")
_SIMPLE_MIN = 256  # obstacles below which the plain parse is fast enough


def _simple_circles(text: str) -> tuple[str, list[tuple[int, dict]]] | None:
    """A large map's obstacles block of one-line circles (``  - circle: {center: [x, y], radius: r}``, as
    ``cobra generate-map`` and benchmarks/bench_scale.py write them): (the text with that block emptied,
    [(line, item)]), so that YAML composes only the rest (20,000 circles took 1.2 s there); None for any
    other layout (the plain parse then reads it). The items are what YAML reads from those lines."""
    lines = text.split("\n")
    keys = [i for i, ln in enumerate(lines) if ln.startswith("obstacles")]
    if len(keys) != 1 or not _OBSTACLES_KEY.fullmatch(lines[keys[0]]):
        return None
    k = keys[0]
    items, indent, j = [], None, k + 1
    while j < len(lines):
        ln = lines[j]
        m = _CIRCLE_LINE.fullmatch(ln)
        if m is not None and (indent is None or m.group(1) == indent):
            indent = m.group(1)
            items.append((j, {"circle": {"center": [float(m.group(2)), float(m.group(3))], "radius": float(m.group(4))}}))
        elif not _BLANK.fullmatch(ln):
            if ln[:1] in (" ", "-", "\t"):  # more of the block, in another form
                return None
            break
        j += 1
    if len(items) < _SIMPLE_MIN:
        return None
    out = list(lines)
    out[k] = "obstacles: []"
    for i, _ in items:
        out[i] = ""  # blank: the other keys keep their line numbers
    return "\n".join(out), [(i + 1, item) for i, item in items]


def _parse_map(text: str, file: str, clearance: float, settings: WorldSettings, robot,
               simple: list[tuple[int, dict]] | None = None) -> World:
    """parse_map's work; ``simple``: the obstacles as (line, item) when ``text`` has them emptied out
    (:func:`_simple_circles`)."""
    node, data = _compose(text, file)
    ctx = _Ctx(file, node, settings)
    if simple is not None:
        if not (isinstance(data, dict) and data.get("obstacles") == []):
            raise InvalidInput(f"{file}: not the layout of one-line circles")  # parse_map reads it in full
        data["obstacles"] = [item for _, item in simple]
    if data is None:
        raise InvalidInput(f"{file}: empty map (no keys), expected at least {', '.join(REQUIRED_KEYS)}")
    if not isinstance(data, dict):
        ln = ctx.line([])
        raise InvalidInput(
            f"{file}{f':{ln}' if ln else ''}: expected a mapping with keys {', '.join(REQUIRED_KEYS)}, got {_describe(data)}"
        )
    _mapping(ctx, data, [], TOP_KEYS, (), "a mapping")
    for k in REQUIRED_KEYS:
        if k not in data:
            ctx.fail([k], "missing required key", line=False)

    name = data.get("name", Path(file).stem)
    if not isinstance(name, str) or not name.strip():
        ctx.fail(["name"], f"expected a non-empty string, got {_describe(name)}")

    xmin, ymin, xmax, ymax = _numbers(
        ctx, data["bounds"], ["bounds"], (4,), "bounds [xmin, ymin, xmax, ymax]"
    )
    if not (xmax > xmin and ymax > ymin):
        ctx.fail(
            ["bounds"],
            f"degenerate: need xmin < xmax and ymin < ymax, got [{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]",
        )
    bounds_poly = box(xmin, ymin, xmax, ymax)

    start = _numbers(ctx, data["start"], ["start"], (3,), "start [x, y, yaw]")
    goal_v = _numbers(ctx, data["goal"], ["goal"], (2, 3), "goal [x, y] or [x, y, heading]")
    goal = (goal_v[0], goal_v[1])
    goal_heading = goal_v[2] if len(goal_v) == 3 else None

    tol = data.get("goal_tolerance", settings.default_goal_tolerance_m)
    tol = _number(ctx, tol, ["goal_tolerance"])
    if tol <= 0:
        ctx.fail(["goal_tolerance"], f"must be > 0, got {tol:g}")

    obstacles_raw = data.get("obstacles")
    if obstacles_raw is None:
        obstacles_raw = []
    if not isinstance(obstacles_raw, list):
        ctx.fail(["obstacles"], f"expected a list of obstacles, got {_describe(obstacles_raw)}")
    seq = ctx._node(["obstacles"], key=False)
    if simple is not None:
        lines = [ln for ln, _ in simple]
    elif isinstance(seq, yaml.SequenceNode) and len(seq.value) == len(obstacles_raw):
        lines = [n.start_mark.line + 1 for n in seq.value]
    else:
        lines = [ctx.line(["obstacles", i]) for i in range(len(obstacles_raw))]
    obstacles = _circle_geometries([_obstacle(ctx, item, i, lines[i]) for i, item in enumerate(obstacles_raw)],
                                   settings.circle_quad_segs)

    for key, (x, y) in (("start", start[:2]), ("goal", goal)):
        if not (xmin < x < xmax and ymin < y < ymax):
            ctx.fail([key], f"({x:g}, {y:g}) is outside the bounds [{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]")
        edge = min(x - xmin, xmax - x, y - ymin, ymax - y)
        if edge < clearance:  # the planners treat the bounds as walls
            ctx.fail(
                [key], f"({x:g}, {y:g}) is {edge:.3f} m from the map bounds, closer than the clearance {clearance:g} m"
            )
        d = signed_distances(obstacles, x, y)
        bad = np.flatnonzero((d <= 0) | (d < clearance))
        if bad.size:
            i = int(bad[0])
            o, di = obstacles[i], float(d[i])
            ref = f"obstacle {i} ({o.kind}{f', line {o.line}' if o.line else ''})"
            if di <= 0:
                ctx.fail([key], f"({x:g}, {y:g}) is inside {ref}")
            ctx.fail([key], f"({x:g}, {y:g}) is {di:.3f} m from {ref}, closer than the clearance {clearance:g} m")

    extent = body_extent(robot)
    body = body_footprint(start, extent, settings.body_margin_m)
    what_body = f"the straight {extent.length:.2f} m body at yaw {start[2]:g} rad"
    if not bounds_poly.contains(body):
        ctx.fail(["start"], f"{what_body} leaves the bounds")
    geoms = np.array([o.geometry for o in obstacles], dtype=object)
    for i in np.flatnonzero(shapely.intersects(geoms, body))[:1]:
        o = obstacles[i]
        ctx.fail(["start"], f"{what_body} collides with obstacle {i} ({o.kind}{f', line {o.line}' if o.line else ''})")

    corridor = None
    corridor_raw = data.get("corridor")
    if corridor_raw is not None:
        if not isinstance(corridor_raw, list) or not corridor_raw:
            ctx.fail(
                ["corridor"], f"expected a non-empty list of convex polygons, got {_describe(corridor_raw)}"
            )
        polys = []
        for j, item in enumerate(corridor_raw):
            poly = orient(_polygon(ctx, item, ["corridor", j], "corridor polygon"), 1.0)
            hull = poly.convex_hull
            if hull.area - poly.area > 1e-9 * max(1.0, hull.area):
                ctx.fail(["corridor", j], "corridor polygon is not convex")
            near = np.flatnonzero(shapely.intersects(geoms, poly))
            overlap = shapely.area(shapely.intersection(geoms[near], poly))
            for i, a in zip(near[overlap > 1e-9][:1], overlap[overlap > 1e-9][:1], strict=True):
                ctx.fail(["corridor", j], f"overlaps obstacle {i} ({obstacles[i].kind}) by {a:.3g} m^2")
            polys.append(poly)
        for key, (x, y) in (("start", start[:2]), ("goal", goal)):
            if not any(p.buffer(1e-9).contains(Point(x, y)) for p in polys):
                ctx.fail(["corridor"], f"{key} ({x:g}, {y:g}) is not inside any corridor polygon")
        corridor = tuple(np.asarray(p.exterior.coords[:-1], dtype=float) for p in polys)

    return World(
        name=name,
        file=file,
        bounds=(xmin, ymin, xmax, ymax),
        start=(start[0], start[1], start[2]),
        goal=goal,
        goal_tolerance=tol,
        obstacles=obstacles,
        goal_heading=goal_heading,
        corridor=corridor,
    )


def read_map_text(path: str | os.PathLike[str]) -> str:
    """The map file's text; missing, unreadable, binary or non-UTF-8 files are refused (InvalidInput)."""
    p = Path(path)
    return decode_map_bytes(read_input_bytes(p, "map file", "a YAML map file"), str(p))


_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f]")  # control characters but tab, newline, return


def decode_map_bytes(raw: bytes, file: str = "<map>") -> str:
    """Text of a map file's bytes; binary data (NUL or control characters) and non-UTF-8 are refused."""
    if b"\x00" in raw:
        raise InvalidInput(f"{file}: binary data, expected a YAML map file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidInput(f"{file}: not UTF-8 text, expected a YAML map file") from None
    if _CONTROL.search(text):
        raise InvalidInput(f"{file}: binary data (control characters), expected a YAML map file")
    return text


def load_map(
    path: str | os.PathLike[str],
    clearance: float | None = None,
    *,
    settings: WorldSettings,
    robot: str | os.PathLike[str] | None = None,
) -> World:
    """Load and validate the map file ``path`` (see the module docstring) with ``settings``
    (WorldSettings). Raises InvalidInput."""
    return parse_map(read_map_text(path), str(path), clearance, settings=settings, robot=robot)


def summary(world: World, clearance_m: float | None = None) -> str:
    """A few lines describing a loaded map (for ``cobra check-map``)."""
    xmin, ymin, xmax, ymax = world.bounds
    kinds = {k: sum(o.kind == k for o in world.obstacles) for k in OBSTACLE_KINDS}
    by_kind = ", ".join(f"{k} {n}" for k, n in kinds.items() if n)
    area = (xmax - xmin) * (ymax - ymin)

    def clr(x: float, y: float) -> str:
        c = clearance(world, x, y)
        return "no obstacles" if math.isinf(c) else f"clearance {c:.3f} m"

    sx, sy, syaw = world.start
    gx, gy = world.goal
    gh = f", heading {world.goal_heading:g} rad" if world.goal_heading is not None else ""
    lines = [
        f"{world.file}: {world.name}: ok",
        f"  bounds     [{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}] ({xmax - xmin:g} x {ymax - ymin:g} m)",
        f"  obstacles  {len(world.obstacles)}{f' ({by_kind})' if by_kind else ''}",
        f"  free area  {free_area(world):.2f} of {area:.2f} m^2",
        f"  start      ({sx:g}, {sy:g}), yaw {syaw:g} rad, {clr(sx, sy)}",
        f"  goal       ({gx:g}, {gy:g}){gh}, {clr(gx, gy)}, tolerance {world.goal_tolerance:g} m",
        f"  distance   {math.hypot(gx - sx, gy - sy):.3f} m start -> goal (straight line)",
    ]
    if clearance_m is not None:
        lines.append(f"  planning clearance {clearance_m:g} m")
    if world.corridor is not None:
        lines.append(f"  corridor   {len(world.corridor)} prescribed polygons")
    return "\n".join(lines)


__all__ = [
    "BodyExtent",
    "WorldSettings",
    "body_extent",
    "body_footprint",
    "clearance",
    "decode_map_bytes",
    "free_area",
    "load_map",
    "load_world_settings",
    "parse_map",
    "planning_clearance",
    "read_map_text",
    "signed_distance",
    "signed_distances",
    "summary",
]
