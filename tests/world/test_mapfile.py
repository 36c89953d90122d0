"""Map loading: every refusal rule through the CLI (exit 2, one line), the shipped maps, the geometry."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import LineString, Point
from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.errors import InvalidInput
from cobra_cli.world.mapfile import (
    body_extent,
    body_footprint,
    clearance,
    free_area,
    load_map,
    load_world_settings,
    parse_map,
    planning_clearance,
    signed_distance,
)

ROOT = Path(__file__).resolve().parents[2]
MAPS = sorted((ROOT / "maps").glob("*.yaml"))
COBRA = Path(sys.executable).with_name("cobra")

VALID = """\
name: t
bounds: [-3, -3, 3, 3]
start: [0, 0, 0]
goal: [0, 1.5]
goal_tolerance: 0.15
obstacles:
  - circle: {center: [2, 2], radius: 0.3}
  - box: {center: [-2, 2], size: [0.4, 0.2], yaw: 0.3}
  - polygon: [[2, -2], [2.5, -2], [2.2, -1.5]]
"""


def _run(args: list[str]):
    return CliRunner().invoke(app, args)


def _check(tmp_path: Path, content: str | bytes, name: str = "m.yaml"):
    f = tmp_path / name
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content)
    res = _run(["check-map", str(f)])
    return f, res


def _one_error_line(res) -> str:
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in res.output
    return lines[0]


def test_valid_map_summary(tmp_path):
    f, res = _check(tmp_path, VALID)
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "obstacles  3 (polygon 1, circle 1, box 1)" in out
    assert "distance   1.500 m" in out
    # free area = 36 - circle - box - triangle
    tri = 0.5 * abs((2.5 - 2) * (-1.5 + 2) - (2.2 - 2) * 0)
    expect = 36 - math.pi * 0.09 - 0.08 - tri
    got = float(re.search(r"free area  ([\d.]+)", out).group(1))
    assert got == pytest.approx(expect, abs=0.01)
    start_clr = float(re.search(r"start .* clearance ([\d.]+) m", out).group(1))
    assert start_clr == pytest.approx(math.hypot(2, 2) - 0.3, abs=1e-3)


def _replace(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


# (case id, map text, expected message after "error: m.yaml", as a regex)
REFUSALS = [
    ("not_yaml", "bounds: [1, 2\nstart: [0, 0, 0]\n", r":\d+: not valid YAML: "),
    ("tab_yaml", "bounds:\n\t- 1\n", r":2: not valid YAML: "),
    ("empty", "", r": empty file"),
    ("only_comment", "# nothing\n", r": empty map"),
    ("list_top", "- 1\n- 2\n", r":1: expected a mapping with keys bounds, start, goal, got a list of 2"),
    ("scalar_top", "hello\n", r":1: expected a mapping .*got the string 'hello'"),
    ("missing_goal", "bounds: [-3, -3, 3, 3]\nstart: [0, 0, 0]\n", r": goal: missing required key"),
    ("missing_bounds", "start: [0, 0, 0]\ngoal: [1, 1]\n", r": bounds: missing required key"),
    (
        "unknown_top",
        _replace(VALID, "obstacles:", "obstacle:"),
        r":6: obstacle: unknown key \(did you mean 'obstacles'\?\)",
    ),
    (
        "unknown_top2",
        VALID + "goal_tolerence: 0.2\n",
        r":10: goal_tolerence: unknown key \(did you mean 'goal_tolerance'\?\)",
    ),
    (
        "unknown_circle_key",
        _replace(VALID, "radius: 0.3", "radios: 0.3"),
        r":7: obstacles\[0\]\.circle\.radios: unknown key \(did you mean 'radius'\?\)",
    ),
    (
        "unknown_kind",
        _replace(VALID, "- circle:", "- cirle:"),
        r":7: obstacles\[0\]\.cirle: unknown obstacle kind \(did you mean 'circle'\?\)",
    ),
    (
        "missing_radius",
        _replace(VALID, ", radius: 0.3", ""),
        r":7: obstacles\[0\]\.circle: missing key 'radius'",
    ),
    (
        "two_kinds",
        _replace(
            VALID,
            "- circle: {center: [2, 2], radius: 0.3}",
            "- {circle: {center: [2, 2], radius: 0.3}, box: 1}",
        ),
        r":7: obstacles\[0\]: expected exactly one of",
    ),
    (
        "obstacle_not_mapping",
        _replace(VALID, "- circle: {center: [2, 2], radius: 0.3}", "- 5"),
        r":7: obstacles\[0\]: expected a mapping",
    ),
    (
        "obstacles_not_list",
        _replace(
            VALID,
            "obstacles:\n  - circle: {center: [2, 2], radius: 0.3}\n  - box: {center: [-2, 2], size: [0.4, 0.2], yaw: 0.3}\n  - polygon: [[2, -2], [2.5, -2], [2.2, -1.5]]\n",
            "obstacles: 3\n",
        ),
        r":6: obstacles: expected a list",
    ),
    (
        "bounds_string",
        _replace(VALID, "[-3, -3, 3, 3]", "everywhere"),
        r":2: bounds: expected bounds \[xmin, ymin, xmax, ymax\], got the string 'everywhere'",
    ),
    (
        "bounds_count",
        _replace(VALID, "[-3, -3, 3, 3]", "[-3, -3, 3]"),
        r":2: bounds: expected .*\(4 numbers\), got 3 values",
    ),
    (
        "bool_number",
        _replace(VALID, "radius: 0.3", "radius: true"),
        r":7: obstacles\[0\]\.circle\.radius: expected a number, got true",
    ),
    (
        "string_number",
        _replace(VALID, "start: [0, 0, 0]", "start: [0, '0', 0]"),
        r":3: start\[1\]: expected a number, got the string '0'",
    ),
    (
        "null_number",
        _replace(VALID, "goal: [0, 1.5]", "goal: [0, null]"),
        r":4: goal\[1\]: expected a number, got null",
    ),
    (
        "nan",
        _replace(VALID, "goal: [0, 1.5]", "goal: [.nan, 1.5]"),
        r":4: goal\[0\]: must be a finite number, got nan",
    ),
    (
        "inf",
        _replace(VALID, "radius: 0.3", "radius: .inf"),
        r":7: obstacles\[0\]\.circle\.radius: must be a finite number, got inf",
    ),
    (
        "neg_inf",
        _replace(VALID, "[-3, -3, 3, 3]", "[-.inf, -3, 3, 3]"),
        r":2: bounds\[0\]: must be a finite number, got -inf",
    ),
    (
        "huge",
        _replace(VALID, "[-3, -3, 3, 3]", "[-3, -3, 3, 1.0e+300]"),
        r":2: bounds\[3\]: magnitude must be at most",
    ),
    ("degenerate_bounds", _replace(VALID, "[-3, -3, 3, 3]", "[-3, 3, 3, 3]"), r":2: bounds: degenerate"),
    ("reversed_bounds", _replace(VALID, "[-3, -3, 3, 3]", "[3, -3, -3, 3]"), r":2: bounds: degenerate"),
    (
        "polygon_2_points",
        _replace(VALID, "[[2, -2], [2.5, -2], [2.2, -1.5]]", "[[2, -2], [2.5, -2]]"),
        r":9: obstacles\[2\]\.polygon: a polygon needs at least 3 distinct points, got 2",
    ),
    (
        "polygon_repeated",
        _replace(VALID, "[[2, -2], [2.5, -2], [2.2, -1.5]]", "[[2, -2], [2.5, -2], [2, -2], [2.5, -2]]"),
        r":9: obstacles\[2\]\.polygon: a polygon needs at least 3 distinct points",
    ),
    (
        "polygon_bowtie",
        _replace(VALID, "[[2, -2], [2.5, -2], [2.2, -1.5]]", "[[2, -2], [2.5, -1.5], [2.5, -2], [2, -1.5]]"),
        r":9: obstacles\[2\]\.polygon: not a simple polygon: self-intersection at \(2\.25, -1\.75\)",
    ),
    (
        "polygon_collinear",
        _replace(VALID, "[[2, -2], [2.5, -2], [2.2, -1.5]]", "[[2, -2], [2.5, -2], [3, -2]]"),
        r":9: obstacles\[2\]\.polygon: (not a simple polygon|polygon has zero area)",
    ),
    (
        "polygon_point_not_pair",
        _replace(VALID, "[2.5, -2]", "[2.5, -2, 1]"),
        r":9: obstacles\[2\]\.polygon\[1\]: expected a point \[x, y\] \(2 numbers\), got 3 values",
    ),
    (
        "radius_zero",
        _replace(VALID, "radius: 0.3", "radius: 0"),
        r":7: obstacles\[0\]\.circle\.radius: must be > 0, got 0",
    ),
    (
        "radius_negative",
        _replace(VALID, "radius: 0.3", "radius: -0.3"),
        r":7: obstacles\[0\]\.circle\.radius: must be > 0, got -0.3",
    ),
    (
        "box_size_zero",
        _replace(VALID, "size: [0.4, 0.2]", "size: [0.4, 0]"),
        r":8: obstacles\[1\]\.box\.size: width and height must be > 0",
    ),
    (
        "box_size_negative",
        _replace(VALID, "size: [0.4, 0.2]", "size: [-0.4, 0.2]"),
        r":8: obstacles\[1\]\.box\.size: width and height must be > 0",
    ),
    (
        "start_outside",
        _replace(VALID, "start: [0, 0, 0]", "start: [0, 4, 0]"),
        r":3: start: \(0, 4\) is outside the bounds",
    ),
    (
        "goal_outside",
        _replace(VALID, "goal: [0, 1.5]", "goal: [-3.5, 1.5]"),
        r":4: goal: \(-3\.5, 1\.5\) is outside the bounds",
    ),
    (
        "goal_on_boundary",
        _replace(VALID, "goal: [0, 1.5]", "goal: [0, 3]"),
        r":4: goal: \(0, 3\) is outside the bounds",
    ),
    (
        "goal_too_close_to_bounds",
        _replace(VALID, "goal: [0, 1.5]", "goal: [0, 2.95]"),
        r":4: goal: \(0, 2\.95\) is 0\.050 m from the map bounds, closer than the clearance 0\.1 m",
    ),
    (
        "start_inside_obstacle",
        VALID + "  - circle: {center: [0.1, 0.1], radius: 0.3}\n",
        r":3: start: \(0, 0\) is inside obstacle 3 \(circle, line 10\)",
    ),
    (
        "goal_inside_obstacle",
        VALID + "  - box: {center: [0, 1.5], size: [0.3, 0.3]}\n",
        r":4: goal: \(0, 1\.5\) is inside obstacle 3 \(box, line 10\)",
    ),
    (
        "goal_too_close",
        VALID + "  - circle: {center: [0, 1.85], radius: 0.3}\n",
        r":4: goal: \(0, 1\.5\) is 0\.050 m from obstacle 3 \(circle, line 10\), closer than the clearance 0\.1 m",
    ),
    (
        "start_too_close",
        VALID + "  - polygon: [[-0.2, 0.08], [0.2, 0.08], [0, 0.5]]\n",
        r":3: start: \(0, 0\) is 0\.080 m from obstacle 3 \(polygon, line 10\), closer than the clearance",
    ),
    (
        "body_collides",
        VALID + "  - circle: {center: [0.85, 0.05], radius: 0.05}\n",
        r":3: start: the straight 1\.70 m body at yaw 0 rad collides with obstacle 3 \(circle, line 10\)",
    ),
    (
        "body_collides_tail",
        _replace(VALID, "start: [0, 0, 0]", "start: [0, 0, 1.5708]")
        + "  - box: {center: [0, -0.95], size: [0.2, 0.1]}\n",
        r":3: start: the straight 1\.70 m body at yaw 1\.5708 rad collides with obstacle 3 \(box",
    ),
    (
        "body_leaves_bounds",
        _replace(VALID, "start: [0, 0, 0]", "start: [2.5, 0, 0]"),
        r":3: start: the straight 1\.70 m body at yaw 0 rad leaves the bounds",
    ),
    (
        "tolerance_zero",
        _replace(VALID, "goal_tolerance: 0.15", "goal_tolerance: 0"),
        r":5: goal_tolerance: must be > 0, got 0",
    ),
    (
        "tolerance_negative",
        _replace(VALID, "goal_tolerance: 0.15", "goal_tolerance: -1"),
        r":5: goal_tolerance: must be > 0",
    ),
    (
        "start_two_values",
        _replace(VALID, "start: [0, 0, 0]", "start: [0, 0]"),
        r":3: start: expected start \[x, y, yaw\] \(3 numbers\), got 2 values",
    ),
    (
        "goal_four_values",
        _replace(VALID, "goal: [0, 1.5]", "goal: [0, 1.5, 0, 0]"),
        r":4: goal: expected .*\(2 or 3 numbers\), got 4 values",
    ),
    (
        "goal_one_value",
        _replace(VALID, "goal: [0, 1.5]", "goal: [0]"),
        r":4: goal: expected .*\(2 or 3 numbers\), got 1 value$",
    ),
    ("name_not_string", _replace(VALID, "name: t", "name: [1]"), r":1: name: expected a non-empty string"),
    ("duplicate_key", VALID + "goal: [1, 1]\n", r":10: goal: duplicate key"),
    ("corridor_empty", VALID + "corridor: []\n", r":10: corridor: expected a non-empty list"),
    (
        "corridor_two_points",
        VALID + "corridor:\n  - [[-1, -1], [1, 2]]\n",
        r":11: corridor\[0\]: a corridor polygon needs at least 3 distinct points",
    ),
    (
        "corridor_nonconvex",
        VALID + "corridor:\n  - [[-1, -0.5], [1, -0.5], [1, 2], [0, 0.5], [-1, 2]]\n",
        r":11: corridor\[0\]: corridor polygon is not convex",
    ),
    (
        "corridor_self_intersecting",
        VALID + "corridor:\n  - [[-1, -1], [1, 2], [1, -1], [-1, 2]]\n",
        r":11: corridor\[0\]: not a simple corridor polygon: self-intersection",
    ),
    (
        "corridor_overlaps_obstacle",
        VALID + "corridor:\n  - [[-1, -1], [2.5, -1], [2.5, 2.5], [-1, 2.5]]\n",
        r":11: corridor\[0\]: overlaps obstacle 0 \(circle\)",
    ),
    (
        "corridor_misses_goal",
        VALID + "corridor:\n  - [[-1, -1], [1, -1], [1, 1], [-1, 1]]\n",
        r":10: corridor: goal \(0, 1\.5\) is not inside any corridor polygon",
    ),
    (
        "corridor_nan",
        VALID + "corridor:\n  - [[-1, -1], [1, -1], [1, .nan]]\n",
        r":11: corridor\[0\]\[2\]\[1\]: must be a finite number",
    ),
]


@pytest.mark.parametrize("case,text,pattern", REFUSALS, ids=[c[0] for c in REFUSALS])
def test_refusal(tmp_path, case, text, pattern):
    f, res = _check(tmp_path, text)
    line = _one_error_line(res)
    assert re.match("error: " + re.escape(str(f)) + pattern, line), line


def test_valid_corridor_accepted(tmp_path):
    text = VALID + "corridor:\n  - [[-1, -1], [1, -1], [1, 1], [-1, 1]]\n  - [[-1, 0.5], [1, 0.5], [0, 2]]\n"
    f = tmp_path / "c.yaml"
    f.write_text(text)
    w = load_map(f, settings=load_world_settings())
    assert w.corridor is not None and len(w.corridor) == 2
    assert w.corridor[0].shape == (4, 2) and w.corridor[1].shape == (3, 2)
    # counter-clockwise vertices (positive shoelace area)
    for v in w.corridor:
        x, y = v[:, 0], v[:, 1]
        assert 0.5 * (x @ y[[*range(1, len(y)), 0]] - y @ x[[*range(1, len(x)), 0]]) > 0


@pytest.mark.parametrize(
    "content,pattern",
    [
        (b"bounds: [1, 2]\x00\x01\x02", r": binary data"),
        (b"\xff\xfe\xfa bounds", r": not UTF-8 text"),
        (b"bounds: [1, 2]\x1b[0m\n", r": binary data \(control characters\)"),
    ],
    ids=["nul", "not_utf8", "control"],
)
def test_refusal_binary(tmp_path, content, pattern):
    f, res = _check(tmp_path, content)
    line = _one_error_line(res)
    assert re.match("error: " + re.escape(str(f)) + pattern, line), line


def test_refusal_missing_file_and_directory(tmp_path):
    res = _run(["check-map", str(tmp_path / "nope.yaml")])
    assert _one_error_line(res) == f"error: {tmp_path / 'nope.yaml'}: map file not found"
    res = _run(["check-map", str(tmp_path)])
    assert _one_error_line(res) == f"error: {tmp_path}: is a directory, expected a YAML map file"


def test_unsafe_yaml_tag_refused(tmp_path):
    f, res = _check(tmp_path, "!!python/object/apply:os.system ['echo hi']\n")
    line = _one_error_line(res)
    assert "not valid YAML" in line and ":1:" in line


def test_check_map_checks_all_and_reports_each(tmp_path):
    bad1 = tmp_path / "bad1.yaml"
    bad1.write_text(_replace(VALID, "radius: 0.3", "radius: -1"))
    bad2 = tmp_path / "bad2.yaml"
    bad2.write_text("- 1\n")
    good = tmp_path / "good.yaml"
    good.write_text(VALID)
    res = _run(["check-map", str(bad1), str(good), str(bad2)])
    assert res.exit_code == 2
    errs = res.stderr.strip().splitlines()
    assert len(errs) == 2 and str(bad1) in errs[0] and str(bad2) in errs[1]
    assert f"{good}: t: ok" in res.stdout


def test_clearance_option(tmp_path):
    text = VALID + "  - circle: {center: [0, 1.85], radius: 0.3}\n"  # goal 0.05 m from it
    f, res = _check(tmp_path, text)
    assert res.exit_code == 2
    res = _run(["check-map", "--clearance", "0.04", str(f)])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize(
    "text,needle",
    [
        (_replace(VALID, "radius: 0.3", "radius: -0.3"), ":7: obstacles[0].circle.radius: must be > 0"),
        ("bounds: [1, 2\n", "not valid YAML"),
        (b"\x00\x01", "binary data"),
    ],
    ids=["radius", "yaml", "binary"],
)
def test_real_entry_point_one_line_no_traceback(tmp_path, text, needle):
    """The installed ``cobra`` script (main()'s handler, not only the typer app)."""
    f = tmp_path / "m.yaml"
    if isinstance(text, bytes):
        f.write_bytes(text)
    else:
        f.write_text(text)
    proc = subprocess.run([str(COBRA), "check-map", str(f)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {f}") and needle in lines[0], proc.stderr
    assert proc.stdout == ""


# ---- shipped maps ---------------------------------------------------------------------------------


def test_shipped_maps_exist():
    names = {p.name for p in MAPS}
    for need in (
        "open_field.yaml",
        "open_field_forward.yaml",
        "narrow_corridor.yaml",
        "corridor_room_turn.yaml",
        "scattered.yaml",
        "gap.yaml",
    ):
        assert need in names


@pytest.mark.parametrize("path", MAPS, ids=[p.stem for p in MAPS])
def test_shipped_map_loads(path):
    w = load_map(path, settings=load_world_settings())
    c = planning_clearance()
    assert clearance(w, *w.start[:2]) >= c
    assert clearance(w, *w.goal) >= c
    # path lengths kept modest for the robot's speeds (sidewinding ~0.2 m/s, pitch wave ~0.02 m/s)
    assert math.dist(w.start[:2], w.goal) <= 3.0 + 1e-9
    res = _run(["check-map", str(path)])
    assert res.exit_code == 0 and ": ok" in res.stdout


def test_check_map_all_shipped():
    res = _run(["check-map", *map(str, MAPS)])
    assert res.exit_code == 0
    assert res.stdout.count(": ok") == len(MAPS)


def _axis(w):
    yaw = w.start[2]
    d = (w.goal[0] - w.start[0], w.goal[1] - w.start[1])
    along = d[0] * math.cos(yaw) + d[1] * math.sin(yaw)
    across = -d[0] * math.sin(yaw) + d[1] * math.cos(yaw)
    return along, across


def test_open_field_goals_lateral_and_axial():
    lat = load_map(ROOT / "maps/open_field.yaml", settings=load_world_settings())
    ax = load_map(ROOT / "maps/open_field_forward.yaml", settings=load_world_settings())
    for w in (lat, ax):
        assert w.bounds == (-3.0, -3.0, 3.0, 3.0) and w.start == (0.0, 0.0, 0.0)
    assert _axis(lat) == pytest.approx((0.0, 1.5))
    assert _axis(ax) == pytest.approx((0.5, 0.0))


def test_narrow_corridor_is_the_papers():
    w = load_map(ROOT / "maps/narrow_corridor.yaml", settings=load_world_settings())
    assert w.goal_tolerance == 0.15
    along, across = _axis(w)
    assert along == pytest.approx(0.6) and across == pytest.approx(0.0)
    # free width across the axis at the start, the goal, and the body's ends: 0.3 m
    ext = body_extent()
    assert ext.length == pytest.approx(1.7, abs=1e-3)
    yaw = w.start[2]
    nx, ny = -math.sin(yaw), math.cos(yaw)
    for s in (-ext.back, 0.0, 0.6, 0.6 + ext.front):
        cx, cy = w.start[0] + s * math.cos(yaw), w.start[1] + s * math.sin(yaw)
        probe = LineString([(cx - nx, cy - ny), (cx + nx, cy + ny)])
        free = probe.difference(w.obstacle_union)
        piece = min(free.geoms if hasattr(free, "geoms") else [free], key=lambda g: g.distance(Point(cx, cy)))
        assert piece.length == pytest.approx(0.3, abs=1e-6)


def test_corridor_room_turn_geometry():
    w = load_map(ROOT / "maps/corridor_room_turn.yaml", settings=load_world_settings())
    ext = body_extent()
    # the tail of the straight start body is inside the first corridor (0.5 m wide)
    tail = (w.start[0] - ext.back, w.start[1])
    assert clearance(w, *tail) == pytest.approx(0.25, abs=1e-6)
    # the room fits the body rotating about its CoM somewhere (a disc of radius max(front, back) + margin)
    room_centre = (1.3, 0.0)
    assert clearance(w, *room_centre) >= max(ext.front, ext.back) + 0.05
    assert 2.0 <= math.dist(w.start[:2], w.goal) <= 3.0


def test_scattered_has_all_kinds():
    w = load_map(ROOT / "maps/scattered.yaml", settings=load_world_settings())
    kinds = {o.kind for o in w.obstacles}
    assert kinds == {"polygon", "circle", "box"}
    assert (w.bounds[2] - w.bounds[0], w.bounds[3] - w.bounds[1]) == (8.0, 8.0)
    assert math.dist(w.start[:2], w.goal) == pytest.approx(3.0)


# ---- geometry helpers ----------------------------------------------------------------------------


def test_obstacle_geometry_and_distance():
    w = parse_map(VALID, "v.yaml", settings=load_world_settings())
    circ, bx, poly = w.obstacles
    assert [o.line for o in w.obstacles] == [7, 8, 9]
    assert circ.params == {"center": (2.0, 2.0), "radius": 0.3}
    # the circle's polygon circumscribes the circle, closely
    assert circ.geometry.buffer(1e-9).contains(Point(2, 2).buffer(0.3, quad_segs=256))
    assert circ.geometry.area == pytest.approx(math.pi * 0.09, rel=1e-3)
    assert signed_distance(circ, 2.0, 2.5) == pytest.approx(0.2)
    assert signed_distance(circ, 2.0, 2.1) == pytest.approx(-0.2)
    assert bx.geometry.area == pytest.approx(0.08)
    assert bx.geometry.centroid.x == pytest.approx(-2) and bx.geometry.centroid.y == pytest.approx(2)
    assert signed_distance(poly, 2.2, -2.5) == pytest.approx(0.5)
    assert signed_distance(poly, 2.2, -1.9) < 0
    assert free_area(w) == pytest.approx(36 - sum(o.geometry.area for o in w.obstacles), rel=1e-9)


def test_body_extent_and_footprint():
    ext = body_extent()
    # head 1.0 kg, 11 links of 0.45 kg, 1.7/11 m apart: CoM 0.771 m behind the head
    assert ext.front == pytest.approx(0.45 * 1.7 / 11 * 66 / 5.95, rel=1e-4)
    assert ext.length == pytest.approx(1.7, abs=1e-4)
    fp = body_footprint((1.0, 2.0, math.pi / 2), ext, 0.05)
    minx, miny, maxx, maxy = fp.bounds
    assert (minx, maxx) == pytest.approx((0.95, 1.05))
    assert (miny, maxy) == pytest.approx((2.0 - ext.back - 0.05, 2.0 + ext.front + 0.05))


def test_explicit_clearance_argument():
    text = VALID + "  - circle: {center: [0, 1.85], radius: 0.3}\n"
    with pytest.raises(InvalidInput, match="closer than the clearance 0.1 m"):
        parse_map(text, "v.yaml", settings=load_world_settings())
    with pytest.raises(InvalidInput, match="closer than the clearance 0.2 m"):
        parse_map(VALID + "  - circle: {center: [0, 1.95], radius: 0.3}\n", "v.yaml", clearance=0.2, settings=load_world_settings())
    assert parse_map(text, "v.yaml", clearance=0.0, settings=load_world_settings()).goal == (0.0, 1.5)


def test_name_defaults_to_stem_and_goal_heading(tmp_path):
    f = tmp_path / "my_map.yaml"
    f.write_text(_replace(_replace(VALID, "name: t\n", ""), "goal: [0, 1.5]", "goal: [0, 1.5, 0.7]"))
    w = load_map(f, settings=load_world_settings())
    assert w.name == "my_map" and w.goal == (0.0, 1.5) and w.goal_heading == 0.7
    assert w.file == str(f)


def test_gap_body_fits_only_near_the_straight_crossing():
    w = load_map(ROOT / "maps/gap.yaml", settings=load_world_settings())
    ext = body_extent()
    sx, sy, yaw = w.start
    gx, gy = w.goal
    x_cross = sx + (gx - sx) * (0 - sy) / (gy - sy)  # where the straight start-goal line meets y = 0
    assert x_cross == pytest.approx(1.0)
    fits = [
        not body_footprint((x, 0.0, yaw), ext, 0.05).intersects(w.obstacle_union)
        for x in np.arange(-0.3, 2.1, 0.01)
    ]
    xs = np.arange(-0.3, 2.1, 0.01)[fits]
    # the held-heading body fits through the gap only for CoM x in a band around the crossing
    assert 0.6 < xs.min() < 0.75 and 1.2 < xs.max() < 1.35
    assert xs.min() < x_cross < xs.max()
    # but the CoM alone (with the planning clearance) could pass almost anywhere in the gap
    assert clearance(w, 0.0, 0.0) >= planning_clearance()


def test_scattered_goal_reachable_by_heading_held_sidewinding():
    """The straight body, heading held, swept along the straight start-goal line hits no obstacle."""
    w = load_map(ROOT / "maps/scattered.yaml", settings=load_world_settings())
    ext = body_extent()
    sx, sy, yaw = w.start
    for s in np.linspace(0, 1, 61):
        x, y = sx + s * (w.goal[0] - sx), sy + s * (w.goal[1] - sy)
        assert not body_footprint((x, y, yaw), ext, 0.05).intersects(w.obstacle_union), s
    # and the obstacles are close enough to matter: some lie within 1.5 m of that line
    line = LineString([w.start[:2], w.goal])
    assert sum(o.geometry.distance(line) < 1.5 for o in w.obstacles) >= 4


@pytest.mark.parametrize(("written", "hint"), [("1e-3", "write 1.0e-3"), ("25e-2", "write 25.0e-2"), ("'1.0e-3'", "without quotes")])
def test_a_number_yaml_reads_as_text_gets_a_hint(written: str, hint: str) -> None:
    """YAML 1.1 (yaml.safe_load) reads 1e-3 as a string; the error says how to write it as a number,
    and the suggested spelling loads as that number."""
    text = f"bounds: [0, 0, 5, 5]\nstart: [1, 1, 0]\ngoal: [3, 3]\nobstacles:\n  - circle: {{center: [4, 4], radius: {written}}}\n"
    with pytest.raises(InvalidInput, match=r":5: obstacles\[0\]\.circle\.radius: expected a number, got the string") as e:
        parse_map(text, "m.yaml", settings=load_world_settings())
    assert hint in str(e.value)
    if "write " in hint:
        assert parse_map(text.replace(written, hint.split("write ")[1]), "m.yaml", settings=load_world_settings()).obstacles
