"""Hybrid-A* search over the primitive lattice: continuous CoM-frame poses (x, y, heading) and the gait in
force, cost = time, closed set over (x, y, heading) bins (xy_bin_m, heading_bins) and a gait part
(closed_set_gait: every gait, or only crawl / wide gait / at rest).

Each node expands into the primitives that may follow its gait (the table's ``successors``: one cycle,
half a cycle and, for the crawl, several cycles of the current gait, and a change to any other gait; from
the map's start, at rest, the ramped starts into each gait); a successor that would enter the open list
is kept when its swept footprint placed at the node's pose is free (collision.py). A bin keeps the
cheapest node that reached it. The heuristic (heuristics.py) is the 2-D field, times heuristic_weight,
plus (body_heuristic) what the body-aware (x, y, heading) field adds to it, times body_heuristic_weight.
The goal test (on expansion, so the first plan found is the cheapest one the bins and the weight allow):
the CoM within the map's goal tolerance of the goal and, where the map gives a goal heading, the heading
within goal_heading_tolerance_rad of it. Ties are broken by insertion order: deterministic for a map.
Optional shots (shot_range_m, as Hybrid A*'s analytic expansion): from each node that close to the goal,
the chains "change into gait b, then k cycles of b (and half a cycle)" that end in the goal region are
tried (all footprints checked) and the cheapest enters the open list as a goal node with its full cost.
The search stops with a reason when the open list runs empty or the node or time budget runs out.
"""

from __future__ import annotations

import dataclasses
import heapq
import time
from dataclasses import dataclass
from math import cos, sin

import numpy as np
from shapely.geometry import Polygon

from cobra_cli.planning.lattice.collision import make_checker
from cobra_cli.planning.lattice.footprint import from_frame
from cobra_cli.planning.lattice.heuristics import (
    BodyCostToGo,
    CostToGo,
    body_motion_classes,
    com_clearance,
    speed_classes,
)
from cobra_cli.planning.lattice.primitives import REST, PrimitiveTable
from cobra_cli.planning.lattice.settings import LatticeSettings
from cobra_cli.world.model import World


@dataclass(frozen=True)
class LatticePlan:
    """A plan of K primitives. poses (K+1, 3): CoM-frame pose (x, y, heading) at each primitive boundary
    (world); gaits (K,): the gait in force during primitive k (the target gait of a change); durations (K,) s;
    t (K+1,) s cumulative; footprints (K,): each primitive's swept footprint placed in the world;
    primitives (K,): the primitive names (e.g. "sidewind-left", "sidewind-left/2", "forward->turn-left",
    "rest->forward"); kinds (K,): "cycle", "half", "switch" or "start" (a switch: the CPG ramp into the gait
    in place, then half a cycle of it; a start: the ramped start from the straight body at rest); params (K,):
    the CPG parameters of each primitive's gait."""

    poses: np.ndarray
    gaits: tuple[str, ...]
    durations: np.ndarray
    t: np.ndarray
    footprints: tuple
    predicted_time_s: float
    expansions: int
    search_s: float
    primitives: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()
    params: tuple = ()  # (K,) CPGParams of each primitive's gait (a reduced-amplitude gait is not a preset)


@dataclass(frozen=True)
class SearchOutcome:
    """plan, or None with ``reason`` (one sentence); the search's effort either way."""

    plan: LatticePlan | None
    reason: str
    expansions: int
    search_s: float


