"""Eq. (9) motion model: the generic core, the ground rule, the plant and the predictions."""

import casadi as ca
import numpy as np
import pytest

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.robot.kinematics import straight_base_state
from cobra_cli.robot.motion import MotionModel, planar_twist, planar_twist_about
from cobra_cli.robot.rom import load_rom_settings


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def model(desc):
    return MotionModel(desc, load_rom_settings())


@pytest.fixture(scope="module")
def gaits(desc):
    return load_gaits(desc=desc)


def test_twist_recovers_rigid_motion_numpy_and_casadi():
    rng = np.random.default_rng(0)
    P = rng.uniform(-1, 1, (3, 12))
    v, wz = np.array([0.3, -0.2]), 0.7
    # link velocities of a rigid planar motion about the head, as q' would have to cancel
    rel = P[:2] - P[:2, :1]
    Vrig = np.vstack([v[0] - wz * rel[1], v[1] + wz * rel[0], np.zeros(12)])
    w = (rng.uniform(size=12) > 0.4).astype(float)
    tw = planar_twist(P, -Vrig, w, 0.0, 0.0)
    assert np.allclose(tw, [v[0], v[1], wz], atol=1e-9)
    Ps, Vs, ws = ca.SX.sym("P", 3, 12), ca.SX.sym("V", 3, 12), ca.SX.sym("w", 1, 12)
    f = ca.Function("f", [Ps, Vs, ws], [planar_twist(Ps, Vs, ws, 0.0, 0.0)])
    assert np.allclose(np.asarray(f(P, -Vrig, w)).ravel(), tw)


def test_twist_zero_and_one_contact_no_nan():
    rng = np.random.default_rng(1)
    P, V = rng.normal(size=(3, 12)), rng.normal(size=(3, 12))
    tw0 = planar_twist(P, V, np.zeros(12))
    assert np.all(np.isfinite(tw0)) and np.allclose(tw0, 0.0)  # hold
    w1 = np.zeros(12)
    w1[4] = 1.0
    v, wz, _ = planar_twist_about(P, V, w1)
    assert np.all(np.isfinite(v)) and abs(wz) < 1e-6  # no spurious spin
    assert np.allclose(v, -V[:2, 4], atol=1e-5)  # the contact link stays put


def test_ground_rule_rests_body_on_lowest_links(model, desc):
    rng = np.random.default_rng(2)
    q = rng.uniform(-0.5, 0.5, (40, desc.n_joints))
    L = model.level(q)
    z = L.G[:, 2, :]
    assert np.allclose(z.min(1), desc.radius)  # lowest link centre one radius above the ground
    # no link below the ground (beyond the tolerance), at least one contact, rotation proper
    assert np.all(z >= desc.radius - load_rom_settings().support_tolerance_m - 1e-9)
    assert np.all(L.C.sum(1) >= 1)
    assert np.allclose(np.linalg.det(L.R), 1.0)
    # the CoM lies over the support: its ground projection is within the margin of the contacts' hull
    from shapely.geometry import MultiPoint, Point

    m = desc.mass / desc.total_mass
    for k in range(40):
        on = z[k] - desc.radius <= load_rom_settings().support_tolerance_m + 1e-9
        hull = MultiPoint([tuple(p) for p in L.G[k, :2, on].reshape(-1, 2)]).convex_hull
        c = L.G[k, :2] @ m
        assert hull.distance(Point(c)) <= load_rom_settings().support_margin_m + 1e-6


def test_pitch_wave_tilts_onto_front_and_back(model, desc):
    q = np.zeros(desc.n_joints)
    q[desc.pitch_joints] = 0.6 * np.sin(1.0 * np.arange(len(desc.pitch_joints)) + 0.3)
    L = model.level(q[None])
    s = L.G[0, 0]  # along the body (head at 0, body toward -x)
    c = L.G[0, 0] @ (desc.mass / desc.total_mass)
    on = L.C[0]
    assert 0 < on.sum() < desc.n_links
    assert np.any(s[on] > c) and np.any(s[on] < c)  # contacts on both sides of the CoM


def test_step_matches_vectorised_run(model, desc, gaits):
    p = gaits["sidewind-left"].params
    x = model.cpg.initial_state(p, settled=True)
    u = p.as_vector()
    X_b = straight_base_state(desc, (0.0, 0.0), 0.3)
    X_b[6:] = x[desc.n_joints : 2 * desc.n_joints] * np.sin(x[: desc.n_joints])
    pred = model.predict(X_b, x, u, 20)
    Xs = [X_b]
    xc = x
    for _ in range(20):
        Xn, xc = model.step(Xs[-1], xc, u)
        Xs.append(Xn)
    P_steps = model.kin.fk_batch(np.array(Xs))
    # sample 0 is the given (unlevelled) state; from then on both are the levelled plant states
    assert np.allclose(P_steps[1:], pred.P[1:], atol=1e-6)
    assert np.all(np.isfinite(pred.com))
    assert pred.com.shape == (21, 3)


