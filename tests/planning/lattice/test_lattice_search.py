"""Footprint collision, the lattice search, the no-path case and the corridor around the footprints."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from cobra_cli.planning.lattice.collision import HybridChecker, SdfChecker, ShapelyChecker
from cobra_cli.planning.lattice.footprint import from_frame
from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.planning.lattice.stage import contain_footprints, lattice_corridor_record, lattice_path_record
from cobra_cli.planning.settings import load_planning_settings
from cobra_cli.world.mapfile import load_map, load_world_settings, parse_map

ROOT = Path(__file__).resolve().parents[3]


def _direct_free(world, fp_local, pose, margin: float) -> bool:
    """The reference: the placed footprint against the exact obstacles and the bounds, with shapely."""
    fp = Polygon(from_frame(np.asarray(fp_local.exterior.coords), pose))
    x0, y0, x1, y1 = world.bounds
    if not shapely.box(x0 + margin, y0 + margin, x1 - margin, y1 - margin).covers(fp):
        return False
    return all(fp.distance(o.geometry) > margin for o in world.obstacles)


def test_collision_checkers_agree_with_a_direct_shapely_check(table, lattice_settings) -> None:
    world = load_map(ROOT / "maps/scattered.yaml", settings=load_world_settings())
    fps = [p.footprint for p in table.primitives]
    m = lattice_settings.margin_m
    exact = ShapelyChecker(world, fps, m)
    hybrid = HybridChecker(world, fps, m, lattice_settings.sdf_resolution_m, covers=table.covers)
    sdf = SdfChecker(world, fps, m, lattice_settings.sdf_resolution_m)
    rng = np.random.default_rng(7)
    x0, y0, x1, y1 = world.bounds
    prims = list(table.successors("sidewind-left"))
    n_free = n_far = 0
    for _ in range(60):
        pose = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi))
        ref = np.array([_direct_free(world, table.primitives[i].footprint, pose, m) for i in prims])
        assert np.array_equal(exact.free(prims, pose), ref)
        assert np.array_equal(hybrid.free(prims, pose), ref)
        s = sdf.free(prims, pose)
        assert not np.any(s & ~ref)  # conservative: never free where the exact check collides
        for i, j in enumerate(prims):  # and free where the footprint is well clear
            fp = Polygon(from_frame(np.asarray(table.primitives[j].footprint.exterior.coords), pose))
            far = ref[i] and all(fp.distance(o.geometry) > m + 0.15 for o in world.obstacles) and \
                shapely.box(x0 + m + 0.15, y0 + m + 0.15, x1 - m - 0.15, y1 - m - 0.15).covers(fp)
            n_far += far
            assert s[i] or not far
        n_free += int(ref.sum())
    assert n_free > 20 and n_far > 5  # both outcomes were exercised
    assert hybrid.stats["exact"] < hybrid.stats["grid_free"] + hybrid.stats["grid_hit"]  # the prefilter decides most


def _check_plan(world, plan, margin: float) -> None:
    K = len(plan.gaits)
    assert plan.poses.shape == (K + 1, 3) and len(plan.durations) == K and len(plan.footprints) == K
    np.testing.assert_allclose(plan.t, np.concatenate([[0.0], np.cumsum(plan.durations)]))
    assert plan.predicted_time_s == pytest.approx(plan.t[-1])
    np.testing.assert_allclose(plan.poses[0], world.start)
    assert np.hypot(*(plan.poses[-1, :2] - np.asarray(world.goal))) <= world.goal_tolerance + 1e-9
    x0, y0, x1, y1 = world.bounds
    for fp in plan.footprints:
        assert shapely.box(x0, y0, x1, y1).covers(fp)
        assert all(fp.distance(o.geometry) >= margin - 1e-9 for o in world.obstacles)


@pytest.mark.parametrize("name", ["open_field", "narrow_corridor"])
def test_search_finds_a_collision_free_body_path(name, table, lattice_settings) -> None:
    world = load_map(ROOT / f"maps/{name}.yaml", settings=load_world_settings())
    out = search_lattice(world, table, lattice_settings)
    assert out.plan is not None, out.reason
    _check_plan(world, out.plan, lattice_settings.margin_m)
    assert all(np.array_equal(c.amplitude, table.params[g].amplitude) for c, g in zip(out.plan.params, out.plan.gaits,
                                                                                     strict=True))
    if name == "narrow_corridor":  # 0.3 m wide: only the narrow crawl fits
        assert set(out.plan.gaits) <= {"forward", "backward"}
    # deterministic: the same plan again
    again = search_lattice(world, table, lattice_settings)
    assert again.plan.primitives == out.plan.primitives and np.array_equal(again.plan.poses, out.plan.poses)


def test_search_from_a_given_pose_and_gait(table, lattice_settings) -> None:
    """Replanning from the current pose with a gait in force (no start ramp), to another goal."""
    world = load_map(ROOT / "maps/open_field.yaml", settings=load_world_settings())
    start = (world.start[0], world.start[1], world.start[2])
    out = search_lattice(world, table, lattice_settings, start=start, goal=(world.start[0], world.start[1] + 0.5),
                         start_gait="sidewind-left")
    assert out.plan is not None and out.plan.kinds[0] != "start"
    assert out.plan.primitives[0].startswith("sidewind-left")


# an L of corridors 0.25 m wide: the CoM turns the corner, the 1.9 m body cannot (no gait bends it round)
L_MAP = """
name: l-narrow
bounds: [-1.5, -0.5, 1.5, 2.5]
start: [-0.5, 0.0, 0.0]
goal: [1.0, 1.5]
goal_tolerance: 0.15
obstacles:
  - box: {center: [0.0, -0.3125], size: [3.0, 0.375]}
  - box: {center: [-0.3125, 1.3125], size: [2.375, 2.375]}
  - box: {center: [1.3125, 1.1875], size: [0.375, 2.625]}
