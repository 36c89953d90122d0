"""Can the straight body, as a rigid box, make a map's trip? An SE(2) check with OMPL (RRTConnect).

The box is the straight body with margins: along its axis from ``back + end_margin_m`` behind the CoM to
``front + end_margin_m`` ahead of it (the body extent of :func:`~cobra_cli.world.mapfile.body_extent`),
``2 * half_width_m`` wide. A pose is valid when the box lies inside the bounds and touches no obstacle.
A motion (x, y and heading linear, the heading the short way round) is checked at poses at most
``step_m`` apart in the displacement of any box point, each with the box grown by ``step_m / 2``: every
point of the exact box between two checked poses is within ``step_m / 2`` of where it was at one of
them, so a path whose checked poses are valid is valid for the exact box all along. The checks of one
motion are vectorised (one shapely call for many poses) through a Python motion validator. The goal
region is the goal position within the map's tolerance, at any heading (or at the map's goal heading h
or h + pi, either end leading): goal poses are taken from a fixed set of positions and headings in that
region where the grown box is valid.

The search is deterministic: OMPL's random generator is reseeded before every query (OMPL logs an
error when reseeded after its first use, but the generators it makes afterwards still derive from the
new seed, so the same query gives the same answer in any process; that message is silenced here), the
goal poses are offered in an order drawn from a numpy generator with the same seed, and the search stops
after ``max_iterations`` planner iterations. ``time_limit_s`` is a safety net only; a check that hits
it says so (``timed_out``), since its answer then depends on the machine's speed.

This module uses only OMPL, shapely and numpy (the world stage may not import the planning stage): it
is the generator's test that a map is solvable by the body, independent of any planner of the project.
A path found is a proof; "no path" may be a miss of the sampling, so a generator that keeps only maps
with a path found errs on the safe side.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from cobra_cli.errors import InvalidInput
from cobra_cli.io import captured_c_output
from cobra_cli.world.mapfile import BodyExtent, body_extent
from cobra_cli.world.model import World


@dataclass(frozen=True)
class BodyCheckSettings:
    """Tunables of the rigid-box check (``body_check`` in ``configs/generate.yaml``)."""

    end_margin_m: float = 0.1  # box beyond the head and the tail, m (1.7 m body -> 1.9 m box)
    half_width_m: float = 0.15  # half the box's width, m
    step_m: float = 0.02  # largest displacement of a box point between checked states of an edge, m
    # RRTConnect steps before the check says "no path" (evaluations of its termination condition, about
    # one per tree extension; "iterations" in the reports)
    max_iterations: int = 20000
    time_limit_s: float = 30.0  # wall-clock safety net, s
    seed: int = 1  # OMPL's and the goal sampler's seed
    range_m: float = 0.5  # RRTConnect's longest edge (OMPL's distance, ~ box-point motion), m; 0: OMPL's default
    goal_positions: int = 9  # goal positions: the goal and a ring of goal_positions - 1 at 0.6 x tolerance
    goal_headings: int = 72  # headings tried at each goal position (full turn) when the map gives none

    def __post_init__(self) -> None:
        for key in ("end_margin_m", "half_width_m", "step_m", "time_limit_s"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0) or (key in ("step_m", "time_limit_s", "half_width_m") and v == 0):
                raise InvalidInput(f"generate settings: body_check.{key}: must be a positive number, got {v!r}")
        if not (math.isfinite(self.range_m) and self.range_m >= 0):
            raise InvalidInput(f"generate settings: body_check.range_m: must be >= 0, got {self.range_m!r}")
        for key in ("max_iterations", "goal_positions", "goal_headings"):
            if getattr(self, key) < 1:
                raise InvalidInput(f"generate settings: body_check.{key}: must be >= 1, got {getattr(self, key)!r}")
        if self.seed < 1:
            # OMPL treats seed 0 as "pick one from the clock"
            raise InvalidInput(f"generate settings: body_check.seed: must be >= 1, got {self.seed!r}")


@dataclass(frozen=True)
class BodyCheck:
    """Outcome of :func:`body_path_exists`: ``found`` a path (``path`` (M, 3) x, y, heading) or not,
    with the reason, the planner's iterations and the wall time."""

    found: bool
    reason: str
    iterations: int
    seconds: float
    timed_out: bool = False
    path: np.ndarray | None = None