NARROW_M = 0.2  # a gait whose cycle footprint is narrower than this (the crawl) keeps bins of its own


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def search_lattice(world: World, table: PrimitiveTable, settings: LatticeSettings, start=None, goal=None,
                   start_gait: str | None = None, checker=None, trace: list | None = None) -> SearchOutcome:
    """Search (module docstring). ``start`` (x, y, heading), default world.start, with ``start_gait`` in force
    (default: at rest, as at the map's start); ``goal`` (x, y[, heading]), default the map's goal and
    goal heading. ``checker``: a collision checker for this map and table (built if None)."""
    t0 = time.perf_counter()
    s0 = np.asarray(world.start if start is None else start, float)
    if goal is None:
        g_xy, g_h = np.asarray(world.goal[:2], float), world.goal_heading
    else:
        g_xy = np.asarray(goal[:2], float)
        g_h = float(goal[2]) if len(goal) > 2 and goal[2] is not None else None
    gait0 = REST if start_gait is None else start_gait
    if gait0 != REST and gait0 not in table.gaits:
        raise ValueError(f"start_gait {gait0!r} is not a gait of the primitive table")
    prims = table.primitives
    checker = checker or make_checker(world, [p.footprint for p in prims], settings, table.covers or None)
    h = CostToGo(world, g_xy, world.goal_tolerance, table.max_speed, settings.heuristic_resolution_m,
                 com_clearance([p.footprint for p in prims]) + settings.margin_m, settings.heuristic_weight,
                 _speed_classes(table), settings.margin_m, getattr(checker, "grid", None))

    h2 = h
    if settings.body_heuristic:
        from cobra_cli.planning.lattice.collision import DistanceGrid

        grid = getattr(checker, "grid", None) or DistanceGrid(world, settings.sdf_resolution_m)
        hb = BodyCostToGo(world, g_xy, world.goal_tolerance, _body_classes(table), grid, settings.margin_m,
                          settings.body_heuristic_resolution_m, settings.body_heuristic_headings,
                          settings.body_heuristic_slack_m)

        w2, wb = settings.heuristic_weight, settings.body_heuristic_weight

        def h(P):
            # the 2-D field times its weight, plus what the body field adds to it (the crawl's time where
            # only the crawl has room) times the body field's own weight: in the open the two agree and
            # the search stays as close to optimal as before
            P = np.atleast_2d(P)
            f2 = h2(P[:, :2])
            b = hb(P)
            return f2 + wb * np.maximum(np.where(np.isfinite(b), b, 0.0) - f2 / w2, 0.0)

    def done(reason: str, n: int) -> SearchOutcome:
        return SearchOutcome(None, reason, n, time.perf_counter() - t0)

    if not np.isfinite(h2(s0[None, :2])[0]):
        return done("no path for the body: the goal cannot be reached from the start by the CoM with the body's "
                    "clearance (obstacle-aware distance field)", 0)
    deltas = np.array([p.delta for p in prims])
    durs = np.array([p.duration for p in prims])
    gait_ids = {g: i for i, g in enumerate((REST, *table.gaits))}
    prim_gait = np.array([gait_ids[p.gait] for p in prims])
    bin_xy, n_h = settings.xy_bin_m, settings.heading_bins
    tol2 = world.goal_tolerance ** 2

    def key(pose, gi):
        return (int(np.floor(pose[0] / bin_xy)), int(np.floor(pose[1] / bin_xy)),
                int(np.floor(_wrap(pose[2]) / (2 * np.pi) * n_h)) % n_h, gi)

    # the bin's gait part: the gait, or (closed_set_gait false) only whether its footprint is narrow (the
    # crawl) or wide, and the start at rest apart
    if settings.closed_set_gait:
        bin_gait = np.arange(len(gait_ids))
    else:
        width = {p.gait: p.footprint.bounds[3] - p.footprint.bounds[1] for p in prims if p.kind == "cycle"}
        bin_gait = np.array([2] + [int(width.get(g, 1.0) > NARROW_M) for g in table.gaits])
    key0 = key

    def key(pose, gi):
        return (*key0(pose, gi)[:3], int(bin_gait[gi]))

    def keys(P, G):
        G = bin_gait[G]
        ix = np.floor(P[:, 0] / bin_xy).astype(np.int64)
        iy = np.floor(P[:, 1] / bin_xy).astype(np.int64)
        ih = np.floor(_wrap(P[:, 2]) / (2 * np.pi) * n_h).astype(np.int64) % n_h
        return list(zip(ix.tolist(), iy.tolist(), ih.tolist(), G.tolist(), strict=True))

    # node arrays: pose, g, parent, primitive, gait id
    poses, gs, parents, via, gaits = [s0], [0.0], [-1], [-1], [gait_ids[gait0]]
    best = {key(s0, gaits[0]): 0.0}
    closed: set = set()
    heap = [(float(h(s0[None, :])[0]), 0, 0)]
    inf = float("inf")
    succ_arr = [np.asarray(table.successors(g), dtype=np.intp) for g in (REST, *table.gaits)]
    counter = 1
    n_exp = 0
    budget_t = settings.time_budget_s
    shots = _shot_tables(table, settings.shot_range_m) if settings.shot_range_m > 0 else None
    best_shot = inf
    while heap:
        _, _, ni = heapq.heappop(heap)
        pose, gi = poses[ni], gaits[ni]
        k = key(pose, gi)
        if k in closed:
            continue
        closed.add(k)
        d = pose[:2] - g_xy
        if d @ d <= tol2 and (g_h is None or abs(_wrap(pose[2] - g_h)) <= settings.goal_heading_tolerance_rad):
            return SearchOutcome(_extract(ni, poses, parents, via, gs, table, n_exp, time.perf_counter() - t0),
                                 "", n_exp, time.perf_counter() - t0)
        n_exp += 1
        if trace is not None:
            trace.append((pose, gi))
        if n_exp > settings.max_expansions:
            return done(f"search budget exhausted: {settings.max_expansions} expansions (lattice max_expansions)",
                        n_exp - 1)
        if (n_exp & 63) == 0 and time.perf_counter() - t0 > budget_t:
            return done(f"search budget exhausted: {budget_t:g} s (lattice time_budget_s)", n_exp)
        if shots is not None and d @ d <= settings.shot_range_m ** 2:
            shot = _try_shot(shots[gi], pose, gs[ni], g_xy, g_h, world.goal_tolerance,
                             settings.goal_heading_tolerance_rad, best_shot, checker)
            if shot is not None:
                best_shot = shot[0]
                poses.append(shot[2])
                gs.append(shot[0])
                parents.append(ni)
                via.append(shot[1])
                gaits.append(int(prim_gait[shot[1][-1][0]]))
                heapq.heappush(heap, (shot[0], counter, len(poses) - 1))
                counter += 1
        succ = table.successors(table.gaits[gi - 1] if gi else REST)
        if not succ:
            continue
        idx = succ_arr[gi]
        c, s = cos(pose[2]), sin(pose[2])
        dl = deltas[idx]
        new = np.empty((len(idx), 3))
        new[:, 0] = pose[0] + c * dl[:, 0] - s * dl[:, 1]
        new[:, 1] = pose[1] + s * dl[:, 0] + c * dl[:, 1]
        new[:, 2] = pose[2] + dl[:, 2]
        g_new = (gs[ni] + durs[idx]).tolist()
        ks = keys(new, prim_gait[idx])
        # only successors that would enter the open list are collision checked
        cand = [j for j, kj in enumerate(ks) if kj not in closed and best.get(kj, inf) > g_new[j]]
        if not cand:
            continue
        ok = checker.free_subset(succ, cand, pose) if hasattr(checker, "free_subset") else \
            checker.free([succ[j] for j in cand], pose)
        cand = [j for j, o in zip(cand, ok, strict=True) if o]
        if not cand:
            continue
        f_new = h(new[cand]).tolist()
        for j, fj in zip(cand, f_new, strict=True):
            if fj == inf:
                continue
            kj, gj = ks[j], g_new[j]
            best[kj] = gj
            poses.append(new[j])
            gs.append(gj)
            parents.append(ni)
            via.append(int(idx[j]))
            gaits.append(int(prim_gait[idx[j]]))
            heapq.heappush(heap, (gj + fj, counter, len(poses) - 1))
            counter += 1
    # exhausted: a narrow turn's small heading steps may have been merged by the bins, so search once more
    # with finer bins in the time left
    left = budget_t - (time.perf_counter() - t0)
    fine = dataclasses.replace(settings, heading_bins=max(n_h, settings.refine_heading_bins),
                               xy_bin_m=min(bin_xy, settings.refine_xy_bin_m))
    if left > 0 and (fine.heading_bins, fine.xy_bin_m) != (n_h, bin_xy):
        out = search_lattice(world, table, dataclasses.replace(fine, time_budget_s=left), start, goal, start_gait,
                             checker, trace)
        t_all, n_all = time.perf_counter() - t0, n_exp + out.expansions
        plan = None if out.plan is None else dataclasses.replace(out.plan, expansions=n_all, search_s=t_all)
        return SearchOutcome(plan, out.reason, n_all, t_all)
    return done("no path for the body: every footprint path from the start is blocked at the lattice's resolution "
                "(search space exhausted; its bins can merge paths, so not a proof)", n_exp)