def test_predict_from_external_state(model, desc):
    """An X_b with arbitrary tilt and height (as a simulator gives it) is accepted: the prediction
    starts with the CoM where that state has it (ground plane), and the joints are q."""
    X_b = straight_base_state(desc, (1.0, 2.0), -0.8, z=0.05)
    X_b[3:5] = [0.05, -0.03]
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(scale=0.01, size=(30, desc.n_joints)), axis=0)
    X_b[6:] = q[0]
    run = model.predict_from_joints(X_b, q, 0.005)
    P0 = model.kin.fk(X_b)
    c0 = P0[:2] @ (desc.mass / desc.total_mass)
    assert np.allclose(run.com[0, :2], c0, atol=0.02)
    assert np.allclose(run.X_b[:, 6:], q)


def test_mirror_gaits_are_mirrored(model, gaits):
    a = model.run_params(gaits["sidewind-left"].params, 4.0)
    b = model.run_params(gaits["sidewind-right"].params, 4.0)
    assert np.allclose(a.com[:, 0], b.com[:, 0], atol=1e-6)
    assert np.allclose(a.com[:, 1], -b.com[:, 1], atol=1e-6)
    tl = model.run_params(gaits["turn-left"].params, 4.0).rom.heading
    tr = model.run_params(gaits["turn-right"].params, 4.0).rom.heading
    assert np.allclose(tl - tl[0], -(tr - tr[0]), atol=1e-6)


def test_rolling_contact_makes_arc_rolling_move(desc, gaits):
    """Arc rolling: the links turn about their own axes, so the no-slip point is the capsule's lowest
    point. With it the roll preset moves sideways (MuJoCo, same joints: 1.13 m in 10 s); a link-centre
    model predicts almost nothing (NOTES)."""
    import dataclasses

    from cobra_cli.sim.engines import joints_for_gait

    j = joints_for_gait(desc, "roll", 10.0, load_cpg_settings(), load_gaits(desc=desc))
    out = {}
    for rolling in (True, False):
        m = MotionModel(desc, dataclasses.replace(load_rom_settings(), contact_point="roll" if rolling else "origin"))
        r = m.run_joints(j.q, 0.005, m.pose_from_com(j.q[0], (0, 0), 0.0), heading0=0.0)
        out[rolling] = r.com[-1, :2] - r.com[0, :2]
    d = out[True]
    assert np.hypot(*d) >= 0.5 and abs(d[1]) > 2 * abs(d[0])  # sideways
    assert np.hypot(*out[False]) < 0.1


def test_upside_down_start_is_accepted(model, desc):
    """A base state rolled over by pi (head upside down) rests the same body on the ground: the
    prediction starts from the given orientation's up direction."""
    X_b = straight_base_state(desc, (0.0, 0.0), 0.0)
    q = np.zeros((5, desc.n_joints))
    q[:, desc.yaw_joints] = 0.3
    X_b[6:] = q[0]
    X_up = X_b.copy()
    X_dn = X_b.copy()
    X_dn[3] = np.pi
    a = model.predict_from_joints(X_up, q, 0.005)
    b = model.predict_from_joints(X_dn, q, 0.005)
    # the yaw bend appears mirrored when seen upside down: same box, both flat on the ground
    assert np.allclose(a.rom.Delta, b.rom.Delta, atol=1e-9)
    assert np.allclose(b.P[:, 2], desc.radius)


def test_run_in_pieces_equals_one_run(model, desc):
    from cobra_cli.sim.engines import joints_for_gait

    j = joints_for_gait(desc, "roll", 3.0, load_cpg_settings(), load_gaits(desc=desc))
    pose0 = model.pose_from_com(j.q[0], (0, 0), 0.0)
    whole = model.run_joints(j.q, 0.005, pose0, heading0=0.0)
    a = model.run_joints(j.q[:301], 0.005, pose0, heading0=0.0)
    b = model.run_joints(j.q[300:], 0.005, a.pose[-1], heading0=a.rom.heading[-1], up0=a.up[-1])
    assert np.allclose(np.vstack([a.com, b.com[1:]]), whole.com, atol=1e-9)
    # chunked evaluation inside one run gives the same result too
    chunked = model.run_joints(j.q, 0.005, pose0, heading0=0.0, chunk=97)
    assert np.allclose(chunked.com, whole.com, atol=1e-9)


