"""Sampling-based CoM path planners through OMPL 2.x (nanobind bindings, API as in shared/NOTES.md).

- Validity: the exact geometry (:class:`geometry.FreeSpace`), with the clearance raised by half of
  OMPL's motion-checking step, so that an edge whose sampled states are valid is valid everywhere at
  the exact clearance; the final path is re-checked exactly and shortcut like the A* path.
- Determinism: the RNG seed is set before any OMPL object exists; termination is by a condition that
  counts planner iterations (``ompl_max_iterations``) or stops at an exact solution (RRTConnect) or at
  the cost threshold (RRT* family: ``ompl_cost_threshold_factor`` times the straight distance), with the
  wall-clock ``time_limit`` as a safety net. Same seed -> same path whenever the time limit does not
  bind first, for the first OMPL run of a process (OMPL's global RNG takes a seed only before it
  first runs; later runs in the same process log a warning). PRM* grows its roadmap in a second thread and is not reproducible.
- OMPL's console log (C++ writes to stderr) is captured around the call and re-emitted through the
  ``cobra.ompl`` Python logger. All OMPL objects live in the function scope (no "nanobind: leaked
  instances" at exit).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator

import numpy as np

from cobra_cli.io import captured_c_output
from cobra_cli.planning.geometry import FreeSpace, shortcut
from cobra_cli.world.feasibility import ompl_bounds

log = logging.getLogger("cobra.ompl")

PLANNERS = ("rrtconnect", "rrtstar", "informedrrtstar", "bitstar", "prmstar")


@contextlib.contextmanager
def _ompl_log_to_logging() -> Iterator[None]:
    """Forward what OMPL prints (C-level stdout and stderr) to ``log``, line by line at its prefix's level."""
    with captured_c_output() as lines:
        yield
    for line in lines:
        if line.startswith("Error"):
            log.error("%s", line)
        elif line.startswith("Warning"):
            log.warning("%s", line)
        elif line.startswith("Info"):
            log.info("%s", line)
        else:
            log.debug("%s", line)


_RNG = {"seeded": False, "used": False}  # OMPL's global RNG accepts a seed only before its first use


def _ompl_level(ou):  # noqa: ANN001 - the ompl.util module
    if log.isEnabledFor(logging.DEBUG):
        return ou.LogLevel.LOG_DEBUG
    if log.isEnabledFor(logging.INFO):
        return ou.LogLevel.LOG_INFO
    return ou.LogLevel.LOG_WARN


def plan_ompl(
    free: FreeSpace,
    start: np.ndarray,
    goal: np.ndarray,
    planner: str,
    time_limit: float,
    seed: int | None = None,
    check_resolution: float = 0.002,
    cost_threshold_factor: float = 1.05,
    max_iterations: int = 20000,
    shortcut_passes: int = 3,
) -> np.ndarray | None:
    """Path (M, 2) from start to goal with the OMPL planner ``planner``, or None if none was found."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if planner not in PLANNERS:
        raise ValueError(f"unknown OMPL planner {planner!r}")
    start = np.asarray(start, dtype=float)[:2]
    goal = np.asarray(goal, dtype=float)[:2]
    if not (free.point_valid(*start) and free.point_valid(*goal)):
        return None
    if free.segment_valid(start, goal):
        return np.array([start, goal])

    ou.setLogLevel(_ompl_level(ou))
    path = None
    with _ompl_log_to_logging():
        if seed is not None and not _RNG["used"]:
            ou.RNG.setSeed(int(seed))  # before the first OMPL sampler is created
        elif seed is not None:
            log.warning("seed %d ignored: OMPL's random generator already ran in this process", seed)
        _RNG["used"] = True
        xmin, ymin, xmax, ymax = free.inner_bounds()
        space = ob.RealVectorStateSpace(2)
        space.setBounds(ompl_bounds(xmin, ymin, xmax, ymax))
        ss = og.SimpleSetup(space)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(check_resolution)
        step = check_resolution * space.getMaximumExtent()
        # an edge is checked every `step`: each of its points is within step/2 of a checked state
        inflated = FreeSpace(free.obstacles, free.bounds, free.clearance + 0.5 * step + 1e-9, free.margin)

        def valid(state) -> bool:  # noqa: ANN001 - an OMPL state
            return inflated.point_valid(state[0], state[1])

        ss.setStateValidityChecker(valid)
        s = space.allocState()
        g = space.allocState()
        s[0], s[1] = float(start[0]), float(start[1])
        g[0], g[1] = float(goal[0]), float(goal[1])
        if not (valid(s) and valid(g)):
            # start/goal closer than clearance + step/2: use the plain clearance for them
            inflated = free
        ss.setStartAndGoalStates(s, g, 1e-9)
        objective = ob.PathLengthOptimizationObjective(si)
        straight = float(np.hypot(*(goal - start)))
        if planner != "rrtconnect":
            objective.setCostThreshold(ob.Cost(cost_threshold_factor * straight))
        ss.setOptimizationObjective(objective)
        alloc = {
            "rrtconnect": og.RRTConnect,
            "rrtstar": og.RRTstar,
            "informedrrtstar": og.InformedRRTstar,
            "bitstar": og.BITstar,
            "prmstar": og.PRMstar,
        }[planner]
        pl = alloc(si)
        ss.setPlanner(pl)
        ss.setup()
        deadline = time.monotonic() + time_limit
        count = [0]

        def stop() -> bool:
            count[0] += 1
            return count[0] > max_iterations or time.monotonic() > deadline

        if planner == "prmstar":
            # PRM* checks the termination condition from a second thread while this one holds the GIL
            # (the bindings do not release it): a Python condition would deadlock, so use OMPL's timer
            status = ss.solve(float(time_limit))
        else:
            ptc = ob.PlannerTerminationCondition(stop)
            status = ss.solve(ptc)
            del ptc
        if ss.haveExactSolutionPath():
            ss.simplifySolution()
            p = ss.getSolutionPath()
            path = np.array([[p.getState(i)[0], p.getState(i)[1]] for i in range(p.getStateCount())])
        log.info("%s: %s after %d iterations", planner, status, count[0])
        del pl, ss, si, space, objective, s, g, valid, stop
    if path is None:
        return None
    path[0], path[-1] = start, goal
    if not free.path_valid(path):
        log.warning("%s: the simplified path failed the exact check; rejecting it", planner)
        return None
    return shortcut(path, free, shortcut_passes)