def _compose(pose, rel: np.ndarray) -> np.ndarray:
    """World poses (M, 3) of relative poses rel (M, 3) from pose."""
    c, s = cos(pose[2]), sin(pose[2])
    out = np.empty_like(rel)
    out[:, 0] = pose[0] + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = pose[1] + s * rel[:, 0] + c * rel[:, 1]
    out[:, 2] = pose[2] + rel[:, 2]
    return out


def _shot_tables(table: PrimitiveTable, reach: float):
    """Per state gait (REST first): for each target gait b the chain [change into b (if another gait),
    cycle of b x k (, half of b)] as (prim indices (M,), start poses of each element relative to the
    node (M, 3), end poses (M, 3), cumulative time (M,)), up to ``reach`` metres of cycles."""
    cache = table.__dict__.setdefault("_shots", {})
    if reach in cache:
        return cache[reach]
    idx = {p.name: i for i, p in enumerate(table.primitives)}
    prims = table.primitives
    out = []
    for a in (REST, *table.gaits):
        per = []
        for b in table.gaits:
            cyc, half = idx[b], idx[f"{b}/2"]
            first = [] if a == b else [idx[f"rest->{b}" if a == REST else f"{a}->{b}"]]
            k = int(min(60, np.ceil(reach / max(prims[cyc].distance, 1e-3))))
            chain = first + [cyc] * k
            starts, ends, T = [], [], []
            pose, t = np.zeros(3), 0.0
            for i in chain:
                starts.append(pose)
                pose = _compose(pose, prims[i].delta[None, :])[0]
                t += prims[i].duration
                ends.append(pose)
                T.append(t)
            # each prefix, also followed by half a cycle: element j of the half list ends the chain[: j + 1]
            half_end = _compose_many(np.array(ends), prims[half].delta)
            per.append((np.array(chain), np.array(starts), np.array(ends), np.array(T), half, half_end,
                        prims[half].duration))
        out.append(per)
    cache[reach] = out
    return out