@pytest.fixture(scope="module")
def box_model(desc):
    import dataclasses

    return MotionModel(desc, dataclasses.replace(load_rom_settings(), ground_points="box", contact_point="box"))


def test_box_ground_points_rest_lowest_corner_on_ground(box_model, model, desc):
    """ground_points box: the body rests on its links' lowest box corners (lowest corner at z = 0,
    none below the tolerance) with the CoM over the support (corners within twice the tolerance: the
    accepted facet may have corners up to the tolerance below it). The lowest corners change with the
    tilt, so the support is a fixed point of a few searches: measured on 400 random shapes, 1 %
    (bodies rolled 40-100 deg onto a side) end with the support a few mm off; here at most 3 %. A flat
    straight body is placed as with round links (origins at the radius)."""
    from shapely.geometry import MultiPoint, Point

    rng = np.random.default_rng(4)
    q = rng.uniform(-0.5, 0.5, (200, desc.n_joints))
    L = box_model.level(q)
    K = box_model._box_corners(L).reshape(len(q), 3, desc.n_links, 8)
    zc = K[:, 2].min(-1)  # (T, N) lowest corner of each link
    tol = load_rom_settings().support_tolerance_m
    assert np.allclose(zc.min(1), 0.0, atol=1e-12)
    assert np.all(zc >= -tol - 1e-9)
    assert np.allclose(np.linalg.det(L.R), 1.0)
    m = desc.mass / desc.total_mass
    off = 0
    for k in range(len(q)):
        on = zc[k] <= 2 * tol + 1e-9
        low_xy = [tuple(K[k, :2, i, np.argmin(K[k, 2, i])]) for i in np.flatnonzero(on)]
        hull = MultiPoint(low_xy).convex_hull
        off += hull.distance(Point(L.G[k, :2] @ m)) > load_rom_settings().support_margin_m + 1e-6
    assert off <= 0.03 * len(q)
    straight = np.zeros((1, desc.n_joints))
    assert np.allclose(box_model.level(straight).G, model.level(straight).G, atol=1e-12)


def test_box_contact_point_model(box_model, desc, gaits):
    """contact_point box: a shape held still does not move; sidewinding moves in the same direction as
    with the default contact point (MuJoCo box links: 2.2 m in 10 s)."""
    q = np.repeat(np.random.default_rng(6).uniform(-0.4, 0.4, (1, desc.n_joints)), 20, axis=0)
    X_b = straight_base_state(desc, (0.5, -0.2), 0.4)
    X_b[6:] = q[0]
    still = box_model.predict_from_joints(X_b, q, 0.005)
    assert np.allclose(still.com, still.com[0], atol=1e-12)
    a = box_model.run_params(gaits["sidewind-left"].params, 10.0).com
    b = MotionModel(desc, load_rom_settings()).run_params(gaits["sidewind-left"].params, 10.0).com
    da, db = a[-1, :2] - a[0, :2], b[-1, :2] - b[0, :2]
    assert 1.0 <= np.hypot(*da) <= 4.0
    assert da @ db > np.cos(np.radians(45)) * np.hypot(*da) * np.hypot(*db)


def test_predict_with_given_contacts(model, desc):
    """predict_from_joints(contacts=...) uses the given contact links: none -> the body holds still;
    the model's own contacts reproduce the default prediction; a wrong shape is refused."""
    from cobra_cli.sim.engines import joints_for_gait

    q = joints_for_gait(desc, "sidewind-left", 1.0, load_cpg_settings(), load_gaits(desc=desc)).q[50:80]
    X_b = straight_base_state(desc, (0.0, 0.0), 0.0)
    X_b[6:] = q[0]
    ref = model.predict_from_joints(X_b, q, 0.005)
    assert np.hypot(*(ref.com[-1, :2] - ref.com[0, :2])) > 1e-3
    same = model.predict_from_joints(X_b, q, 0.005, contacts=ref.contacts)
    assert np.allclose(same.com, ref.com, atol=1e-12)
    none = model.predict_from_joints(X_b, q, 0.005, contacts=np.zeros_like(ref.contacts))
    assert np.allclose(none.pose[:, :2], none.pose[0, :2], atol=1e-9)
    with pytest.raises(ValueError):
        model.predict_from_joints(X_b, q, 0.005, contacts=ref.contacts[:-1])
