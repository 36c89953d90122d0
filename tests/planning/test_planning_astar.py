"""Grid A* (cobra_cli/planning/astar.py) and the exact free-space tests it relies on."""

from __future__ import annotations

import heapq
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.astar import band_astar, clearance_cost, grid_astar, occupancy_grid, plan_astar
from cobra_cli.planning.geometry import FreeSpace, ObstacleSet, path_length, segment_clearance, shortcut
from cobra_cli.planning.pipeline import find_path
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.mapfile import load_map, load_world_settings, parse_map

MAPS = sorted((Path(__file__).resolve().parents[2] / "maps").glob("*.yaml"))
ST = PlanningSettings()


def _dijkstra_cost(occ: np.ndarray, s: tuple[int, int], g: tuple[int, int], cost: np.ndarray | None = None) -> float:
    """Reference: plain 8-connected Dijkstra in Python (a move costs its length times the mean of its
    two cells' cost factors)."""
    H, W = occ.shape
    dist = {s: 0.0}
    pq = [(0.0, s)]
    while pq:
        d, u = heapq.heappop(pq)
        if u == g:
            return d
        if d > dist[u]:
            continue
        for a in (-1, 0, 1):
            for b in (-1, 0, 1):
                if a == b == 0:
                    continue
                v = (u[0] + a, u[1] + b)
                if 0 <= v[0] < H and 0 <= v[1] < W and not occ[v]:
                    f = 1.0 if cost is None else 0.5 * (cost[u] + cost[v])
                    nd = d + (math.sqrt(2) if a and b else 1.0) * f
                    if nd < dist.get(v, math.inf):
                        dist[v] = nd
                        heapq.heappush(pq, (nd, v))
    return math.inf


def _cost(cells: np.ndarray) -> float:
    return float(np.hypot(*np.diff(cells, axis=0).T).sum())


def _check_cells(occ: np.ndarray, cells: np.ndarray, s, g) -> None:
    assert tuple(cells[0]) == s and tuple(cells[-1]) == g
    assert not occ[cells[:, 0], cells[:, 1]].any()
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()


@pytest.mark.parametrize("seed", range(8))
def test_grid_astar_is_optimal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((40, 50)) < 0.3
    s, g = (0, 0), (39, 49)
    occ[s] = occ[g] = False
    ref = _dijkstra_cost(occ, s, g)
    cells = grid_astar(occ, s, g)
    if math.isinf(ref):
        assert cells is None
        return
    _check_cells(occ, cells, s, g)
    assert _cost(cells) == pytest.approx(ref, abs=1e-9)
    band = band_astar(occ, s, g, 4, 2)  # two-level: valid, never better than optimal
    _check_cells(occ, band, s, g)
    assert _cost(band) >= ref - 1e-9


def test_band_astar_matches_exact_in_open_clutter() -> None:
    rng = np.random.default_rng(0)
    n = 200
    X, Y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    occ = np.zeros((n, n), bool)
    for _ in range(15):
        c = rng.uniform(20, 180, 2)
        occ |= (X - c[0]) ** 2 + (Y - c[1]) ** 2 < rng.uniform(5, 15) ** 2
    s, g = (2, 2), (197, 197)
    occ[s] = occ[g] = False
    exact = grid_astar(occ, s, g)
    band = band_astar(occ, s, g, 4, 2)
    _check_cells(occ, band, s, g)
    assert _cost(band) <= 1.01 * _cost(exact)


def test_unreachable_goal_gives_none() -> None:
    occ = np.zeros((30, 30), bool)
    occ[15, :] = True
    assert grid_astar(occ, (0, 0), (29, 29)) is None
    assert band_astar(occ, (0, 0), (29, 29), 4, 2) is None


def test_occupancy_grid_is_conservative() -> None:
    w = load_map(MAPS[[p.stem for p in MAPS].index("scattered")], settings=load_world_settings())
    free = FreeSpace.from_world(w, ST.clearance_m)
    grid = occupancy_grid(free, 0.05)
    H, W = grid.occ.shape
    ij = np.argwhere(~grid.occ)
    centers = grid.center(ij)
    d = free.obstacles.distance_points(centers)
    assert d.min() >= ST.clearance_m + 0.5 * math.sqrt(2) * 0.05 - 1e-9
    xmin, ymin, xmax, ymax = free.inner_bounds()
    assert centers[:, 0].min() >= xmin and centers[:, 1].max() <= ymax
    # and not absurdly conservative: the cells well away from obstacles are free
    blocked = grid.center(np.argwhere(grid.occ))
    db = free.obstacles.distance_points(blocked)
    inside = (blocked[:, 0] > xmin) & (blocked[:, 0] < xmax) & (blocked[:, 1] > ymin) & (blocked[:, 1] < ymax)
    assert db[inside].max() <= ST.clearance_m + 0.5 * math.sqrt(2) * 0.05 + 1e-9


