"""The rigid-box SE(2) check (cobra_cli.world.feasibility) and the families that keep only maps it
passes (gap-wall, corridor-entry, l-corridor, slalom)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.errors import InvalidInput
from cobra_cli.world.feasibility import BodyCheckSettings, body_path_exists, box_validity, path_valid
from cobra_cli.world.generate import (
    BODY_KINDS,
    DIFFICULTIES,
    family_of,
    generate_map,
    generation_summary,
    load_generate_settings,
)
from cobra_cli.world.mapfile import body_extent, load_world_settings, parse_map

NEW = BODY_KINDS
FAST = BodyCheckSettings(max_iterations=4000, time_limit_s=20.0)


def _gap_map(gap: float, yaw: float = 1.2, x: float = 0.0) -> str:
    h = 2.5
    return (
        f"bounds: [-{h}, -{h}, {h}, {h}]\nstart: [{x}, -1.4, {yaw}]\ngoal: [0.2, 1.2]\nobstacles:\n"
        f"  - box: {{center: [{(-h - gap / 2) / 2}, 0.0], size: [{h - gap / 2}, 0.15], yaw: 0.0}}\n"
        f"  - box: {{center: [{(h + gap / 2) / 2}, 0.0], size: [{h - gap / 2}, 0.15], yaw: 0.0}}\n"
    )


def test_box_check_passes_a_gap_the_box_fits_and_refuses_one_it_does_not():
    ok = parse_map(_gap_map(0.8, yaw=1.5, x=1.2), "ok.yaml", settings=load_world_settings())
    r = body_path_exists(ok, FAST)
    assert r.found and r.path is not None and r.iterations > 0
    assert math.dist(r.path[-1][:2], ok.goal) <= ok.goal_tolerance + 1e-9
    assert np.allclose(r.path[0], ok.start)
    assert path_valid(ok, r.path, FAST)  # the exact box, densely along the path
    assert len(r.path) > 2  # the straight start-goal motion crosses the wall
    narrow = parse_map(_gap_map(0.2), "narrow.yaml", settings=load_world_settings())
    r = body_path_exists(narrow, FAST)
    assert not r.found and "half width" in r.reason


def test_box_check_refuses_a_gap_just_wider_than_the_box():
    """0.31 m: wider than the box (0.30 m), so the CoM test passes, but narrower than the box grown by
    half the check step on each side: RRTConnect's budget runs out (not found)."""
    tight = parse_map(_gap_map(0.31), "tight.yaml", settings=load_world_settings())
    st = dataclasses.replace(FAST, max_iterations=300)
    r = body_path_exists(tight, st)
    assert not r.found and r.iterations == 300


def test_box_check_is_deterministic_and_takes_any_heading():
    w = parse_map(_gap_map(0.8, yaw=1.5, x=1.2), "g.yaml", settings=load_world_settings())
    a, b = body_path_exists(w, FAST), body_path_exists(w, FAST)
    assert a.found and a.iterations > 0 and a.iterations == b.iterations and np.array_equal(a.path, b.path)
    # the same start heading written a turn further on (OMPL's SE(2) takes only [-pi, pi])
    turned = parse_map(_gap_map(0.8, yaw=1.5 + 2 * math.pi, x=1.2), "t.yaml", settings=load_world_settings())
    c = body_path_exists(turned, FAST)
    assert c.found and c.iterations == a.iterations and np.allclose(c.path[1:], a.path[1:])


def test_box_check_refuses_a_start_where_the_box_does_not_fit():
    # the loader's body (0.1 m wide) fits 0.1 m from the wall; the 0.3 m box does not
    text = _gap_map(0.6, yaw=0.0).replace("start: [0.0, -1.4, 0.0]", "start: [1.2, -0.2, 0.0]")
    w = parse_map(text, "s.yaml", settings=load_world_settings())
    r = body_path_exists(w, FAST)
    assert not r.found and "start" in r.reason


def test_box_validity_is_the_box_of_the_settings():
    w = parse_map(_gap_map(0.6), "g.yaml", settings=load_world_settings())
    ext = body_extent()
    v = box_validity(w, BodyCheckSettings())
    c = v.corners(0.0, 0.0, 0.0)
    assert c[:, 0].max() == pytest.approx(ext.front + 0.1) and c[:, 0].min() == pytest.approx(-ext.back - 0.1)
    assert c[:, 1].max() - c[:, 1].min() == pytest.approx(0.3)
    assert v(0.0, -1.0, 0.0) and not v(0.0, -0.2, 0.0)  # 0.15 - 0.075 from the wall's face: touches


@functools.cache
def _gen(kind: str, seed: int, difficulty: str = "moderate"):
    return generate_map(kind, seed, difficulty=difficulty, settings=load_generate_settings(), world_settings=load_world_settings())


