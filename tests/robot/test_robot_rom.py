"""ROM (eqs. 2-7): straight body, pitch-only body, frame rules, numpy/CasADi agreement."""

import casadi as ca
import numpy as np
import pytest

from cobra_cli.robot.description import load_description
from cobra_cli.robot.kinematics import Kinematics, straight_base_state
from cobra_cli.robot.rom import (
    ReducedOrderModel,
    box_extents,
    com,
    contact_signal,
    contact_weights,
    frame_coordinates,
    heading_angle,
    relative_positions,
    rom_batch,
)


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def rom(desc):
    return ReducedOrderModel(desc)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, np.pi])
def test_straight_body(desc, rom, yaw):
    X = straight_base_state(desc, (0.3, -1.2), yaw)
    P = rom.kin.fk(X)
    # links on a 1.7 m line through the head along -x^ (the body trails behind the head)
    d = P - P[:, :1]
    u = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    assert np.allclose(np.cross(d.T, u), 0.0, atol=1e-12)
    assert np.linalg.norm(P[:, -1] - P[:, 0]) == pytest.approx(1.7, abs=1e-5)
    s = rom.evaluate(X)
    assert np.allclose(s.P_com[:2], [0.3, -1.2], atol=1e-12)
    assert np.allclose(s.Delta, [0.85, 0.0, 0.0], atol=1e-5)
    assert s.C.all() and s.C.shape == (12,)
    # x^ toward the head, z^ up, right-handed
    assert np.cos(s.heading - yaw) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(s.R_com[:, 2], [0, 0, 1])
    assert np.allclose(np.cross(s.R_com[:, 2], s.R_com[:, 0]), s.R_com[:, 1])
    assert np.allclose(s.R_com.T @ s.R_com, np.eye(3))


def test_pitch_only_body_keeps_z_vertical(desc, rom):
    """A body bent only in pitch has a horizontal smallest-variance axis; z^ must stay up and eq. 7
    must pick the lowest links only."""
    X = straight_base_state(desc, (0.0, 0.0), 0.4)
    q = np.zeros(desc.n_joints)
    q[desc.pitch_joints] = 0.4 * np.sin(np.arange(len(desc.pitch_joints)) * 1.3)
    X[6:] = q
    P = rom.kin.fk(X)
    # the plain SVD's third axis is horizontal here: the pitfall the rule avoids
    U = np.linalg.svd(P - P.mean(1, keepdims=True))[0]
    assert abs(U[2, 2]) < 0.5
    s = rom.evaluate(X)
    assert np.allclose(s.R_com[:, 2], [0, 0, 1])
    assert np.cos(s.heading - 0.4) > 0.99  # the body axis, not tipped over
    z = P[2]
    assert np.array_equal(s.C, z <= z.min() + 0.015)
    assert 0 < s.C.sum() < desc.n_links


def test_heading_continuity_rule(desc, rom):
    X = straight_base_state(desc, (0, 0), 0.2)
    P = rom.kin.fk(X)
    # with a previous frame pointing the other way the axis sense follows it (paper's flip rule)
    s_prev = rom.from_points(P, prev=0.2 + np.pi - 0.1)
    assert np.cos(s_prev.heading - (0.2 + np.pi)) == pytest.approx(1.0, abs=1e-9)
    # batch: headings stay continuous through a full turn of the body
    yaws = np.linspace(0, 4 * np.pi, 200)
    Pb = np.stack([rom.kin.fk(straight_base_state(desc, (0, 0), y)) for y in yaws])
    tr = rom_batch(Pb, desc.mass)
    assert np.allclose(tr.heading, yaws, atol=1e-9)


def test_box_center_and_extents_match_definition(desc, rom):
    rng = np.random.default_rng(0)
    X = straight_base_state(desc, (0, 0), 0.0)
    X[6:] = rng.uniform(-0.6, 0.6, desc.n_joints)
    s = rom.evaluate(X)
    P = rom.kin.fk(X)
    Pbar = s.R_com.T @ (P - s.P_com[:, None])  # eq. (5) with R's columns the axes
    assert np.allclose(s.Delta, 0.5 * (Pbar.max(1) - Pbar.min(1)))
    assert np.allclose(s.box_center, 0.5 * (Pbar.max(1) + Pbar.min(1)))
    assert np.array_equal(s.C, Pbar[2] <= Pbar[2].min() + 0.015)