class BoxValidity:
    """Validity of the grown box at SE(2) poses: inside the bounds and clear of the obstacles."""

    def __init__(
        self,
        bounds: Sequence[float],
        obstacles: Sequence[BaseGeometry],
        front: float,
        back: float,
        half_width: float,
    ) -> None:
        self.bounds = tuple(float(v) for v in bounds)
        # box corners in the body frame (x along the heading), counter-clockwise
        self.local = np.array([[front, -half_width], [front, half_width], [-back, half_width], [-back, -half_width]])
        self.reach = float(np.max(np.hypot(self.local[:, 0], self.local[:, 1])))
        self._lx, self._ly = self.local[:, 0][None, :], self.local[:, 1][None, :]
        self._lo = np.array(self.bounds[:2])
        self._hi = np.array(self.bounds[2:])
        self.obstacles = unary_union(list(obstacles)) if obstacles else None
        if self.obstacles is not None:
            shapely.prepare(self.obstacles)

    def corners(self, x: float, y: float, yaw: float) -> np.ndarray:
        c, s = math.cos(yaw), math.sin(yaw)
        return self.local @ np.array([[c, s], [-s, c]]) + (x, y)

    def __call__(self, x: float, y: float, yaw: float) -> bool:
        return bool(self.many(np.array([[x, y, yaw]]))[0])

    def many(self, poses: np.ndarray) -> np.ndarray:
        """(N,) validity of the poses (N, 3), in one vectorised pass."""
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        pts = np.empty((len(poses), 4, 2))
        pts[:, :, 0] = poses[:, 0:1] + c * self._lx - s * self._ly
        pts[:, :, 1] = poses[:, 1:2] + s * self._lx + c * self._ly
        lo, hi = pts.min(axis=1), pts.max(axis=1)
        ok = np.all(lo >= self._lo, axis=1) & np.all(hi <= self._hi, axis=1)
        if self.obstacles is not None and ok.any():
            if ok.all():
                ok = ~shapely.intersects(self.obstacles, shapely.polygons(pts))
            else:
                idx = np.flatnonzero(ok)
                ok[idx] = ~shapely.intersects(self.obstacles, shapely.polygons(pts[idx]))
        return ok

    def motion(self, a: Sequence[float], b: Sequence[float], step: float) -> bool:
        """Whether the poses on the straight SE(2) segment a -> b (heading the short way round), at most
        ``step`` apart in the displacement of any box point, are all valid (both ends included)."""
        dyaw = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
        move = math.hypot(b[0] - a[0], b[1] - a[1]) + self.reach * abs(dyaw)
        n = max(2, math.ceil(move / step) + 1)
        # most motions tried by the planner are invalid: the far end and every 8th pose first, then the rest
        order = np.concatenate([[n - 1], np.arange(0, n - 1, 8), np.setdiff1d(np.arange(n - 1), np.arange(0, n - 1, 8))])
        f = order / (n - 1)
        poses = np.stack([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * dyaw], axis=1)
        k = 1 + len(range(0, n - 1, 8))
        if not self.many(poses[:k]).all():
            return False
        return k == n or bool(self.many(poses[k:]).all())


def box_validity(world: World, settings: BodyCheckSettings, extent: BodyExtent | None = None, grow: float = 0.0) -> BoxValidity:
    """The box of ``settings`` (grown by ``grow`` on every side) against ``world``'s obstacles and bounds."""
    ext = extent or body_extent()
    m = settings.end_margin_m + grow
    return BoxValidity(
        world.bounds, [o.geometry for o in world.obstacles], ext.front + m, ext.back + m, settings.half_width_m + grow
    )


def _goal_poses(world: World, valid: BoxValidity, st: BodyCheckSettings) -> np.ndarray:
    """(K, 3) valid goal poses: positions within the tolerance x headings (see the module doc)."""
    gx, gy = world.goal
    r = 0.6 * world.goal_tolerance
    n_ring = st.goal_positions - 1
    pos = [(gx, gy)] + [
        (gx + r * math.cos(a), gy + r * math.sin(a)) for a in np.linspace(0, 2 * math.pi, n_ring, endpoint=False)
    ]
    if world.goal_heading is None:
        heads = np.linspace(-math.pi, math.pi, st.goal_headings, endpoint=False)
    else:
        h = float(world.goal_heading)
        heads = np.array([h, h + math.pi])
    heads = np.arctan2(np.sin(heads), np.cos(heads))
    poses = np.array([(x, y, h) for x, y in pos for h in heads], dtype=float)
    return poses[valid.many(poses)]


