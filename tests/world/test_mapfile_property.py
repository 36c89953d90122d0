"""Property tests: random maps either load to a World satisfying the invariants or raise InvalidInput;
random text and bytes raise InvalidInput (or, rarely, are a valid map), never anything else."""

from __future__ import annotations

import math

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from cobra_cli.errors import InvalidInput
from cobra_cli.world.mapfile import (
    body_extent,
    body_footprint,
    decode_map_bytes,
    load_world_settings,
    parse_map,
    planning_clearance,
    signed_distance,
)
from cobra_cli.world.model import World

SETTINGS = load_world_settings()
CLEARANCE = planning_clearance()
EXTENT = body_extent()

coord = st.floats(-6, 6, allow_nan=False).map(lambda v: round(v, 3))
positive = st.floats(0.01, 2.0).map(lambda v: round(v, 3))
# mostly sensible numbers, sometimes something bad
bad_value = st.sampled_from([float("nan"), float("inf"), -1.0, 0.0, True, "1", None, [1, 2], {"a": 1}, 1e30])
num = st.one_of(coord, coord, coord, coord, coord, coord, bad_value)
pos = st.one_of(positive, positive, positive, positive, positive, bad_value)


def pt(n=2):
    return st.one_of(st.lists(num, min_size=n, max_size=n), st.lists(num, min_size=0, max_size=4))


circle = st.fixed_dictionaries({"center": pt(), "radius": pos}).map(lambda d: {"circle": d})
box_obs = st.fixed_dictionaries(
    {"center": pt(), "size": st.lists(pos, min_size=2, max_size=2)}, optional={"yaw": num}
).map(lambda d: {"box": d})
polygon = st.lists(st.lists(coord, min_size=2, max_size=2), min_size=2, max_size=7).map(
    lambda p: {"polygon": p}
)
weird_obs = st.one_of(
    st.just({"cirle": {"center": [0, 0], "radius": 1}}),
    st.just({"circle": {"center": [0, 0], "radius": 1}, "box": {}}),
    st.just(3),
    st.just({"circle": {"center": [0, 0], "radius": 1, "extra": 1}}),
)
obstacle = st.one_of(circle, circle, box_obs, box_obs, polygon, polygon, weird_obs)


@st.composite
def maps(draw):
    """Mostly well-formed maps (so that many load), with random geometry and occasional bad values."""
    x0, y0 = draw(coord), draw(coord)
    w, h = draw(st.one_of(st.floats(3, 10), st.floats(3, 10), st.floats(-0.5, 3))), draw(st.floats(3, 10))
    m: dict = {
        "bounds": [x0, y0, round(x0 + w, 3), round(y0 + h, 3)]
        if draw(st.integers(0, 9)) != 9
        else draw(pt(4))
    }

    def inside(n, lo=0.03):
        fx, fy = draw(st.floats(lo, 1 - lo)), draw(st.floats(lo, 1 - lo))
        p = [round(x0 + fx * w, 3), round(y0 + fy * h, 3)]
        if n == 3:
            p.append(round(draw(st.floats(-math.pi, math.pi)), 3))
        return p

    m["start"] = inside(3, 0.3) if draw(st.integers(0, 9)) != 9 else draw(pt(3))
    m["goal"] = inside(draw(st.sampled_from([2, 2, 3]))) if draw(st.integers(0, 9)) != 9 else draw(pt(2))
    if draw(st.booleans()):
        m["goal_tolerance"] = draw(pos)
    if draw(st.booleans()):
        obs = []
        for _ in range(draw(st.integers(0, 6))):
            kind = draw(st.integers(0, 9))
            c = inside(2)
            if kind < 4:
                obs.append({"circle": {"center": c, "radius": draw(st.floats(0.05, 1.0))}})
            elif kind < 7:
                obs.append({"box": {"center": c, "size": [draw(positive), draw(positive)], "yaw": draw(num)}})
            elif kind < 9:
                obs.append(
                    {
                        "polygon": [
                            [c[0] + dx, c[1] + dy]
                            for dx, dy in draw(
                                st.lists(
                                    st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=2, max_size=6
                                )
                            )
                        ]
                    }
                )
            else:
                obs.append(draw(obstacle))
        m["obstacles"] = obs
    if draw(st.integers(0, 4)) == 4:
        m["corridor"] = draw(
            st.lists(st.lists(st.lists(coord, min_size=2, max_size=2), min_size=2, max_size=6), max_size=3)
        )
        if draw(st.booleans()):  # a box corridor around start and goal, convex
            xs = [m["start"][:1], m["goal"][:1]]
            ys = [m["start"][1:2], m["goal"][1:2]]
            xs, ys = [v for p in xs for v in p], [v for p in ys for v in p]
            if (
                len(xs) == 2
                and len(ys) == 2
                and all(isinstance(v, float) and math.isfinite(v) for v in xs + ys)
            ):
                a, b, c_, d = min(xs) - 0.1, min(ys) - 0.1, max(xs) + 0.1, max(ys) + 0.1
                m["corridor"] = [[[a, b], [c_, b], [c_, d], [a, d]]]
    if draw(st.integers(0, 8)) == 8:
        m[draw(st.sampled_from(["obstacle", "name", "goals", "corridors"]))] = draw(
            st.sampled_from([1, "x", None, []])
        )
    for key in list(m):
        if draw(st.integers(0, 15)) == 15:
            del m[key]
    return m


