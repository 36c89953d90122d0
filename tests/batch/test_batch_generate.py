"""Generated map families (cobra_cli.world.generate, `cobra generate-map`)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import pytest
from shapely.geometry import Point
from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.errors import InvalidInput
from cobra_cli.world.generate import (
    BODY_KINDS,
    DIFFICULTIES,
    KINDS,
    family_of,
    generate_map,
    load_generate_settings,
)
from cobra_cli.world.mapfile import body_extent, body_footprint, load_map, load_world_settings

# the families with the rigid-box check are tested (faster, on fewer seeds) in tests/world/test_feasibility.py
PLAIN = tuple(k for k in KINDS if k not in BODY_KINDS)


@pytest.mark.parametrize("kind", PLAIN)
@pytest.mark.parametrize("difficulty", DIFFICULTIES)
def test_each_family_writes_maps_the_loader_accepts(tmp_path, kind, difficulty):
    for seed in range(4):
        gm = generate_map(kind, seed, difficulty=difficulty, settings=load_generate_settings(), world_settings=load_world_settings())
        path = tmp_path / f"{gm.name}.yaml"
        path.write_text(gm.text)
        world = load_map(path, settings=load_world_settings())
        assert world.name == f"{kind}-{difficulty}-s{seed:04d}"
        assert family_of(world.name) == f"{kind}-{difficulty}"
        assert world.obstacles, "every family has obstacles"
        assert world.start == gm.world.start and world.goal == gm.world.goal


@pytest.mark.parametrize("kind", PLAIN)
def test_same_seed_same_map_other_seed_other_map(kind):
    a = generate_map(kind, 11, settings=load_generate_settings(), world_settings=load_world_settings())
    b = generate_map(kind, 11, settings=load_generate_settings(), world_settings=load_world_settings())
    c = generate_map(kind, 12, settings=load_generate_settings(), world_settings=load_world_settings())
    assert a.text == b.text
    assert a.text != c.text


def test_clutter_leaves_the_start_open_and_a_modest_goal_distance():
    st = load_generate_settings().clutter
    ext = body_extent()
    for seed in range(15):
        w = generate_map("clutter", seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        d = math.dist(w.start[:2], w.goal)
        assert st.start_goal_distance_m[0] - 1e-3 <= d <= st.start_goal_distance_m[1] + 1e-3
        body = body_footprint(w.start, ext, 1e-6)
        for o in w.obstacles:
            assert o.geometry.distance(Point(w.start[:2])) >= st.start_clear_radius_m - 2e-3
            assert o.geometry.distance(body) >= st.start_body_margin_m - 2e-3
            assert o.geometry.distance(Point(w.goal)) >= st.goal_clear_radius_m - 2e-3


def test_goal_body_margin_leaves_the_body_room_at_the_goal():
    """With clutter.goal_body_margin_m set, the straight body on the goal has that room at some heading,
    as `cobra check-map` and plan.json measure it (planning.goal_pose.goal_room); off (the default), the
    seeds whose goal has less room keep their maps (the benchmark's maps are not redrawn)."""
    from cobra_cli.planning.geometry import ObstacleSet
    from cobra_cli.planning.goal_pose import goal_room
    from cobra_cli.planning.settings import load_planning_settings

    st = load_generate_settings()
    assert st.clutter.goal_body_margin_m is None
    margin = 0.3
    roomy = dataclasses.replace(st, clutter=dataclasses.replace(st.clutter, goal_body_margin_m=margin))
    ps, ext = load_planning_settings(), body_extent()

    def room(w):
        return goal_room(w, ObstacleSet.from_world(w), ps, ext.front, ext.back)[0]

    tight = 0
    for seed in (4, 5, 6, 20, 34, 45):  # seeds whose default map leaves the goal body < 0.3 m
        default = generate_map("clutter", seed, settings=load_generate_settings(), world_settings=load_world_settings())
        asked = generate_map("clutter", seed, settings=roomy, world_settings=load_world_settings())
        tight += room(default.world) < margin
        assert room(asked.world) >= margin - 2e-3  # shapely's 64-gon circles against exact ones
        assert asked.text != default.text
    assert tight == 6
    with pytest.raises(InvalidInput, match="goal_body_margin_m"):
        dataclasses.replace(st.clutter, goal_body_margin_m=-0.1)


def test_difficulty_adds_clutter():
    def mean_count(level):
        return sum(len(generate_map("clutter", s, difficulty=level, settings=load_generate_settings(), world_settings=load_world_settings()).world.obstacles) for s in range(8)) / 8

    assert mean_count("easy") < mean_count("moderate") < mean_count("hard")


def test_corridor_goal_lies_ahead_along_the_body():
    for seed in range(8):
        w = generate_map("corridor", seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        sx, sy, yaw = w.start
        ahead = (w.goal[0] - sx) * math.cos(yaw) + (w.goal[1] - sy) * math.sin(yaw)
        side = -(w.goal[0] - sx) * math.sin(yaw) + (w.goal[1] - sy) * math.cos(yaw)
        assert ahead > 0.2 and abs(side) < 1e-5


def test_exhausted_attempts_raise_invalid_input():
    st = load_generate_settings()
    impossible = dataclasses.replace(
        st, max_attempts=3, clutter=dataclasses.replace(st.clutter, connect_clearance_m=10.0)
    )
    with pytest.raises(InvalidInput, match="no valid map in 3 attempts"):
        generate_map("clutter", 0, settings=impossible, world_settings=load_world_settings())


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidInput, match="--size"):
        generate_map("clutter", 0, size=1.0, settings=load_generate_settings(), world_settings=load_world_settings())
    with pytest.raises(InvalidInput, match="--kind"):
        generate_map("spiral", 0, settings=load_generate_settings(), world_settings=load_world_settings())
    with pytest.raises(InvalidInput, match="--difficulty"):
        generate_map("gap", 0, difficulty="extreme", settings=load_generate_settings(), world_settings=load_world_settings())


def test_generate_map_command(tmp_path):
    out = tmp_path / "sub" / "m.yaml"
    r = CliRunner().invoke(app, ["generate-map", "--kind", "room-turn", "--seed", "5", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "room-turn-moderate-s0005" in r.output
    assert out.read_text() == generate_map("room-turn", 5, settings=load_generate_settings(), world_settings=load_world_settings()).text
    assert [p.name for p in out.parent.iterdir()] == ["m.yaml"]  # no temporary file left behind
    bad = tmp_path / "bad.yaml"
    r = subprocess.run(
        [sys.executable, "-m", "cobra_cli", "generate-map", "--kind", "clutter", "--seed", "5", "--size", "1"]
        + ["-o", str(bad)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --size: a clutter map must be at least"), lines
    assert not bad.exists()


def test_clutter_goal_lies_toward_the_sidewinding_direction():
    spread = load_generate_settings().clutter.levels["moderate"].goal_bearing_spread_deg
    for seed in range(15):
        w = generate_map("clutter", seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        sx, sy, yaw = w.start
        bearing = math.atan2(w.goal[1] - sy, w.goal[0] - sx) - yaw
        off_side = math.degrees(
            math.asin(abs(math.cos(bearing)))
        )  # 0 = straight sideways, 90 = along the body
        assert off_side <= spread + 0.5


def test_gap_body_sidewinds_straight_through_the_gap():
    """Translated sideways onto the wall line, the straight start body fits the gap (no wall touched)."""
    from shapely import affinity

    ext = body_extent()
    for seed in range(10):
        w = generate_map("gap", seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        (ax, ay), (bx, by) = (o.params["center"] for o in w.obstacles)
        ux, uy = (bx - ax) / math.hypot(bx - ax, by - ay), (by - ay) / math.hypot(bx - ax, by - ay)
        sx, sy, yaw = w.start
        assert abs(ux * math.sin(yaw) - uy * math.cos(yaw)) < 1e-3  # body parallel to the wall
        d = -uy * (sx - ax) + ux * (sy - ay)  # signed distance of the CoM from the wall line
        body = affinity.translate(body_footprint(w.start, ext, 0.035), d * uy, -d * ux)
        assert all(not body.intersects(o.geometry) for o in w.obstacles), seed