@pytest.mark.parametrize("map_path", MAPS, ids=[p.stem for p in MAPS])
@pytest.mark.parametrize("coarse", [0, 4])
def test_plan_astar_on_bundled_maps(map_path: Path, coarse: int) -> None:
    w = load_map(map_path, settings=load_world_settings())
    st = replace(ST, astar_coarse_factor=coarse)
    path = find_path(w, st)
    assert path is not None
    assert np.allclose(path[0], w.start[:2]) and np.allclose(path[-1], w.goal)
    free = FreeSpace.from_world(w, st.clearance_m)
    assert free.path_valid(path)
    obs = ObstacleSet.from_world(w)
    for a, b in zip(path[:-1], path[1:], strict=True):
        assert obs.distance_segment(a, b) >= st.clearance_m * (1 - 1e-9)
    assert path_length(path) >= math.dist(w.start[:2], w.goal) - 1e-12


#: a 4 m wall across the way from start to goal, its left end at x = -1.6
WALL_MAP = """
bounds: [-3, -3, 3, 3]
start: [0.0, -1.5, 0.0]
goal: [0.0, 1.5]
obstacles:
  - box: {center: [0.4, 0.0], size: [4.0, 0.2]}
"""


def test_astar_goes_around_a_wall() -> None:
    w = parse_map(WALL_MAP, "wall.yaml", settings=load_world_settings())
    path = find_path(w, ST)
    assert path is not None and len(path) >= 3
    # around the left end of the wall (x = -1.6) with the clearance
    assert path[:, 0].min() <= -1.6 - ST.clearance_m + 1e-6
    assert FreeSpace.from_world(w, ST.clearance_m).path_valid(path)
    # near-optimal: the shortest path around the inflated wall end is tangent - arc (r = clearance) -
    # straight 0.2 m - arc - tangent, symmetric about y = 0
    r = ST.clearance_m
    c1 = np.array([-1.6, -0.1])
    d = math.dist(w.start[:2], c1)
    tangent = math.sqrt(d * d - r * r)
    heading_in = math.atan2(c1[1] - w.start[1], c1[0] - w.start[0]) + math.asin(r / d)
    arc = r * (heading_in - math.pi / 2)
    optimum = 2 * (tangent + arc) + 0.2
    assert optimum - 1e-9 <= path_length(path) <= optimum * 1.01


def test_no_path_when_walled_off() -> None:
    w = parse_map(
        """
bounds: [-3, -3, 3, 3]
start: [0.0, -1.5, 0.0]
goal: [0.0, 1.5]
obstacles:
  - box: {center: [0.0, 0.0], size: [6.0, 0.2]}
""",
        "walled.yaml", settings=load_world_settings()
    )
    assert find_path(w, ST) is None


def test_gap_narrower_than_clearance_is_closed() -> None:
    # a 0.15 m gap: the CoM needs 2 x 0.10 m, so there is no path
    w = parse_map(
        """
bounds: [-3, -3, 3, 3]
start: [0.0, -1.5, 0.0]
goal: [0.0, 1.5]
obstacles:
  - box: {center: [-1.575, 0.0], size: [3.0, 0.2]}
  - box: {center: [1.575, 0.0], size: [3.0, 0.2]}
""",
        "gap.yaml", settings=load_world_settings()
    )
    assert find_path(w, ST) is None


def test_shortcut_keeps_validity() -> None:
    free = FreeSpace(ObstacleSet.from_obstacles([]), (-1.0, -1.0, 1.0, 1.0), 0.1, 0.1)
    zig = np.array([[-0.5, -0.5], [-0.4, 0.3], [0.0, -0.2], [0.5, 0.5]])
    out = shortcut(zig, free)
    assert len(out) == 2 and np.allclose(out[[0, -1]], zig[[0, -1]])


def test_plan_astar_rejects_invalid_endpoints() -> None:
    free = FreeSpace(ObstacleSet.from_obstacles([]), (-1.0, -1.0, 1.0, 1.0), 0.1, 0.1)
    assert plan_astar(free, np.array([0.95, 0.0]), np.array([0.0, 0.0]), 0.02) is None


