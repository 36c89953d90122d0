"""The corridor's tangent half-plane stage in C (planning/corridor_kernel.c) against the numpy code it
replaces (corridor._tangent_halfplanes with ``corridor_native: false``): the same algorithm, so the same
polygons to rounding (within 1e-9 m: plain C arithmetic, not numpy's BLAS rounding), on the bundled maps,
on generated maps of every family and on random maps; and the numpy code when there is no compiler."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st_
from shapely.geometry import Polygon

from cobra_cli.errors import InvalidInput
from cobra_cli.planning import corridor as cmod
from cobra_cli.planning.corridor import check_corridor, decompose, start_body_segment
from cobra_cli.planning.geometry import ObstacleSet
from cobra_cli.planning.pipeline import plan_path
from cobra_cli.planning.settings import load_planning_settings
from cobra_cli.world.generate import generate_map, load_generate_settings
from cobra_cli.world.mapfile import body_extent, load_map, load_world_settings, parse_map
from tests.planning.test_planning_random_maps import ST, world_text

MAPS = sorted((Path(__file__).resolve().parents[2] / "maps").glob("*.yaml"))
needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


def _both(world, st):
    """(numpy corridor, C corridor, obstacles) along the A* path of ``world`` with its start body."""
    rec = plan_path(world, st)
    assert rec.status == "path"
    obs = ObstacleSet.from_world(world)
    ext = body_extent()
    body = start_body_segment(world.start, ext.front, ext.back)
    ref = decompose(rec.nominal_path, obs, world.bounds, replace(st, corridor_native=False), body)
    nat = decompose(rec.nominal_path, obs, world.bounds, replace(st, corridor_native=True), body)
    return ref, nat, obs


TOL = 1e-9  # m


def _assert_same(ref, nat) -> None:
    """The same polygons within TOL: as many, each within TOL of the other (Hausdorff distance of the two
    vertex polygons), their half-planes within TOL where they have as many."""
    assert len(ref.polygons) == len(nat.polygons)
    for p, q in zip(ref.polygons, nat.polygons, strict=True):
        assert p.segment_index == q.segment_index
        assert Polygon(p.vertices).hausdorff_distance(Polygon(q.vertices)) <= TOL
        if p.A.shape == q.A.shape:
            assert np.allclose(p.A, q.A, rtol=0, atol=TOL) and np.allclose(p.b, q.b, rtol=0, atol=TOL)


@needs_cc
def test_the_kernel_builds_and_is_used(monkeypatch):
    assert cmod._kernel_library() is not None
    calls = []
    real = cmod._native_tangent
    monkeypatch.setattr(cmod, "_native_tangent", lambda *a: calls.append(1) or real(*a))
    st = load_planning_settings()
    w = load_map(MAPS[0], clearance=st.clearance_m, settings=load_world_settings())
    decompose(plan_path(w, st).nominal_path, ObstacleSet.from_world(w), w.bounds, st)
    assert calls


@needs_cc
@pytest.mark.parametrize("map_path", MAPS, ids=lambda p: p.stem)
def test_kernel_and_numpy_agree_on_bundled_maps(map_path):
    st = load_planning_settings()
    ref, nat, obs = _both(load_map(map_path, clearance=st.clearance_m, settings=load_world_settings()), st)
    _assert_same(ref, nat)
    assert check_corridor(nat, obs) == []


@needs_cc
@pytest.mark.parametrize("kind", ["clutter", "corridor", "room-turn", "gap"])
def test_kernel_and_numpy_agree_on_generated_maps(kind):
    """Many pieces and discs per segment, pieces cut by the local box and the bounds, start bodies."""
    st = load_planning_settings()
    compared = 0
    for seed in range(8 if kind == "clutter" else 3):
        world = generate_map(kind, seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        if plan_path(world, st).status != "path":
            continue
        ref, nat, obs = _both(world, st)
        _assert_same(ref, nat)
        assert check_corridor(nat, obs) == []
        compared += 1
    assert compared >= 2


def test_without_a_compiler_the_numpy_code_runs(monkeypatch, tmp_path, request):
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    cmod._kernel_library.cache_clear()
    request.addfinalizer(cmod._kernel_library.cache_clear)  # later tests load the real kernel again
    assert cmod._kernel_library() is None
    st = load_planning_settings()
    w = load_map(MAPS[-1], clearance=st.clearance_m, settings=load_world_settings())
    obs = ObstacleSet.from_world(w)
    cor = decompose(plan_path(w, st).nominal_path, obs, w.bounds, st)
    assert len(cor.polygons) >= 1 and check_corridor(cor, obs) == []
    assert not list(tmp_path.glob("*.so"))


@needs_cc
def test_kernel_and_numpy_agree_with_a_box_as_the_keep_set():
    """The bridge polygons (planning/bridge.py) keep a box's four corners in the polygon, not a body's
    two ends."""
    st = load_planning_settings()
    compared = 0
    for seed in range(6):
        world = generate_map("clutter", seed, settings=load_generate_settings(), world_settings=load_world_settings()).world
        rec = plan_path(world, st)
        if rec.status != "path":
            continue
        obs = ObstacleSet.from_world(world)
        x, y, yaw = world.start
        c, s = np.cos(yaw), np.sin(yaw)
        corners = np.array([[x + c * u - s * v, y + s * u + c * v] for u, v in
                            ((-0.85, -0.1), (0.85, -0.1), (0.85, 0.1), (-0.85, 0.1))])
        seg = rec.nominal_path[:2]
        ref = decompose(seg, obs, world.bounds, replace(st, corridor_native=False), corners)
        nat = decompose(seg, obs, world.bounds, replace(st, corridor_native=True), corners)
        _assert_same(ref, nat)
        compared += 1
    assert compared >= 3


@needs_cc
@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(text=world_text(), margin=st_.sampled_from([2.0, 0.5]))
def test_kernel_and_numpy_agree_on_random_maps(text, margin):
    """Random circles, boxes, convex and concave polygons (the property tests' maps), local boxes cut by
    the bounds or not."""
    try:
        world = parse_map(text, "random.yaml", ST.clearance_m, settings=load_world_settings())
    except InvalidInput:
        assume(False)
        return
    rec = plan_path(world, ST)
    assume(rec.status == "path")
    obs = ObstacleSet.from_world(world)
    ext = body_extent()
    body = start_body_segment(world.start, ext.front, ext.back)
    cfg = replace(ST, corridor_box_margin_m=margin)
    ref = decompose(rec.nominal_path, obs, world.bounds, replace(cfg, corridor_native=False), body)
    nat = decompose(rec.nominal_path, obs, world.bounds, replace(cfg, corridor_native=True), body)
    _assert_same(ref, nat)


@needs_cc
def test_a_changed_kernel_source_builds_a_new_library(monkeypatch, tmp_path):
    """cbuild names the library by the hash of its source and flags: the same source is loaded from the
    cache without a build, a changed one (this kernel's edits) gets its own library."""
    from cobra_cli.cbuild import build_shared

    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    src = (Path(cmod.__file__).with_name("corridor_kernel.c")).read_bytes()
    a = build_shared(src, ["-O2"], "cobra_corridor", "kernel", announce=False)
    t = a.stat().st_mtime_ns
    assert build_shared(src, ["-O2"], "cobra_corridor", "kernel", announce=False) == a and a.stat().st_mtime_ns == t
    b = build_shared(src + b"\n/* changed */\n", ["-O2"], "cobra_corridor", "kernel", announce=False)
    assert b != a and a.exists() and b.exists() and len(list(tmp_path.glob("cobra_corridor-*.so"))) == 2