def test_generic_functions_agree_numpy_casadi(desc):
    rng = np.random.default_rng(1)
    kin = Kinematics(desc)
    X = straight_base_state(desc, (0.5, 0.1), 1.0)
    X[6:] = rng.uniform(-0.5, 0.5, desc.n_joints)
    P = kin.fk(X)
    Ps = ca.SX.sym("P", 3, desc.n_links)
    ref = ca.SX.sym("ref")
    Pt_s, c_s = relative_positions(Ps, desc.mass)
    h_s = heading_angle(Pt_s, ref)
    Pbar_s = frame_coordinates(Pt_s, h_s)
    D_s, _ = box_extents(Pbar_s, tau=0.01)
    w_s = contact_weights(Pbar_s, 0.015, 0.003, 0.003)
    f = ca.Function("f", [Ps, ref], [c_s, h_s, D_s, w_s])
    c_n, h_n, D_n, w_n = (np.asarray(v).ravel() for v in f(P, 1.0))
    Pt, c = relative_positions(P, desc.mass)
    h = heading_angle(Pt, 1.0)
    Pbar = frame_coordinates(Pt, h)
    assert np.allclose(c_n, com(P, desc.mass)) and np.allclose(c_n, c)
    assert h_n[0] == pytest.approx(float(h))
    D_soft, _ = box_extents(Pbar, tau=0.01)
    assert np.allclose(D_n, D_soft)
    D_exact, _ = box_extents(Pbar)
    assert np.all(D_soft >= D_exact - 1e-12) and np.all(D_soft <= D_exact + 0.01 * np.log(12) * 1.01)
    assert np.allclose(w_n, contact_weights(Pbar, 0.015, 0.003, 0.003))
    # the smooth weights agree with the exact eq. (7) away from the threshold
    C = contact_signal(Pbar, 0.015)
    z = Pbar[2]
    far = np.abs(z - z.min() - 0.015) > 0.02
    assert np.array_equal(w_n[far] > 0.5, C[far])


@pytest.mark.parametrize("shape,clearance,uneven", [("box", 0.0, False), ("box", 0.01, False),
                                                     ("capsule", 0.0, False), ("box", 0.0, True),
                                                     ("capsule", 0.0, True)])
def test_link_low_points_match_mujoco_geoms(desc, shape, clearance, uneven):
    """The ROM's lowest surface point of each link (link geometry + FK orientations) is the lowest
    point of MuJoCo's generated link geom, for random tilted and bent states (also with unequal link
    spacings, where the geoms are off the link origins)."""
    import dataclasses

    import mujoco

    from cobra_cli.robot.rom import link_geom_offsets, link_half_sizes, link_low_points
    from cobra_cli.sim import mjcf

    if uneven:
        desc = dataclasses.replace(desc, spacing=np.linspace(0.12, 0.19, desc.n_joints))

    s = mjcf.load_mujoco_settings()
    s = dataclasses.replace(s, links=dataclasses.replace(s.links, shape=shape, box_clearance_m=clearance))
    model = mjcf.build_model(desc, s)
    data = mujoco.MjData(model)
    idx = mjcf.model_index(model, desc)
    kin = Kinematics(desc)
    rng = np.random.default_rng(5)
    for _ in range(10):
        X = straight_base_state(desc, rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), z=0.1)
        X[3:5] = rng.uniform(-0.4, 0.4, 2)
        X[6:] = rng.uniform(-1.0, 1.0, desc.n_joints)
        mjcf.set_base_state(model, data, desc, X, idx)
        mujoco.mj_kinematics(model, data)
        P, R = kin.fk_frames_batch(X[None])
        low = link_low_points(P, R, link_half_sizes(desc, shape, clearance), shape, link_geom_offsets(desc))[0]
        np.testing.assert_allclose(low, mjcf.link_low_points(model, data, idx), atol=1e-9)


def test_low_point_contact_sees_the_tilted_link(desc):
    """Two box links with their origins at the same height, one tilted in pitch: eq. 7 on origins
    calls both in contact, the low-point form only the tilted one, whose corner is lower."""
    from cobra_cli.robot.rom import contact_signal_low_points, link_half_sizes, link_low_points

    r = desc.radius
    h = link_half_sizes(desc, "box")[:2]
    P = np.array([[0.0, 0.2], [0.0, 0.0], [r, r]])  # (3, 2) origins
    a = 0.2
    Ry = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    R = np.stack([np.eye(3), Ry])  # (2, 3, 3)
    low = link_low_points(P, R, h, "box")
    assert low[0] == pytest.approx(0.0, abs=1e-12)
    assert low[1] == pytest.approx(r - h[1, 0] * np.sin(a) - r * np.cos(a), abs=1e-12) and low[1] < -0.01
    assert list(contact_signal(P[None], 0.015)[0]) == [True, True]
    assert list(contact_signal_low_points(low, 1e-4)) == [False, True]