def test_zero_clearance_still_refuses_obstacles() -> None:
    from shapely.geometry import Point as P
    from shapely.geometry import box as sbox

    from cobra_cli.world.model import Obstacle

    obs = ObstacleSet.from_obstacles(
        [
            Obstacle("circle", {"center": (0.0, 0.0), "radius": 0.3}, P(0, 0).buffer(0.3)),
            Obstacle("box", {"center": (1.0, 0.0), "size": (0.2, 0.2), "yaw": 0.0}, sbox(0.9, -0.1, 1.1, 0.1)),
        ]
    )
    free = FreeSpace(obs, (-2.0, -2.0, 2.0, 2.0), 0.0, 0.0)
    assert not free.point_valid(0.0, 0.1) and not free.point_valid(1.0, 0.0)
    assert free.point_valid(0.0, 0.31) and free.point_valid(1.0, 0.11)
    assert not free.segment_valid(np.array([-1.0, 0.0]), np.array([1.5, 0.0]))
    assert free.segment_valid(np.array([-1.0, 0.5]), np.array([1.5, 0.5]))


def _weighted_cost(cells: np.ndarray, cost: np.ndarray) -> float:
    c = cost[cells[:, 0], cells[:, 1]]
    return float((np.hypot(*np.diff(cells, axis=0).T) * 0.5 * (c[:-1] + c[1:])).sum())


@pytest.mark.parametrize("seed", range(4))
def test_grid_astar_with_cell_costs_is_optimal(seed: int) -> None:
    """With cost factors >= 1 the reduced-cost search is still A* with a consistent heuristic: optimal."""
    rng = np.random.default_rng(100 + seed)
    occ = rng.random((30, 30)) < 0.25
    cost = 1.0 + 3.0 * rng.random((30, 30))
    s, g = (0, 0), (29, 29)
    occ[s] = occ[g] = False
    ref = _dijkstra_cost(occ, s, g, cost)
    cells = grid_astar(occ, s, g, cost=cost)
    if not np.isfinite(ref):
        assert cells is None
        return
    _check_cells(occ, cells, s, g)
    assert _weighted_cost(cells, cost) == pytest.approx(ref, rel=1e-9)
    band = band_astar(occ, s, g, 4, 2, cost)  # two-level: valid, never better than optimal
    _check_cells(occ, band, s, g)
    assert _weighted_cost(band, cost) >= ref - 1e-9


def test_shortcut_keeps_the_required_clearance() -> None:
    """A path that keeps 0.5 m from a disc is not pulled back to the 0.1 m clearance when its pieces
    require what they had; without the requirement it is."""
    obs = ObstacleSet.from_obstacles(parse_map("bounds: [-3, -3, 3, 3]\nstart: [-2, 0, 0]\ngoal: [2, 0]\n"
                                               "obstacles:\n  - circle: {center: [0, 0], radius: 0.3}\n",
                                               "disc.yaml", settings=load_world_settings()).obstacles)
    free = FreeSpace(obs, (-3.0, -3.0, 3.0, 3.0), 0.1, 0.1)
    ang = np.linspace(np.pi, 0.0, 41)
    arc = np.column_stack([0.8 * np.cos(ang), 0.8 * np.sin(ang)])  # 0.5 m from the disc
    path = np.vstack([[-2.0, 0.0], arc, [2.0, 0.0]])
    req = np.array([min(0.5, segment_clearance(free, a, b)) for a, b in zip(path[:-1], path[1:], strict=True)])
    kept = shortcut(path, free, required=req)
    tight = shortcut(path, free)
    assert free.path_valid(kept) and free.path_valid(tight)
    keep_d = min(segment_clearance(free, a, b) for a, b in zip(kept[:-1], kept[1:], strict=True))
    tight_d = min(segment_clearance(free, a, b) for a, b in zip(tight[:-1], tight[1:], strict=True))
    assert keep_d >= req.min() * (1 - 1e-9) > 0.45 and tight_d < 0.2
    assert path_length(tight) < path_length(kept) <= path_length(path) + 1e-9