"""


def test_no_path_when_only_the_com_fits(tmp_path, table, lattice_settings) -> None:
    world = parse_map(L_MAP, "l_narrow.yaml", settings=load_world_settings())
    out = search_lattice(world, table, lattice_settings)
    assert out.plan is None and "exhausted" in out.reason
    rec = lattice_path_record(world, load_planning_settings(), lattice_settings, table=table)
    assert rec.status == "no_path" and "CoM path exists" in rec.message
    assert rec.sections["lattice"]["com_path_exists"] is True
    # the CLI: exit 1 with that reason, plan.json written with status no_path
    (tmp_path / "l.yaml").write_text(L_MAP)
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "cobra_cli", "plan", str(tmp_path / "l.yaml"), "--out",
                        str(tmp_path / "o"), "--planner", "lattice", "--until", "path"],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=180)
    assert r.returncode == 1 and "CoM path exists" in r.stderr
    d = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert d["status"] == "no_path" and d["planner"] == "lattice"


def test_budget_runs_out_with_a_reason(table, lattice_settings) -> None:
    world = load_map(ROOT / "maps/open_field.yaml", settings=load_world_settings())
    out = search_lattice(world, table, dataclasses.replace(lattice_settings, max_expansions=3))
    assert out.plan is None and "budget" in out.reason and out.expansions <= 3


@pytest.mark.parametrize("name", ["open_field", "gap"])
def test_corridor_contains_every_footprint(name, table, lattice_settings) -> None:
    world = load_map(ROOT / f"maps/{name}.yaml", settings=load_world_settings())
    st = load_planning_settings()
    rec = lattice_corridor_record(world, lattice_path_record(world, st, lattice_settings, table=table), st)
    assert rec.status == "corridor" and rec.nominal_gait[-1] is None
    shapes = [shapely.buffer(p.shape, 1e-6) for p in rec.corridor]
    fps = [Polygon(v) for v in rec.sections["lattice"]["footprints"]]
    assert all(any(s.covers(fp) for s in shapes) for fp in fps)
    assert rec.sections["lattice_corridor"]["uncovered"] == []


def test_contain_footprints_adds_a_hull_polygon_when_none_covers(table) -> None:
    """A corridor too small for a footprint gets the footprint's convex hull as one more polygon."""
    from cobra_cli.planning.corridor import Corridor, polygon_from_vertices

    world = load_map(ROOT / "maps/open_field.yaml", settings=load_world_settings())
    fp = Polygon(from_frame(np.asarray(table.by_name("sidewind-left").footprint.exterior.coords), world.start))
    small = polygon_from_vertices(np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]) + world.start[:2], 0)
    cor = Corridor((small,), np.array([world.start[:2], world.goal]))
    out, report = contain_footprints(cor, [fp], world)
    assert report["hull_polygons_added"] == [0] and len(out.polygons) == 2
    assert any(shapely.buffer(p.shape, 1e-6).covers(fp) for p in out.polygons)


def test_shot_reaches_the_goal_along_a_crawl(table, lattice_settings) -> None:
    """With shots on, a start lined up with a goal straight ahead is solved by one crawl chain whose
    footprints are all free, and the plan is still well formed."""
    world = load_map(ROOT / "maps/narrow_corridor.yaml", settings=load_world_settings())
    st = dataclasses.replace(lattice_settings, shot_range_m=3.0)
    out = search_lattice(world, table, st)
    assert out.plan is not None
    _check_plan(world, out.plan, st.margin_m)
    assert set(out.plan.gaits) <= {"forward", "backward"}


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=180)


def test_check_map_says_whether_a_body_path_exists(tmp_path) -> None:
    (tmp_path / "l.yaml").write_text(L_MAP)
    r = _cli("check-map", "maps/narrow_corridor.yaml", str(tmp_path / "l.yaml"))
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "body path" in ln]
    assert len(lines) == 2 and "yes" in lines[0] and "not found" in lines[1]


def test_lattice_table_cli_prints_the_primitives(table) -> None:
    r = _cli("lattice-table", "--json")
    assert r.returncode == 0, r.stderr
    rows = {row["name"]: row for row in json.loads(r.stdout)}
    assert rows["sidewind-left"]["dy_m"] == pytest.approx(table.by_name("sidewind-left").delta[1])
    assert not any(row["kind"] == "switch" for row in rows.values())  # changes only with --switches