def _compose_many(poses: np.ndarray, delta: np.ndarray) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([poses[:, 0] + c * delta[0] - s * delta[1], poses[:, 1] + s * delta[0] + c * delta[1],
                            poses[:, 2] + delta[2]])


def _try_shot(per_gait, pose, g0: float, goal, goal_h, tol: float, tol_h: float, best: float, checker):
    """The cheapest chain of :func:`_shot_tables` from ``pose`` that ends within the goal tolerance (and
    heading) with every footprint free and costs less than ``best``: (g, [(prim, start pose), ...],
    end pose) or None."""
    cands = []
    for chain, starts, ends, T, half, half_end, t_half in per_gait:
        for E, extra in ((ends, None), (half_end, half)):
            W = _compose(pose, E)
            ok = np.hypot(W[:, 0] - goal[0], W[:, 1] - goal[1]) <= tol
            if goal_h is not None:
                ok &= np.abs(_wrap(W[:, 2] - goal_h)) <= tol_h
            hit = np.flatnonzero(ok)
            if len(hit):
                m = int(hit[0])
                g = g0 + T[m] + (t_half if extra is not None else 0.0)
                if g < best:
                    cands.append((g, chain[: m + 1], starts[: m + 1], extra, ends[m], W[m]))
    for g, chain, starts, extra, last_end, end in sorted(cands, key=lambda c: c[0])[:3]:
        P = _compose(pose, starts)
        steps = [(int(i), P[j]) for j, i in enumerate(chain)]
        if extra is not None:
            steps.append((int(extra), _compose(pose, last_end[None, :])[0]))
        if all(bool(checker.free([i], q)[0]) for i, q in steps):
            return g, steps, end
    return None


def _body_classes(table: PrimitiveTable):
    cache = table.__dict__.setdefault("_body_classes", [])
    if not cache:
        cache.append(body_motion_classes(table.primitives))
    return cache[0]


def _speed_classes(table: PrimitiveTable):
    cache = table.__dict__.setdefault("_speed_classes", [])
    if not cache:
        cache.append(speed_classes(table.primitives))
    return cache[0]


def _extract(ni, poses, parents, via, gs, table: PrimitiveTable, n_exp: int, search_s: float) -> LatticePlan:
    chain = []
    while ni >= 0:
        chain.append(ni)
        ni = parents[ni]
    chain.reverse()
    P_list, prims = [poses[chain[0]]], []
    for i in chain[1:]:
        if isinstance(via[i], list):  # a shot: several primitives on one edge
            for j, (pi, _start) in enumerate(via[i]):
                prims.append(table.primitives[pi])
                P_list.append(via[i][j + 1][1] if j + 1 < len(via[i]) else poses[i])
        else:
            prims.append(table.primitives[via[i]])
            P_list.append(poses[i])
    P = np.array(P_list)
    durs = np.array([p.duration for p in prims])
    fps = tuple(Polygon(from_frame(np.asarray(p.footprint.exterior.coords), P[k])) for k, p in enumerate(prims))
    t = np.concatenate([[0.0], np.cumsum(durs)])
    return LatticePlan(poses=P, gaits=tuple(p.gait for p in prims), durations=durs, t=t, footprints=fps,
                       predicted_time_s=float(t[-1]), expansions=n_exp, search_s=search_s,
                       primitives=tuple(p.name for p in prims), kinds=tuple(p.kind for p in prims),
                       params=tuple(table.params[p.gait] for p in prims))


def plan_lattice(world: World, table: PrimitiveTable, settings: LatticeSettings, start=None, goal=None,
                 start_gait: str | None = None) -> LatticePlan | None:
    """The lattice plan from ``start`` (default world.start, at rest) to ``goal`` (default the map's), or None
    (:func:`search_lattice` gives the reason)."""
    return search_lattice(world, table, settings, start, goal, start_gait).plan
