"""MuJoCo engine on one 10 s sidewind-left run (shared, module scope)."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.robot.kinematics import Kinematics
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.engines import joints_for_gait, simulate
from cobra_cli.sim.mjcf import load_mujoco_settings
from cobra_cli.sim.mujoco_engine import hysteresis, simulate_run, video_unavailable_reason

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sidewind():
    desc = load_description()
    joints = joints_for_gait(desc, "sidewind-left", 10.0, load_cpg_settings(), load_gaits(desc=desc))
    return desc, joints, simulate_run(desc, joints, (0.0, 0.0, 0.0), settings=load_mujoco_settings())


def test_sidewinding_moves_at_least_one_metre(sidewind):
    desc, joints, run = sidewind
    d = np.linalg.norm(run.com[-1, :2] - run.com[0, :2])
    assert d >= 1.0, f"sidewind-left moved only {d:.3f} m in 10 s"
    assert run.duration_s == pytest.approx(10.0, abs=1e-6)
    assert len(run.t) == len(joints.t)  # 200 Hz log


def test_logged_state_is_consistent(sidewind):
    desc, joints, run = sidewind
    np.testing.assert_allclose(Kinematics(desc).fk_batch(run.X_b), run.P_links, atol=1e-9)
    # the body never leaves the ground or sinks into it
    z = run.P_links[:, 2, :]
    assert z.min() > desc.radius - 0.003 and z.max() < 0.5
    # ground carries the weight on average; nearly every sample has a link in contact (the stiff
    # contact chatters: a few samples see no contact force at all, see configs/mujoco.yaml)
    W = desc.total_mass * 9.81
    assert run.grf.sum(axis=1).mean() == pytest.approx(W, rel=0.05)
    assert run.contacts.any(axis=1)[40:].mean() > 0.95
    # contact points lie on the ground, and the contacting links are near the ground
    gc = run.ground_contacts
    assert len(gc.k) > 100 and np.abs(gc.pos[:, 2]).max() < 0.002
    assert np.all(z[gc.k, gc.link] < desc.radius + 0.08)
    assert run.collisions.sum() == 0  # open ground, no walls


def test_engine_registry_returns_a_simresult():
    desc = load_description()
    joints = joints_for_gait(desc, "sidewind-left", 1.0, load_cpg_settings(), load_gaits(desc=desc))
    res = simulate("mujoco", desc, joints, (1.0, 2.0, 0.5), settings=load_mujoco_settings(), rom_settings=load_rom_settings())
    assert res.engine == "mujoco"
    T = len(res.t)
    assert res.com.shape == (T, 3) and res.contacts.shape == (T, desc.n_links)
    assert res.grf.shape == (T, desc.n_links) and res.physics_contacts.dtype == bool
    np.testing.assert_allclose(res.com[0, :2], [1.0, 2.0], atol=0.01)
    assert res.heading[0] == pytest.approx(0.5, abs=0.02)
    assert res.realtime_factor > 0


def test_walls_are_hit_and_counted():
    """A robot started against a wall registers robot-obstacle contacts."""
    from shapely.geometry import box

    from cobra_cli.world.model import Obstacle, World

    desc = load_description()
    wall = box(-1.0, 0.035, 1.0, 0.3)  # the body's side touches it along y = 0.035
    world = World("w", "w", (-3, -3, 3, 3), (0, 0, 0), (1, 1), 0.1, (Obstacle("box", {}, wall),))
    joints = joints_for_gait(desc, "sidewind-left", 2.0, load_cpg_settings(), load_gaits(desc=desc))
    run = simulate_run(desc, joints, (0.0, 0.0, 0.0), world=world, settings=load_mujoco_settings())
    assert run.collisions.max() >= 1


def test_hysteresis_debounces():
    f = np.array([0, 1.0, 0, 1.0, 0, 0, 0, 0.3, 0.3, 1.0])[:, None]
    c = hysteresis(f, on=0.5, off=0.2, min_off=2)[:, 0]
    assert c.tolist() == [False, True, True, True, True, False, False, False, False, True]


def test_video_reason_is_one_line(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    msg = video_unavailable_reason("x.gif")
    assert msg and "MUJOCO_GL" in msg and "\n" not in msg
    assert "gif" in video_unavailable_reason("x.avi")


@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_normal_forces_match_mj_contact_force(cone):
    import dataclasses

    import mujoco

    from cobra_cli.sim import mjcf
    from cobra_cli.sim.mujoco_engine import _contact_normal_forces, initial_base_state

    desc = load_description()
    s = load_mujoco_settings()
    s = dataclasses.replace(s, physics=dataclasses.replace(s.physics, cone=cone))
    model = mjcf.build_model(desc, s)
    data = mujoco.MjData(model)
    idx = mjcf.model_index(model, desc)
    X = initial_base_state(desc, (0, 0, 0), np.linspace(-0.4, 0.4, desc.n_joints))
    mjcf.set_base_state(model, data, desc, X, idx)
    assert mjcf.rest_on_ground(model, data, idx) >= 0.0  # lifted: the bent links dip below their origins
    np.testing.assert_allclose(mjcf.link_low_points(model, data, idx).min(), 0.0, atol=1e-12)
    data.ctrl[:] = X[6:]
    mujoco.mj_step(model, data, nstep=300)
    totals = []
    f6 = np.zeros(6)
    for _ in range(200):  # per physics step: the stiff contact chatters, so average the total
        mujoco.mj_step(model, data)
        con = data.contact
        fn = _contact_normal_forces(np.array(con.efc_address), np.array(con.dim), np.array(data.efc_force),
                                    cone == "elliptic")
        ref = []
        for i in range(data.ncon):
            mujoco.mj_contactForce(model, data, i, f6)
            ref.append(f6[0])
        np.testing.assert_allclose(fn, ref, rtol=1e-9, atol=1e-9)
        ground = [i for i in range(data.ncon) if idx.ground in con.geom[i]]
        totals.append(sum(ref[i] for i in ground))
    # at rest the ground carries the weight
    assert np.mean(totals) == pytest.approx(desc.total_mass * 9.81, rel=0.05)
