"""The fast paths that make large maps tractable give the answers of the plain computations they replace:
segment distances through the disc grid and the STRtree, the batched segment test of the pattern search,
the vectorised occupancy stamping, the free area by overlapping groups, and the map parser's constructor."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from shapely.geometry import box
from shapely.ops import unary_union

from cobra_cli.planning import astar
from cobra_cli.planning.geometry import FreeSpace, ObstacleSet
from cobra_cli.world import mapfile as mf


def _random_obstacles(seed: int = 0, n_discs: int = 400, n_boxes: int = 30) -> ObstacleSet:
    rng = np.random.default_rng(seed)
    discs = np.column_stack([rng.uniform(0, 20, n_discs), rng.uniform(0, 20, n_discs), rng.uniform(0.02, 0.3, n_discs)])
    polys = []
    for cx, cy, w, h in zip(rng.uniform(0, 20, n_boxes), rng.uniform(0, 20, n_boxes), rng.uniform(0.1, 1, n_boxes),
                            rng.uniform(0.1, 1, n_boxes), strict=True):
        polys.append(np.array([[cx, cy], [cx + w, cy], [cx + w, cy + h], [cx, cy + h]]))
    return ObstacleSet.from_pieces(polys, None, [tuple(d) for d in discs], list(range(n_discs)))


def _brute(obs: ObstacleSet, p: np.ndarray, q: np.ndarray) -> float:
    """Every obstacle measured: the small-map branch of distance_segment on the whole set."""
    import shapely
    from shapely.geometry import LineString, Point

    d = float(obs._disc_segment_distance(np.arange(len(obs.discs)), p, q).min())
    line = LineString([p, q]) if np.any(p != q) else Point(p)
    d = min(d, float(shapely.distance(line, np.asarray(obs.shapes, dtype=object)).min()))
    return max(d, 0.0)


@pytest.mark.parametrize("scale", [0.0, 0.05, 1.0, 8.0])
def test_indexed_segment_distance_is_the_distance_to_every_obstacle(scale):
    obs = _random_obstacles()
    assert len(obs) > 64  # the indexed branch
    rng = np.random.default_rng(1)
    P = rng.uniform(-1, 21, (200, 2))
    Q = P + rng.normal(0, scale, (200, 2))
    Q[:10, 0] = P[:10, 0]  # vertical segments
    for p, q in zip(P, Q, strict=True):
        exact = _brute(obs, p, q)
        assert obs.distance_segment(p, q) == exact
        capped = obs.distance_segment(p, q, upto=0.1)
        assert capped == exact if exact < 0.1 else capped >= 0.1


def test_batched_segment_test_agrees_with_one_at_a_time():
    """FreeSpace.segments_valid on a local set (FreeSpace.near) = segment_valid on the whole map."""
    obs = _random_obstacles(2, n_discs=300, n_boxes=10)
    free = FreeSpace(obs, (0.0, 0.0, 20.0, 20.0), 0.1, 0.1)
    rng = np.random.default_rng(3)
    n_valid = 0
    for _ in range(40):
        a, w = rng.uniform(0.5, 19.5, 2), rng.uniform(0.5, 19.5, 2)
        w = a + 0.5 * (w - a) * rng.uniform(0, 1)
        delta, req = 0.05, float(rng.choice([0.1, 0.3]))
        loc = free.near([(a, w)], delta + max(free.clearance, req) + 1e-6, {})
        C = w + delta * rng.uniform(-1, 1, (12, 2)) / math.sqrt(2)
        ok = loc.segments_valid(np.broadcast_to(a, C.shape), C, req)
        ref = np.array([free.segment_valid(a, c, req) for c in C])
        assert np.array_equal(ok, ref)
        n_valid += int(ref.sum())
    assert 0 < n_valid < 40 * 12  # both outcomes occur


def test_disc_stamping_blocks_the_cells_of_the_per_disc_loop():
    rng = np.random.default_rng(0)
    xs, ys = (np.arange(300) + 0.5) * 0.05, (np.arange(200) + 0.5) * 0.05
    D = np.column_stack([rng.uniform(-1, 16, 150), rng.uniform(-1, 11, 150), rng.choice([0.03, 0.2, 0.9], 150)])
    thr = 0.1 + 0.5 * math.sqrt(2) * 0.05
    ref = np.zeros((300, 200), bool)
    for cx, cy, r in D:
        i0, i1 = astar._window(xs, cx - r - thr, cx + r + thr)
        j0, j1 = astar._window(ys, cy - r - thr, cy + r + thr)
        if i0 < i1 and j0 < j1:
            dx, dy = xs[i0:i1, None] - cx, ys[None, j0:j1] - cy
            ref[i0:i1, j0:j1] |= dx * dx + dy * dy <= (r + thr) ** 2
    for chunk in (2_000_000, 3000):
        occ = np.zeros_like(ref)
        astar._stamp_discs(occ, xs, ys, D, thr, chunk_cells=chunk)
        assert np.array_equal(occ, ref)
    assert 0 < ref.sum() < ref.size


def test_free_area_is_the_area_outside_the_union():
    """Overlapping circles, a box across the bounds' edge and a lone circle: the grouped computation equals
    the plain union clipped to the bounds."""
    text = """bounds: [0, 0, 10, 10]