@pytest.mark.parametrize("kind", NEW)
def test_new_families_give_box_feasible_maps_reproducibly(kind):
    st = load_generate_settings()
    for seed in (1, 2):
        gm = _gen(kind, seed)
        assert family_of(gm.name) == f"{kind}-moderate"
        assert gm.body_check is not None and gm.body_check.found
        assert path_valid(gm.world, gm.body_check.path, st.body_check)
        assert math.dist(gm.body_check.path[-1][:2], gm.world.goal) <= gm.world.goal_tolerance + 1e-9
        assert f"{gm.attempt} rejected draws before this one, {gm.body_rejects} of them by the box check" in gm.text
    assert generate_map(kind, 2, settings=load_generate_settings(), world_settings=load_world_settings()).text == gm.text  # drawn again, not from the cache
    assert _gen(kind, 1).text != gm.text


def test_gap_wall_gap_is_narrower_than_the_body_and_the_start_turned_to_it():
    st = load_generate_settings().gap_wall
    ext = body_extent()
    for seed in (1, 2):
        w = _gen("gap-wall", seed).world
        (a, b) = (o.geometry for o in w.obstacles)
        gap = a.distance(b)
        lo, hi = st.levels["moderate"].gap_m
        assert lo - 2e-3 <= gap <= hi + 2e-3 and gap < ext.length
        ca, cb = a.centroid, b.centroid
        wall = math.atan2(cb.y - ca.y, cb.x - ca.x)
        ang = abs(math.degrees(math.asin(abs(math.sin(w.start[2] - wall)))))
        assert st.start_angle_deg[0] - 0.1 <= ang <= st.start_angle_deg[1] + 0.1


def test_corridor_entry_has_a_narrow_corridor_and_both_variants():
    """Along the box path (sampled every 2 cm), the free width across the body somewhere is at most the
    level's corridor width; the seeds give both entries (from a room, from open ground)."""
    from shapely.geometry import LineString, Point

    lo, hi = load_generate_settings().corridor_entry.levels["moderate"].width_m
    variants = set()
    for seed in (1, 2, 3):
        gm = _gen("corridor-entry", seed)
        variants.add("room" if "Entered from room" in gm.text else "open")
        walls = gm.world.obstacle_union
        narrowest = math.inf
        for a, b in zip(gm.body_check.path[:-1], gm.body_check.path[1:], strict=True):
            for f in np.linspace(0, 1, max(2, int(math.dist(a[:2], b[:2]) / 0.02))):
                x, y = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
                h = math.atan2(b[1] - a[1], b[0] - a[0]) if math.dist(a[:2], b[:2]) > 1e-6 else a[2]
                n = (-math.sin(h), math.cos(h))
                cut = LineString([(x - 2 * n[0], y - 2 * n[1]), (x + 2 * n[0], y + 2 * n[1])]).difference(walls)
                piece = min(getattr(cut, "geoms", [cut]), key=lambda g: g.distance(Point(x, y)))
                narrowest = min(narrowest, piece.length)
        assert lo - 0.01 <= narrowest <= hi + 0.01, seed
    assert variants == {"room", "open"}


def test_rejected_draws_are_counted_and_refusals_name_the_box_check():
    st = load_generate_settings()
    starved = dataclasses.replace(st, max_attempts=2, body_check=dataclasses.replace(st.body_check, max_iterations=1))
    with pytest.raises(InvalidInput, match=r"no valid map in 2 attempts \(2 refused by the rigid-box check"):
        generate_map("slalom", 0, settings=starved, world_settings=load_world_settings())
    # a family whose draws the box check refuses now and then: the counts add up
    made = [_gen("gap-wall", s) for s in (1, 2)]
    assert all(m.body_rejects <= m.attempt for m in made)
    line = generation_summary(made)
    assert line.startswith(f"gap-wall-moderate: 2 maps, {sum(m.attempt for m in made)} rejected draws")


def test_generate_map_command_reports_rejections_and_writes_many(tmp_path):
    r = CliRunner().invoke(app, ["generate-map", "--kind", "corridor-entry", "--seed", "1", "-o", str(tmp_path / "g.yaml")])
    assert r.exit_code == 0, r.output
    assert "accepted after" in r.output and "by the rigid-box check" in r.output
    out = tmp_path / "many"
    r = CliRunner().invoke(app, ["generate-map", "--kind", "l-corridor", "--seed", "1", "--count", "2", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["l-corridor-moderate-s0001.yaml", "l-corridor-moderate-s0002.yaml"]
    assert "l-corridor-moderate: 2 maps" in r.output
    assert (out / "l-corridor-moderate-s0002.yaml").read_text() == _gen("l-corridor", 2).text


@pytest.mark.slow
@pytest.mark.parametrize("kind", BODY_KINDS)
@pytest.mark.parametrize("difficulty", DIFFICULTIES)
def test_every_level_gives_box_feasible_maps(kind, difficulty):
    st = load_generate_settings()
    for seed in (3, 4):
        gm = _gen(kind, seed, difficulty)
        assert gm.body_check.found and path_valid(gm.world, gm.body_check.path, st.body_check)
