"""The lattice's primitive table (planning/lattice/primitives.py): motion per gait, footprints, cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely

from cobra_cli.planning.lattice import table as table_mod
from cobra_cli.planning.lattice.primitives import ramp_duration
from cobra_cli.planning.lattice.table import load_primitive_table
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.mjcf import load_mujoco_settings


def test_table_motion_matches_the_gaits(table) -> None:
    """Sidewinding moves ~0.5 m sideways per 2 s cycle, turning turns ~1 rad, forward crawls ~0.06 m."""
    sw, turn, fwd = table.by_name("sidewind-left"), table.by_name("turn-left"), table.by_name("forward")
    assert 0.4 < sw.delta[1] < 0.6 and abs(sw.delta[0]) < 0.1 and sw.duration == pytest.approx(2.0)
    assert table.by_name("sidewind-right").delta[1] == pytest.approx(-sw.delta[1], abs=1e-6)  # the mirror gait
    assert 0.8 < turn.delta[2] < 1.3 and np.hypot(*turn.delta[:2]) < 0.15
    assert 0.03 < fwd.delta[0] < 0.1 and abs(fwd.delta[1]) < 0.01 and abs(fwd.delta[2]) < 0.01
    # half a cycle: half the time and about half the way (the mean of the cycle's two halves)
    half = table.by_name("sidewind-left/2")
    assert half.duration == pytest.approx(1.0) and half.delta[1] == pytest.approx(0.5 * sw.delta[1], rel=0.15)
    # the fastest translation is a sidewinding-type gait, not the crawl
    assert table.max_speed > 0.2 and table.max_speed >= sw.distance / sw.duration
    # a reduced-amplitude turn turns less than the full one
    assert 0.1 < table.by_name("turn-left@0.5").delta[2] < turn.delta[2]


def test_footprints_are_the_body_swept(table) -> None:
    """The crawl's footprint is a thin strip ~1.9 m long (links with their radius); sidewinding sweeps
    sideways; every footprint holds its start CoM."""
    fwd = table.by_name("forward").footprint
    x0, y0, x1, y1 = fwd.bounds
    assert 1.7 < x1 - x0 < 2.2 and y1 - y0 < 0.15
    sw = table.by_name("sidewind-left").footprint
    assert sw.bounds[3] > 0.5  # reaches past the 0.5 m the CoM moves
    assert all(p.footprint.contains(shapely.Point(0.0, 0.0)) for p in table.primitives)
    assert all(p.footprint.is_valid and p.footprint.geom_type == "Polygon" for p in table.primitives)


def test_gait_changes_cost_their_ramp(table) -> None:
    """A gait change is the CPG ramp in place and then half a cycle of the new gait: it lasts the ramp plus
    that half cycle, moves as the half cycle does, and covers both gaits' footprints."""
    cs = load_cpg_settings()
    for name in ("forward->sidewind-left", "sidewind-left->turn-right"):
        p = table.by_name(name)
        a, b = p.from_gait, p.gait
        ramp = ramp_duration(table.params[a].as_vector(), table.params[b].as_vector(), cs)
        half = table.by_name(f"{b}/2")
        assert p.kind == "switch" and np.allclose(p.delta, half.delta)
        assert p.duration >= ramp + half.duration and ramp > 0.5
        for g in (a, b):
            assert p.footprint.buffer(1e-6).covers(table.by_name(g).footprint)
    assert set(table.successors("")) == {i for i, p in enumerate(table.primitives) if p.kind == "start"}


def test_cache_hit_returns_the_same_table(tmp_path, monkeypatch, lattice_settings) -> None:
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    desc = load_description()
    gaits, cs, rs = load_gaits(desc=desc), load_cpg_settings(), load_rom_settings()
    small = dataclasses.replace(lattice_settings, gaits=("forward", "sidewind-left"), reduced_gaits=())
    a = load_primitive_table(desc, gaits, cs, rs, small)
    files = list(tmp_path.glob("lattice-model-*.pkl"))
    assert len(files) == 1 and a.key in files[0].name

    def no_measure(*_a, **_k):
        raise AssertionError("the cached table should have been used")

    monkeypatch.setattr(table_mod, "measure_model_table", no_measure)
    b = load_primitive_table(desc, gaits, cs, rs, small)
    assert b.key == a.key and [p.name for p in b.primitives] == [p.name for p in a.primitives]
    assert all(np.array_equal(p.delta, q.delta) and p.footprint.equals(q.footprint)
               for p, q in zip(a.primitives, b.primitives, strict=True))
    # another configuration is another key (and would be measured)
    other = dataclasses.replace(small, warmup_cycles=small.warmup_cycles + 1)
    with pytest.raises(AssertionError, match="cached table"):
        load_primitive_table(desc, gaits, cs, rs, other)
    cs2 = dataclasses.replace(cs, mu=cs.mu + 1.0)
    with pytest.raises(AssertionError, match="cached table"):
        load_primitive_table(desc, gaits, cs2, rs, small)


@pytest.mark.slow
def test_mujoco_table_and_comparison(tmp_path, monkeypatch, lattice_settings, table) -> None:
    """One gait measured in MuJoCo: sidewinding moves sideways there too, and the comparison says how far
    it differs from the motion model."""
    from cobra_cli.planning.lattice.primitives import compare_tables

    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    desc = load_description()
    small = dataclasses.replace(lattice_settings, gaits=("sidewind-left",), reduced_gaits=(), warmup_cycles=1)
    m = load_primitive_table(desc, load_gaits(desc=desc), load_cpg_settings(), load_rom_settings(), small,
                             engine="mujoco", mujoco_settings=load_mujoco_settings())
    sw = m.by_name("sidewind-left")
    assert m.engine == "mujoco" and 0.3 < sw.delta[1] < 0.8 and abs(sw.delta[0]) < 0.15
    rows = {r["name"]: r for r in compare_tables(table, m)}
    assert set(rows) == {"sidewind-left", "sidewind-left/2", "rest->sidewind-left"}
    r = rows["sidewind-left"]
    assert r["translation_diff_m"] == pytest.approx(np.hypot(*(sw.delta[:2] - table.by_name("sidewind-left").delta[:2])))
    assert r["translation_diff_m"] < 0.15