def _check_world(w: World) -> None:
    xmin, ymin, xmax, ymax = w.bounds
    assert all(math.isfinite(v) for v in w.bounds) and xmin < xmax and ymin < ymax
    for x, y in (w.start[:2], w.goal):
        assert xmin < x < xmax and ymin < y < ymax
    assert all(math.isfinite(v) for v in (*w.start, *w.goal))
    assert w.goal_tolerance > 0 and math.isfinite(w.goal_tolerance)
    fp = body_footprint(w.start, EXTENT, SETTINGS.body_margin_m)
    assert box(*w.bounds).contains(fp)
    for o in w.obstacles:
        assert o.kind in ("polygon", "circle", "box")
        assert isinstance(o.geometry, Polygon) and o.geometry.is_valid and o.geometry.area > 0
        assert signed_distance(o, *w.start[:2]) >= CLEARANCE
        assert signed_distance(o, *w.goal) >= CLEARANCE
        assert not fp.intersects(o.geometry)
        if o.kind == "circle":
            assert o.params["radius"] > 0
        if o.kind == "box":
            assert min(o.params["size"]) > 0
    if w.corridor is not None:
        assert len(w.corridor) >= 1
        for v in w.corridor:
            p = Polygon(v)
            assert v.shape[0] >= 3 and p.is_valid and p.area > 0
            assert p.convex_hull.area - p.area <= 1e-9 * max(1.0, p.area)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps())
def test_random_maps_load_or_refuse(m):
    text = yaml.safe_dump(m, default_flow_style=None)
    try:
        w = parse_map(text, "rand.yaml", settings=load_world_settings())
    except InvalidInput as exc:
        msg = str(exc)
        assert msg.startswith("rand.yaml") and "\n" not in msg
        return
    _check_world(w)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(coord, min_size=2, max_size=2),
    st.lists(st.tuples(coord, coord, positive), max_size=8),
    st.floats(-math.pi, math.pi),
)
def test_random_circle_fields_mostly_valid(goal, circles, yaw):
    """Well-formed maps (only geometry is random): loads exactly when the geometric rules hold."""
    m = {
        "bounds": [-7, -7, 7, 7],
        "start": [0.0, 0.0, round(yaw, 4)],
        "goal": goal,
        "obstacles": [{"circle": {"center": [x, y], "radius": r}} for x, y, r in circles],
    }
    try:
        w = parse_map(yaml.safe_dump(m), "c.yaml", settings=load_world_settings())
    except InvalidInput as exc:
        msg = str(exc)
        assert msg.startswith("c.yaml:") and ("start" in msg or "goal" in msg)
        return
    _check_world(w)
    assert len(w.obstacles) == len(circles)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_random_text_never_crashes(text):
    try:
        w = parse_map(text, "t.yaml", settings=load_world_settings())
    except InvalidInput as exc:
        assert "\n" not in str(exc)
        return
    _check_world(w)


yamlish = st.lists(
    st.sampled_from(
        [
            "bounds:",
            "start:",
            "goal:",
            "obstacles:",
            "corridor:",
            "- ",
            "[",
            "]",
            "{",
            "}",
            ", ",
            ": ",
            "\n",
            "  ",
            "circle:",
            "box:",
            "polygon:",
            "center:",
            "radius:",
            "1",
            "-2.5",
            ".nan",
            ".inf",
            "&a ",
            "*a",
            "!!float ",
            "!!python/name:os.system",
            "'",
            '"',
            "#",
            "<<: ",
            "---\n",
            "~",
            "2001-02-30",
            "0x1F",
            "1e5",
        ]
    ),
    max_size=40,
).map("".join)


@settings(max_examples=400, deadline=None)
@given(yamlish)
def test_yamlish_text_never_crashes(text):
    try:
        w = parse_map(text, "y.yaml", settings=load_world_settings())
    except InvalidInput as exc:
        assert "\n" not in str(exc)
        return
    _check_world(w)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_crash(raw):
    try:
        w = parse_map(decode_map_bytes(raw, "b.yaml"), "b.yaml", settings=load_world_settings())
    except InvalidInput as exc:
        assert str(exc).startswith("b.yaml") and "\n" not in str(exc)
        return
    _check_world(w)
