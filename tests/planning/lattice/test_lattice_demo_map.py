"""maps/gap_wall_turn.yaml: the lattice turns the body and lines it up with the gap before it crawls through."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.world.mapfile import load_map, load_world_settings

ROOT = Path(__file__).resolve().parents[3]


def test_gap_wall_turn_plan_turns_then_passes_the_gap_lined_up(table, lattice_settings) -> None:
    w = load_map(ROOT / "maps/gap_wall_turn.yaml", settings=load_world_settings())
    out = search_lattice(w, table, lattice_settings)
    assert out.plan is not None, out.reason
    P = np.asarray(out.plan.poses, float)
    assert np.linalg.norm(P[-1, :2] - w.goal) <= w.goal_tolerance
    # the body's axis (period pi) where the CoM crosses the wall: along the gap's axis (x), within 0.2 rad
    k = int(np.flatnonzero(P[:, 0] < 0.0)[0])
    axis = np.arctan2(np.sin(2 * P[k - 1 : k + 1, 2]), np.cos(2 * P[k - 1 : k + 1, 2])) / 2
    assert np.all(np.abs(axis) <= 0.2)
    # and the start is 45 degrees off it: the plan turned the body
    assert abs(np.arctan2(np.sin(2 * P[0, 2]), np.cos(2 * P[0, 2])) / 2) > 0.6
    assert {"turn-left", "turn-right"} & {g.partition("@")[0] for g in out.plan.gaits}
