"""A start for the lattice near a pose it cannot start from.

The lattice's starts (primitives.py "start" and a gait's successors) sweep the straight body's footprint
or the gait's. A replan from where the robot got to (a body curled next to a wall, or a straight one
whose tail is a few cm from it) can find none of them free, though the robot itself is there. Then the
lattice starts from the nearest pose whose start primitives are free: the present position shifted by
up to ``shift_m`` and the heading turned by up to ``turn_rad`` (candidates ordered by shift plus
``heading_m`` per radian of turn), each searched in turn until one gives a plan. The executor tracks
that plan from its first pose, which is within the replan thresholds of the robot's. Only a pose without a
free start is searched around: a search that failed with starts free (no room, or its budget) would
fail nearby too.
"""

from __future__ import annotations

import numpy as np

from cobra_cli.planning.lattice.collision import make_checker
from cobra_cli.planning.lattice.primitives import REST, PrimitiveTable
from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.planning.lattice.settings import LatticeSettings
from cobra_cli.world.model import World


def candidate_poses(pose, shift_m: float, turn_rad: float, heading_m: float, shift_step_m: float = 0.05,
                    turn_step_rad: float = np.pi / 16, directions: int = 8) -> np.ndarray:
    """Poses (M, 3) near ``pose`` (x, y, heading), the pose itself excluded, nearest first: shifts of
    shift_step_m, 2 shift_step_m, ... up to ``shift_m`` in ``directions`` directions (and none), times
    turns of turn_step_rad multiples up to ``turn_rad`` (and none); cost shift + heading_m |turn|."""
    p = np.asarray(pose, float)
    rs = np.arange(shift_step_m, shift_m + 1e-9, shift_step_m) if shift_m > 0 else np.zeros(0)
    ks = int(np.floor(turn_rad / turn_step_rad + 1e-9)) if turn_rad > 0 else 0
    turns = turn_step_rad * np.array([0] + [s * k for k in range(1, ks + 1) for s in (1, -1)], float)
    ang = 2 * np.pi * np.arange(directions) / directions
    shifts = [np.zeros(2)] + [r * np.array([np.cos(a), np.sin(a)]) for r in rs for a in ang]
    out = [(float(np.linalg.norm(d)) + heading_m * abs(t), i, (p[0] + d[0], p[1] + d[1], p[2] + t))
           for i, (d, t) in enumerate((d, t) for d in shifts for t in turns)]
    out = [c for c in out if c[0] > 0]
    out.sort(key=lambda c: (c[0], c[1]))
    return np.array([c[2] for c in out], float).reshape(-1, 3)


def nearby_start_plan(world: World, table: PrimitiveTable, settings: LatticeSettings, pose, shift_m: float,
                      turn_rad: float, heading_m: float, max_searches: int, start_gait: str | None = None,
                      checker=None):
    """The lattice plan from the nearest pose to ``pose`` (:func:`candidate_poses`) at which a start
    primitive (those of ``start_gait``, default rest) is free and the search finds a plan, trying at most
    ``max_searches`` such poses; None when none does, or when a start primitive is free at ``pose``
    itself (then the search from there failed for another reason: no room or its budget)."""
    if max_searches <= 0 or (shift_m <= 0 and turn_rad <= 0):
        return None
    gait = REST if start_gait is None else start_gait
    succ = list(table.successors(gait))
    if not succ:
        return None
    checker = checker or make_checker(world, [p.footprint for p in table.primitives], settings,
                                      table.covers or None)
    if np.any(checker.free(succ, tuple(float(v) for v in pose))):
        return None  # a start is free here: the search failed for another reason, which a nearby pose shares
    tried = 0
    for q in candidate_poses(pose, shift_m, turn_rad, heading_m):
        if not np.any(checker.free(succ, q)):
            continue
        out = search_lattice(world, table, settings, start=tuple(q), start_gait=start_gait, checker=checker)
        if out.plan is not None and len(out.plan.gaits) > 0:  # a pose already at the goal is no plan for the robot
            return out.plan
        tried += 1
        if tried >= max_searches:
            break
    return None