def test_preferred_clearance_takes_the_wide_way_and_still_passes_a_gap() -> None:
    """The shortest path squeezes between two discs 0.5 m apart; with the preference (p = 0.85 m) the
    path goes around them, keeping more than the gap allows. A gap that is the only way stays usable."""
    text = ("bounds: [-3, -3, 3, 3]\nstart: [-2, 0, 1.5708]\ngoal: [2, 0]\nobstacles:\n"
            "  - circle: {center: [0, 0.5], radius: 0.25}\n  - circle: {center: [0, -0.5], radius: 0.25}\n")
    w = parse_map(text, "gap2.yaml", settings=load_world_settings())
    pref = replace(ST, astar_preferred_clearance_m=0.85, astar_clearance_weight=3.0)
    short, wide = find_path(w, ST), find_path(w, pref)
    free = FreeSpace.from_world(w, ST.clearance_m)
    assert free.path_valid(short) and free.path_valid(wide)
    d = [min(segment_clearance(free, a, b) for a, b in zip(p[:-1], p[1:], strict=True)) for p in (short, wide)]
    assert d[0] < 0.26 and d[1] > 0.5
    assert path_length(short) < path_length(wide) < 1.5 * path_length(short)
    walls = text + "  - box: {center: [0, 1.9], size: [0.4, 2.3]}\n  - box: {center: [0, -1.9], size: [0.4, 2.3]}\n"
    only_gap = find_path(parse_map(walls, "gap3.yaml", settings=load_world_settings()), pref)
    assert only_gap is not None and FreeSpace.from_world(w, ST.clearance_m).path_valid(only_gap)
    assert abs(_crossing_y(only_gap)) < 0.25 < 0.75 < abs(_crossing_y(wide))  # through the gap / around


def _crossing_y(path: np.ndarray) -> float:
    """y where the polyline first crosses x = 0."""
    for a, b in zip(path[:-1], path[1:], strict=True):
        if a[0] <= 0.0 <= b[0] and b[0] > a[0]:
            return float(a[1] + (b[1] - a[1]) * (0.0 - a[0]) / (b[0] - a[0]))
    raise AssertionError("the path does not cross x = 0")


def test_clearance_cost_is_one_beyond_the_preferred_clearance() -> None:
    w = parse_map("bounds: [-3, -3, 3, 3]\nstart: [-2, 0, 0]\ngoal: [2, 0]\n"
                  "obstacles:\n  - circle: {center: [0, 0], radius: 0.3}\n", "disc.yaml", settings=load_world_settings())
    free = FreeSpace.from_world(w, 0.1)
    grid = occupancy_grid(free, 0.02)
    cost = clearance_cost(grid, free, 0.85, 3.0)
    c = grid.center(np.argwhere(np.ones_like(grid.occ)))
    d = np.minimum(free.obstacles.distance_points(c), np.min(np.abs(np.column_stack([c + 3, 3 - c])), axis=1))
    cc = cost.ravel()
    free_cells = ~grid.occ.ravel()
    assert np.all(cc[free_cells & (d > 0.85 + 0.03)] == 1.0)
    assert np.all(cc[free_cells & (d < 0.85 - 0.03)] > 1.0)
    assert cc[free_cells].max() <= 4.0 + 1e-12


def test_large_map_gets_a_coarser_grid_with_a_warning(caplog) -> None:
    """A map that would exceed max_grid_cells at grid_resolution_m is planned on the finest whole-millimetre
    grid that fits, and the path still keeps the clearance at the exact geometry."""
    w = parse_map(WALL_MAP, "wall.yaml", settings=load_world_settings())
    free = FreeSpace.from_world(w, ST.clearance_m)
    with caplog.at_level("WARNING", logger="cobra.planning"):
        grid = occupancy_grid(free, 0.02, max_cells=10_000)  # 300 x 300 at 2 cm
    assert grid.occ.size <= 10_000 and grid.res == pytest.approx(0.06)  # 6 m / 100 cells
    assert "using 0.06 m cells" in caplog.text
    path = find_path(w, replace(ST, max_grid_cells=10_000))
    assert path is not None and free.path_valid(path)
    assert path[:, 0].min() <= -1.6 - ST.clearance_m + 1e-6  # still around the wall's end


def test_grid_coarser_than_the_clearance_is_refused() -> None:
    w = load_map(MAPS[[p.stem for p in MAPS].index("scattered")], settings=load_world_settings())  # 8 m x 8 m
    free = FreeSpace.from_world(w, ST.clearance_m)
    with pytest.raises(InvalidInput, match="coarser than clearance_m"):
        occupancy_grid(free, 0.02, max_cells=1_000)  # would need 0.253 m cells
