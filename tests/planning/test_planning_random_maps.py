"""Property tests over random maps: the loader and planner either give a valid path + corridor that
meets every guarantee, or a clean refusal / no_path, and never raise anything else."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.corridor import check_corridor
from cobra_cli.planning.geometry import FreeSpace, ObstacleSet
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.mapfile import load_world_settings, parse_map

ST = PlanningSettings(grid_resolution_m=0.04)
# the gait stage's fallback path (configs/planning.yaml gait_fallback_paths): a clearance cost on the A*
ST_WIDE = PlanningSettings(grid_resolution_m=0.04, astar_preferred_clearance_m=0.85, astar_clearance_weight=3.0)
coord = st.floats(-2.8, 2.8, allow_nan=False)


def f(x: float) -> str:
    """A YAML number (PyYAML reads '1e-14' as a string)."""
    return f"{float(x):.6f}"


@st.composite
def obstacle(draw) -> tuple[str, object]:
    """(YAML item, shapely geometry) of one random obstacle."""
    kind = draw(st.sampled_from(["circle", "box", "polygon", "concave"]))
    cx, cy = draw(coord), draw(coord)
    if kind == "circle":
        r = draw(st.floats(0.05, 0.8))
        return f"  - circle: {{center: [{f(cx)}, {f(cy)}], radius: {f(r)}}}", Point(cx, cy).buffer(r * 1.01)
    if kind == "box":
        w, h, yaw = draw(st.floats(0.05, 2.0)), draw(st.floats(0.05, 2.0)), draw(st.floats(-3.2, 3.2))
        c, s_ = math.cos(yaw), math.sin(yaw)
        loc = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
        geom = Polygon([(cx + c * x - s_ * y, cy + s_ * x + c * y) for x, y in loc])
        return f"  - box: {{center: [{f(cx)}, {f(cy)}], size: [{f(w)}, {f(h)}], yaw: {f(yaw)}}}", geom
    n = draw(st.integers(3, 7))
    ang = np.sort(np.array(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True))))
    rad = np.array(draw(st.lists(st.floats(0.1, 0.9), min_size=n, max_size=n)))
    if kind == "polygon":
        rad = np.full(n, rad.mean())
    pts = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a, r in zip(ang, rad, strict=True)]
    pts = [(float(f(x)), float(f(y))) for x, y in pts]
    items = ", ".join(f"[{f(x)}, {f(y)}]" for x, y in pts)
    return f"  - polygon: [{items}]", Polygon(pts)


@st.composite
def world_text(draw) -> str:
    """Random map; obstacles that would make the loader refuse the start (body) or goal are dropped,
    so that most examples are valid maps with several obstacles."""
    sx, sy, gx, gy = (draw(st.floats(-1.9, 1.9)) for _ in range(4))
    yaw = draw(st.floats(-3.2, 3.2))
    body = LineString([(sx + 1.0 * math.cos(yaw), sy + 1.0 * math.sin(yaw)),
                       (sx - 1.0 * math.cos(yaw), sy - 1.0 * math.sin(yaw))]).buffer(0.1)
    keep_out = body.union(Point(sx, sy).buffer(0.15)).union(Point(gx, gy).buffer(0.15))
    obs = [item for item, geom in draw(st.lists(obstacle(), min_size=1, max_size=10))
           if geom.is_valid and not geom.intersects(keep_out)]
    text = f"bounds: [-3.0, -3.0, 3.0, 3.0]\nstart: [{f(sx)}, {f(sy)}, {f(yaw)}]\ngoal: [{f(gx)}, {f(gy)}]\n"
    if obs:
        text += "obstacles:\n" + "\n".join(obs) + "\n"
    return text


@pytest.mark.parametrize("cfg", [ST, ST_WIDE], ids=["shortest", "clearance-cost"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(text=world_text())
def test_random_maps_plan_or_refuse_cleanly(cfg: PlanningSettings, text: str) -> None:
    try:
        world = parse_map(text, "random.yaml", ST.clearance_m, settings=load_world_settings())
    except InvalidInput:
        assume(False)  # a clean refusal by the loader
        return
    rec = plan_corridor(world, plan_path(world, cfg), cfg)
    if cfg is ST_WIDE:  # the clearance cost never loses a path the shortest-path search finds, nor invents one
        assert (rec.status == "no_path") == (plan_path(world, ST).status == "no_path")
    if rec.status == "no_path":
        assert rec.nominal_path is None and rec.corridor is None
        return
    assert rec.status == "corridor"
    path = rec.nominal_path
    assert np.allclose(path[0], world.start[:2]) and np.allclose(path[-1], world.goal)
    assert FreeSpace.from_world(world, ST.clearance_m).path_valid(path)
    cor = rec.corridor_object()
    assert check_corridor(cor, ObstacleSet.from_world(world)) == []
    for i, poly in enumerate(cor.polygons):
        sh = Polygon(poly.vertices)
        s = poly.segment_index
        assert sh.buffer(1e-9).contains(LineString(cor.path[s : s + 2]))
        for o in world.obstacles:
            if o.kind == "circle":
                assert sh.exterior.distance(Point(o.params["center"])) >= o.params["radius"] - 1e-9
                assert not sh.contains(Point(o.params["center"]))
            else:
                assert sh.intersection(o.geometry).area <= 1e-12
        if i:
            assert Polygon(cor.polygons[i - 1].vertices).intersection(sh).area > 1e-6
