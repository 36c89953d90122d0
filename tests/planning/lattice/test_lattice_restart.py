"""A start near a pose the lattice cannot start from (planning/lattice/restart.py)."""

from __future__ import annotations

import numpy as np

from cobra_cli.planning.lattice.collision import make_checker
from cobra_cli.planning.lattice.restart import candidate_poses, nearby_start_plan
from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.world.mapfile import body_extent, load_world_settings, parse_map


def test_candidate_poses_are_near_nearest_first_and_exclude_the_pose() -> None:
    pose = (1.0, -2.0, 0.3)
    C = candidate_poses(pose, 0.2, 0.8, 0.3)
    shift = np.hypot(C[:, 0] - pose[0], C[:, 1] - pose[1])
    turn = np.abs(C[:, 2] - pose[2])
    assert len(C) == (1 + 4 * 8) * (1 + 2 * 4) - 1
    assert np.all(shift <= 0.2 + 1e-9) and np.all(turn <= 0.8 + 1e-9)
    cost = shift + 0.3 * turn
    assert np.all(cost > 0) and np.all(np.diff(cost) >= -1e-12)
    assert len(candidate_poses(pose, 0.0, 0.0, 0.3)) == 0


def test_a_start_with_the_tail_at_the_map_edge_plans_from_a_pose_nearby(table, lattice_settings) -> None:
    # the straight body's tail 6 cm from the map's left edge: the ramped starts sweep past it
    x0 = -1.5 + body_extent().back + 0.06
    w = parse_map(f"name: wall-start\nbounds: [-1.5, -1.5, 3.0, 1.5]\nstart: [{x0}, 0.0, 0.0]\n"
                  "goal: [2.0, 0.0]\nobstacles: []\n", settings=load_world_settings())
    checker = make_checker(w, [p.footprint for p in table.primitives], lattice_settings, table.covers or None)
    assert not np.any(checker.free(list(table.successors("")), w.start))
    assert search_lattice(w, table, lattice_settings, checker=checker).plan is None
    plan = nearby_start_plan(w, table, lattice_settings, w.start, 0.2, 0.8, 0.3, 4, checker=checker)
    assert plan is not None
    p0 = np.asarray(plan.poses[0])
    assert 0 < np.hypot(*(p0[:2] - w.start[:2])) <= 0.2 + 1e-9 and abs(p0[2] - w.start[2]) <= 0.8 + 1e-9
    assert np.linalg.norm(np.asarray(plan.poses[-1][:2]) - w.goal) <= w.goal_tolerance
    assert nearby_start_plan(w, table, lattice_settings, w.start, 0.0, 0.0, 0.3, 4, checker=checker) is None
    # where a start is free the pose is not the trouble: no nearby search
    assert np.any(checker.free(list(table.successors("")), (0.0, 0.0, 0.0)))
    assert nearby_start_plan(w, table, lattice_settings, (0.0, 0.0, 0.0), 0.2, 0.8, 0.3, 4, checker=checker) is None


def test_a_nearby_start_at_the_goal_is_not_a_plan(table, lattice_settings) -> None:
    # the goal 0.1 m ahead of a pose with no free start: the nearby poses inside the goal disc give a plan
    # of no primitives, which the robot (outside the disc) cannot follow
    x0 = -1.5 + body_extent().back + 0.06
    w = parse_map(f"name: wall-start\nbounds: [-1.5, -1.5, 3.0, 1.5]\nstart: [{x0}, 0.0, 0.0]\n"
                  f"goal: [{x0 + 0.1}, 0.0]\ngoal_tolerance: 0.05\nobstacles: []\n", settings=load_world_settings())
    plan = nearby_start_plan(w, table, lattice_settings, w.start, 0.2, 0.8, 0.3, 4)
    assert plan is None or len(plan.gaits) > 0


def test_the_loops_replanner_falls_back_to_the_nearby_start(table, lattice_settings) -> None:
    from dataclasses import replace

    from cobra_cli.control.lattice_loop import load_tracking_settings
    from cobra_cli.control.lattice_stage import lattice_replanner

    x0 = -1.5 + body_extent().back + 0.06
    w = parse_map("name: wall-start\nbounds: [-1.5, -1.5, 3.0, 1.5]\nstart: [0.0, 0.0, 0.0]\n"
                  "goal: [2.0, 0.0]\nobstacles: []\n", settings=load_world_settings())
    ts = replace(load_tracking_settings(), replan_start_shift_m=0.2, replan_start_turn_rad=0.8)
    assert ts.replan_start_searches > 0

    def corridor_of(world, plan):
        return ["corridor of", tuple(plan.poses[0])]
    pose = (x0, 0.0, 0.0)
    assert lattice_replanner(w, table, lattice_settings, corridor_of)(pose, "forward") is None
    out = lattice_replanner(w, table, lattice_settings, corridor_of, ts)(pose, "forward")
    assert out is not None and out[1][1] == tuple(out[0].poses[0])
    off = replace(ts, replan_start_shift_m=0.0, replan_start_turn_rad=0.0)
    assert lattice_replanner(w, table, lattice_settings, corridor_of, off)(pose, "forward") is None