def _com_connected(world: World, start: Sequence[float], clearance: float) -> bool:
    """A necessary condition: the disc of the box's half width about the CoM lies inside the box, so
    the CoM must move from the start to the goal region at that clearance from obstacles and bounds."""
    free = shapely.box(*world.bounds).buffer(-clearance, join_style="mitre")
    if world.obstacles:
        free = free.difference(unary_union([o.geometry for o in world.obstacles]).buffer(clearance))
    goal = shapely.Point(world.goal).buffer(world.goal_tolerance)
    p = shapely.Point(start)
    return any(piece.covers(p) and piece.intersects(goal) for piece in getattr(free, "geoms", [free]))



def ompl_bounds(xmin: float, ymin: float, xmax: float, ymax: float):
    """OMPL RealVectorBounds of the planar rectangle [xmin, xmax] x [ymin, ymax]."""
    from ompl import base as ob

    b = ob.RealVectorBounds(2)
    b.setLow(0, xmin)
    b.setLow(1, ymin)
    b.setHigh(0, xmax)
    b.setHigh(1, ymax)
    return b

def _rrtconnect(
    valid: BoxValidity,
    bounds: Sequence[float],
    start: Sequence[float],
    goals: np.ndarray,
    st: BodyCheckSettings,
    max_iterations: int,
    deadline: float,
) -> tuple[np.ndarray | None, int, str]:
    """One RRTConnect query from the pose ``start`` to any of the valid poses ``goals`` (K, 3): the path
    (M, 3) or None, the iterations used, and OMPL's status."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    order = np.random.default_rng(st.seed).permutation(len(goals))
    centre = (float(np.mean(goals[:, 0])), float(np.mean(goals[:, 1])))
    found = None
    count = [0]
    with captured_c_output():  # OMPL's console output is dropped
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        ou.RNG.setSeed(int(st.seed))
        xmin, ymin, xmax, ymax = bounds
        space = ob.SE2StateSpace()
        space.setBounds(ompl_bounds(xmin, ymin, xmax, ymax))
        # distance ~ the largest displacement of a box point (the heading weighted by the box's reach)
        space.setSubspaceWeight(1, valid.reach)
        ss = og.SimpleSetup(space)
        si = ss.getSpaceInformation()

        def is_valid(s) -> bool:  # noqa: ANN001 - an OMPL SE(2) state
            return valid(s.getX(), s.getY(), s.getYaw())

        class _Motion(ob.MotionValidator):
            # the whole edge in one vectorised check instead of one Python call per state
            def checkMotion(self, s1, s2, *rest) -> bool:  # noqa: ANN001, N802 - OMPL's interface
                return valid.motion(
                    (s1.getX(), s1.getY(), s1.getYaw()), (s2.getX(), s2.getY(), s2.getYaw()), st.step_m
                )

        ss.setStateValidityChecker(is_valid)
        motion = _Motion(si)
        si.setMotionValidator(motion)
        pick = [0]

        class _Goal(ob.GoalSampleableRegion):
            # RRTConnect ends its paths on sampled goal poses; the distance only reports how close a tree came
            def distanceGoal(self, s) -> float:  # noqa: ANN001, N802 - OMPL's interface
                return math.hypot(s.getX() - centre[0], s.getY() - centre[1])

            def sampleGoal(self, s) -> None:  # noqa: ANN001, N802
                x, y, h = goals[order[pick[0] % len(order)]]
                pick[0] += 1
                s.setX(float(x))
                s.setY(float(y))
                s.setYaw(float(h))

            def maxSampleCount(self) -> int:  # noqa: N802
                return len(order)

        goal = _Goal(si)
        goal.setThreshold(float(np.max(np.hypot(goals[:, 0] - centre[0], goals[:, 1] - centre[1]))) + 1e-9)
        s0 = space.allocState()
        s0.setX(float(start[0]))
        s0.setY(float(start[1]))
        s0.setYaw(math.atan2(math.sin(start[2]), math.cos(start[2])))  # OMPL refuses headings outside [-pi, pi]
        ss.setStartState(s0)
        ss.setGoal(goal)
        planner = og.RRTConnect(si)
        if st.range_m > 0:
            planner.setRange(float(st.range_m))
        ss.setPlanner(planner)
        ss.setup()

        def stop() -> bool:
            count[0] += 1
            return count[0] > max_iterations or time.monotonic() > deadline

        ptc = ob.PlannerTerminationCondition(stop)
        status = str(ss.solve(ptc))
        if ss.haveExactSolutionPath():
            p = ss.getSolutionPath()
            found = np.array(
                [[p.getState(i).getX(), p.getState(i).getY(), p.getState(i).getYaw()] for i in range(p.getStateCount())]
            )
            del p
        del ptc, stop, planner, ss, si, goal, _Goal, motion, _Motion, s0, space, is_valid
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
    return found, min(count[0], max_iterations), status


def body_path_exists(
    world: World,
    settings: BodyCheckSettings | None = None,
    extent: BodyExtent | None = None,
    via: Sequence[Sequence[float]] = (),
) -> BodyCheck:
    """Whether the rigid box can move from ``world.start`` to the goal region (module doc).

    ``via``: poses (x, y, heading) the path is to pass in order, each leg searched on its own (a leg
    that is a valid straight motion is taken as it is); a map generator names them at its passages (a
    corridor's mouth), where random sampling alone rarely lands (without them, RRTConnect threaded a corridor
    1.5 m long from open ground in 4600-8100 iterations at 0.5-0.4 m wide, and not in 40000 at 0.36
    or 0.34 m).
    """
    st = settings or BodyCheckSettings()
    ext = extent or body_extent()
    t0 = time.monotonic()
    deadline = t0 + st.time_limit_s
    valid = box_validity(world, st, ext, grow=0.5 * st.step_m)
    start = tuple(float(v) for v in world.start)
    if not valid(*start):
        return BodyCheck(False, "the box does not fit at the start pose", 0, time.monotonic() - t0)
    goals = _goal_poses(world, valid, st)
    if len(goals) == 0:
        return BodyCheck(False, "the box fits at no pose in the goal region", 0, time.monotonic() - t0)
    if not _com_connected(world, start[:2], st.half_width_m):
        return BodyCheck(False, "no CoM path keeps the box's half width from the walls", 0, time.monotonic() - t0)
    if math.dist(start[:2], world.goal) <= world.goal_tolerance:
        return BodyCheck(True, "the start is in the goal region", 0, time.monotonic() - t0, path=np.array([start]))
    legs = [np.array([(v[0], v[1], math.atan2(math.sin(v[2]), math.cos(v[2])))], dtype=float) for v in via] + [goals]
    for k, leg in enumerate(legs[:-1]):
        if not valid(*leg[0]):
            return BodyCheck(False, f"the box does not fit at via pose {k}", 0, time.monotonic() - t0)
    path = [np.array([start])]
    used = 0
    for k, leg in enumerate(legs):
        here = path[-1][-1]
        straight = next((g for g in leg if valid.motion(here, g, st.step_m)), None)
        if straight is not None:
            path.append(np.array([straight]))
            continue
        found, n, status = _rrtconnect(valid, world.bounds, here, leg, st, st.max_iterations - used, deadline)
        used += n
        if found is None:
            seconds = time.monotonic() - t0
            what = "to the goal" if k == len(legs) - 1 else f"to via pose {k}"
            if status not in ("Timeout", "Approximate solution"):  # the query never ran: a bug here
                raise RuntimeError(f"rigid-box check: OMPL refused the query {what}: {status}")
            if time.monotonic() > deadline:
                return BodyCheck(False, f"no path {what} in {st.time_limit_s:g} s (time limit)", used, seconds, True)
            return BodyCheck(False, f"no path {what} in {st.max_iterations} iterations", used, seconds)
        path.append(found[1:])
    return BodyCheck(True, "path found", used, time.monotonic() - t0, path=np.concatenate(path))


def path_valid(world: World, path: np.ndarray, settings: BodyCheckSettings | None = None, extent: BodyExtent | None = None) -> bool:
    """Whether the exact box is valid along ``path`` (M, 3), densely interpolated (a test helper)."""
    st = settings or BodyCheckSettings()
    valid = box_validity(world, st, extent)
    for a, b in zip(path[:-1], path[1:], strict=True):
        dyaw = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
        move = math.hypot(b[0] - a[0], b[1] - a[1]) + valid.reach * abs(dyaw)
        for f in np.linspace(0.0, 1.0, max(2, int(move / 0.005) + 2)):
            if not valid(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * dyaw):
                return False
    return True


__all__ = ["BodyCheck", "BodyCheckSettings", "BoxValidity", "body_path_exists", "box_validity", "path_valid"]