start: [5, 1, 0]
goal: [5, 8]
obstacles:
  - circle: {center: [2, 5], radius: 0.5}
  - circle: {center: [2.6, 5], radius: 0.5}
  - circle: {center: [3.1, 5.2], radius: 0.3}
  - box: {center: [9.8, 5], size: [1.0, 2.0]}
  - circle: {center: [7, 3], radius: 0.4}
  - polygon: [[0, 9], [1, 9.5], [-1, 10.5]]
"""
    w = mf.parse_map(text, "m.yaml", clearance=0.1, settings=mf.load_world_settings())
    b = box(*w.bounds)
    ref = b.area - unary_union([o.geometry for o in w.obstacles]).intersection(b).area
    assert mf.free_area(w) == pytest.approx(ref, abs=1e-9)
    # the overlaps and the parts beyond the bounds are not subtracted twice or at all
    assert mf.free_area(w) > b.area - sum(o.geometry.area for o in w.obstacles) + 0.5


@pytest.mark.parametrize("doc", [
    "a: 1\nb: [0x1f, .inf, -.inf, .nan, 1:30, 017, 00, 1_000, 2.5e+3, 1e5, 1., .5, -.5, +5, 1_0.5, 190:20:30.15]\n",
    "a: [null, ~, true, No, yes, 2001-02-03, '1.5', '', 'x: y']\nc: &x {p: 1}\nd: *x\ne: {<<: *x, q: 2}\n",
    "- {circle: {center: [1.25, -3.5], radius: 0.05}}\n- [[0, 0], [1, 0]]\n",
])
def test_map_parser_constructs_what_safe_load_does(doc):
    _, data = mf._compose(doc, "m.yaml")
    ref = yaml.safe_load(doc)
    assert repr(data) == repr(ref)  # nan != nan: compare the printed values


def test_map_parser_refuses_duplicate_keys_with_their_line():
    with pytest.raises(mf.InvalidInput, match=r"^m\.yaml:3: a: duplicate key$"):
        mf._compose("a: 1\nb: 2\na: 3\n", "m.yaml")
    with pytest.raises(mf.InvalidInput, match=r"^m\.yaml:1: q: duplicate key$"):
        mf._compose("e: {<<: {p: 1}, q: 2, q: 3}\n", "m.yaml")


def _circles_map(n: int = 300, extra: str = "", bad: int | None = None) -> str:
    from benchmarks.bench_scale import scale_map_text

    lines = scale_map_text(3, size=20.0, n=n, radius=0.05).splitlines()
    if bad is not None:  # obstacle `bad` gets radius 0
        i = lines.index("obstacles:") + 1 + bad
        lines[i] = lines[i].replace("radius: 0.05", "radius: 0")
    return "\n".join(lines) + "\n" + extra


def test_the_one_line_circles_fast_path_reads_what_the_full_parse_reads():
    text = _circles_map()
    assert mf._simple_circles(text) is not None
    fast = mf.parse_map(text, "m.yaml", 0.1, settings=mf.load_world_settings())
    full = mf._parse_map(text, "m.yaml", 0.1, mf.load_world_settings(), None)
    assert len(fast.obstacles) == len(full.obstacles) == 300
    for a, b in zip(fast.obstacles, full.obstacles, strict=True):
        assert (a.kind, a.params, a.line) == (b.kind, b.params, b.line) and a.geometry.equals_exact(b.geometry, 0)
    assert (fast.name, fast.bounds, fast.start, fast.goal) == (full.name, full.bounds, full.start, full.goal)


def test_the_fast_path_leaves_errors_and_other_layouts_to_the_full_parse():
    with pytest.raises(mf.InvalidInput) as fast:
        mf.parse_map(_circles_map(bad=7), "m.yaml", 0.1, settings=mf.load_world_settings())
    with pytest.raises(mf.InvalidInput) as full:
        mf._parse_map(_circles_map(bad=7), "m.yaml", 0.1, mf.load_world_settings(), None)
    assert str(fast.value) == str(full.value) and str(fast.value).startswith("m.yaml:13: obstacles[7].circle.radius")
    # another obstacle form in the block, a duplicate key after it: the plain parse, its messages
    mixed = _circles_map() + "  - box: {center: [5, 5], size: [0.2, 0.2]}\n"
    assert mf._simple_circles(mixed) is None and len(mf.parse_map(mixed, "m.yaml", 0.1, settings=mf.load_world_settings()).obstacles) == 301
    with pytest.raises(mf.InvalidInput, match=r"^m\.yaml:\d+: goal: duplicate key$"):
        mf.parse_map(_circles_map(extra="goal: [3, 3]\n"), "m.yaml", 0.1, settings=mf.load_world_settings())
