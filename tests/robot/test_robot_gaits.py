"""Gait library: the number map (numpy and CasADi), presets, and what the issue requires of them."""

import casadi as ca
import numpy as np
import pytest

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import GaitNumbers, gait_params, gait_table, gait_vectors, load_gaits
from cobra_cli.robot.motion import MotionModel
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.engines import joints_for_gait

PRESETS = ["forward", "backward", "sidewind-left", "sidewind-right", "turn-left", "turn-right", "compact", "roll"]


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def model(desc):
    return MotionModel(desc, load_rom_settings())


@pytest.fixture(scope="module")
def runs(desc, model):
    """10 s of each preset from a straight start, as `cobra simulate --gait` runs it."""
    out = {}
    for name in PRESETS:
        j = joints_for_gait(desc, name, 10.0, load_cpg_settings(), load_gaits(desc=desc))
        out[name] = model.run_joints(j.q, float(j.t[1] - j.t[0]), model.pose_from_com(j.q[0], (0, 0), 0.0), heading0=0.0)
    return out


def test_presets_exist_and_are_full_parameter_sets(desc):
    g = load_gaits(desc=desc)
    assert list(g) == PRESETS
    for gait in g.values():
        p = gait.params
        assert p.amplitude.shape == (11,) and p.frequency.shape == (11,) and p.phase.shape == (10,)
        assert gait.description
        # servo speed limit a * omega
        assert np.all(np.abs(p.amplitude) * p.frequency <= desc.velocity_limit)


def test_gait_map_symbolic_matches_numeric(desc):
    nums = GaitNumbers(0.3, 0.7, -0.6, 1.2, 0.45, 0.2, -1.0)
    a, w, phi = gait_vectors(desc, *nums.as_tuple())
    s = ca.SX.sym("g", 7)
    A, W, PHI = gait_vectors(desc, *[s[i] for i in range(7)])
    f = ca.Function("f", [s], [A, W, PHI])
    An, Wn, Pn = (np.asarray(v).ravel() for v in f(np.array(nums.as_tuple())))
    assert np.allclose(An, a) and np.allclose(Wn, w) and np.allclose(Pn, phi)
    p = gait_params(desc, nums)
    assert np.allclose(p.amplitude[desc.pitch_joints], 0.3 * (1 + 0.2 * np.linspace(-1, 1, 11)[desc.pitch_joints]))
    assert np.allclose(p.frequency, 2 * np.pi * 0.45)


@pytest.mark.parametrize("name", PRESETS)
def test_no_frame_flip(runs, name):
    h = runs[name].rom.heading
    # a flip of x^ is a jump of pi; the heading moves continuously (largest step measured: 0.02 rad)
    assert np.max(np.abs(np.diff(h))) < 0.2
    # and x^ keeps pointing toward the head half of the body
    P = runs[name].P
    c = runs[name].com
    head = P[:, :2, 0] - c[:, :2]
    assert np.mean(head[:, 0] * np.cos(h) + head[:, 1] * np.sin(h) > 0) > 0.95


def test_sidewind_left_moves_sideways(runs):
    r = runs["sidewind-left"]
    d = r.com[-1, :2] - r.com[0, :2]
    assert np.hypot(*d) >= 1.0
    ang = np.arctan2(d[1], d[0]) - r.rom.heading[0]
    assert abs(np.degrees(np.arctan2(np.sin(ang), np.cos(ang)))) > 60
    assert np.sin(ang) > 0  # to the left


def test_forward_moves_along_axis_with_narrow_box(runs):
    r = runs["forward"]
    d = r.com[-1, :2] - r.com[0, :2]
    h0 = r.rom.heading[0]
    assert d[0] * np.cos(h0) + d[1] * np.sin(h0) >= 0.15
    assert np.max(r.rom.Delta[:, 1]) <= 0.15
    rb = runs["backward"]
    db = rb.com[-1, :2] - rb.com[0, :2]
    assert db[0] * np.cos(h0) + db[1] * np.sin(h0) <= -0.1


def test_turn_left_turns_in_place(runs):
    r = runs["turn-left"]
    assert r.rom.heading[-1] - r.rom.heading[0] >= 0.3
    assert np.hypot(*(r.com[-1, :2] - r.com[0, :2])) <= 0.3
    rr = runs["turn-right"]
    assert rr.rom.heading[-1] - rr.rom.heading[0] <= -0.3


def test_compact_has_a_shorter_box(runs):
    Dc = np.max(runs["compact"].rom.Delta[500:, :2], axis=0)
    Df = np.max(runs["forward"].rom.Delta[500:, :2], axis=0)
    assert Dc.max() < 0.8 * Df.max()


def test_gait_table_records(desc, model):
    rows = gait_table(load_gaits(desc=desc), model, warmup_cycles=1)
    assert [r["name"] for r in rows] == PRESETS
    for r in rows:
        assert set(r) >= {"name", "description", "cpg", "per_cycle", "box_half_extents_m"}
        assert set(r["per_cycle"]) == {"forward_m", "lateral_m", "turn_rad"}
        assert len(r["cpg"]["amplitude"]) == 11 and len(r["cpg"]["phase"]) == 10
        assert len(r["box_half_extents_m"]) == 3
    by = {r["name"]: r for r in rows}
    assert by["sidewind-left"]["per_cycle"]["lateral_m"] > 0.2 > -0.2 > by["sidewind-right"]["per_cycle"]["lateral_m"]
    assert by["forward"]["per_cycle"]["forward_m"] > 0 > by["backward"]["per_cycle"]["forward_m"]
    assert by["turn-left"]["per_cycle"]["turn_rad"] > 0 > by["turn-right"]["per_cycle"]["turn_rad"]
