"""The MJCF builder: chain = forward kinematics (eq. 1), limits, servos, walls, other robots."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from shapely.geometry import Point, Polygon, box

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.description import description_from_mapping, load_description
from cobra_cli.robot.kinematics import Kinematics
from cobra_cli.sim import mjcf
from cobra_cli.world.mapfile import load_world_settings
from cobra_cli.world.model import Obstacle, World


def _other_robot():
    """8 links, uneven spacing and masses, pattern yaw-yaw-pitch (not COBRA's alternation)."""
    return description_from_mapping(
        {
            "name": "eight",
            "links": {"count": 8, "spacing_m": [0.10, 0.12, 0.14, 0.12, 0.10, 0.12, 0.11],
                      "mass_kg": [0.8, 0.4, 0.35, 0.4, 0.3, 0.4, 0.3, 0.25], "radius_m": 0.03},
            "joints": {"axes": ["yaw", "yaw", "pitch", "yaw", "yaw", "pitch", "yaw"],
                       "lower_rad": -1.2, "upper_rad": [1.0, 1.1, 1.2, 1.0, 1.1, 1.2, 1.3]},
            "servo": {"torque_limit_nm": 4.0},
        },
        "<eight>",
    )


@pytest.mark.parametrize("which", ["cobra", "eight"])
def test_chain_matches_forward_kinematics(which):
    desc = load_description() if which == "cobra" else _other_robot()
    model = mjcf.build_model(desc)
    data = mujoco.MjData(model)
    idx = mjcf.model_index(model, desc)
    kin = Kinematics(desc)
    rng = np.random.default_rng(3)
    for _ in range(10):
        X = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3),
                            rng.uniform(desc.q_min, desc.q_max)])
        mjcf.set_base_state(model, data, desc, X, idx)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[idx.body].T, kin.fk(X), atol=1e-12)
        np.testing.assert_allclose(mjcf.base_state(data, idx), X, atol=1e-12)


def test_limits_servos_and_masses_come_from_the_description():
    desc = _other_robot()
    model = mjcf.build_model(desc)
    idx = mjcf.model_index(model, desc)
    assert model.nu == desc.n_joints and model.nq == 7 + desc.n_joints
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in desc.joint_names]
    np.testing.assert_allclose(model.jnt_range[jids, 0], desc.q_min)
    np.testing.assert_allclose(model.jnt_range[jids, 1], desc.q_max)
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], desc.torque_limit)
    np.testing.assert_allclose(model.actuator_forcerange[:, 0], -desc.torque_limit)
    np.testing.assert_allclose(model.body_mass[idx.body], desc.mass)
    np.testing.assert_allclose(model.body_ipos[idx.body], 0.0)  # point masses at the link origins
    axes = model.jnt_axis[jids]
    for a, ax in zip(axes, desc.axes, strict=True):
        np.testing.assert_allclose(a, [0, 1, 0] if ax == "pitch" else [0, 0, 1])


@pytest.mark.parametrize("shape", ["box", "capsule"])
def test_link_geoms_span_one_link_and_rest_on_the_ground(shape):
    desc = _other_robot()
    s0 = mjcf.load_mujoco_settings()
    s = dataclasses.replace(s0, links=dataclasses.replace(s0.links, shape=shape, box_clearance_m=0.004))
    model = mjcf.build_model(desc, s)
    idx = mjcf.model_index(model, desc)
    span = 0.5 * (desc.spacing[1] + desc.spacing[2])  # link 3: joint 2 to joint 3
    if shape == "box":
        assert np.all(model.geom_type[idx.geom] == mujoco.mjtGeom.mjGEOM_BOX)
        # 2r wide, 2r high, one link long less the joint clearance
        np.testing.assert_allclose(model.geom_size[idx.geom, 1:], desc.radius)
        np.testing.assert_allclose(2 * model.geom_size[idx.geom[2], 0], span - 0.004)
    else:
        assert np.all(model.geom_type[idx.geom] == mujoco.mjtGeom.mjGEOM_CAPSULE)
        np.testing.assert_allclose(model.geom_size[idx.geom, 0], desc.radius)
        np.testing.assert_allclose(2 * model.geom_size[idx.geom[2], 1], span)  # joint to joint
    # the straight body at origin height r touches the ground (z = 0) without penetrating it
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lowest = data.geom_xpos[idx.geom, 2] - desc.radius
    np.testing.assert_allclose(lowest, 0.0, atol=1e-9)
    bad = dataclasses.replace(s0, links=dataclasses.replace(s0.links, box_clearance_m=1.0))
    with pytest.raises(InvalidInput, match="box_clearance_m"):
        mjcf.build_model(desc, bad)


def test_settings_are_applied_and_checked(tmp_path):
    s = mjcf.load_mujoco_settings()
    model = mjcf.build_model(load_description(), s)
    assert model.opt.timestep == pytest.approx(s.physics.timestep_s)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    np.testing.assert_allclose(model.geom_friction[1:, 0], s.contact.friction)
    np.testing.assert_allclose(model.geom_solref[1:], [s.contact.solref] * (model.ngeom - 1))
    bad = tmp_path / "bad.yaml"
    bad.write_text("physics: {timestep_s: 0.004}\n")
    with pytest.raises(InvalidInput, match="solref"):
        mjcf.load_mujoco_settings(bad)
    bad.write_text("physics: {timestep_s: 0.0015}\ncontact: {solref: [0.005, 1.0]}\n")
    with pytest.raises(InvalidInput, match="whole number"):
        mjcf.load_mujoco_settings(bad)


def _ray_height(model, data, x, y):
    """Height of the first surface hit by a ray cast down at (x, y) from 2 m (all geom groups)."""
    gid = np.zeros(1, np.int32)
    d = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
    return 2.0 - d, int(gid[0])


def _synthetic_world():
    from shapely import affinity

    L = Polygon([(2, 0), (3, 0), (3, 0.3), (2.3, 0.3), (2.3, 1.0), (2, 1.0)])  # non-convex
    tri = Polygon([(-2, -2), (-1, -2), (-1.5, -1.2)])
    rect = affinity.translate(affinity.rotate(box(-0.2, -0.1, 0.2, 0.1), 30, origin="centroid"), 0.0, 2.0)
    return World(
        name="t", file="t", bounds=(-4, -4, 4, 4), start=(0, 0, 0), goal=(1, 1), goal_tolerance=0.1,
        obstacles=(
            Obstacle("circle", {"center": [-2, 2], "radius": 0.3}, Point(-2, 2).buffer(0.3, 64)),
            Obstacle("box", {}, rect),
            Obstacle("polygon", {}, tri),
            Obstacle("polygon", {}, L),
        ),
    )


@pytest.mark.parametrize("which", ["synthetic", "maps/scattered.yaml"])
def test_obstacles_become_walls(which):
    """A ray cast down inside any obstacle hits a wall top at the wall height; outside, the ground."""
    if which == "synthetic":
        world = _synthetic_world()
    else:
        from cobra_cli.world.mapfile import load_map

        world = load_map(which, settings=load_world_settings())
    s = mjcf.load_mujoco_settings()
    desc = load_description()
    model = mjcf.build_model(desc, s, world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    idx = mjcf.model_index(model, desc)
    assert len(idx.obstacles) >= len(world.obstacles)
    robot = box(-1.9, -0.05, 0.15, 0.05)  # the robot lies there (head at the origin, heading +x)
    rng = np.random.default_rng(0)
    h = s.walls.height_m
    union = world.obstacle_union
    inner, outer = union.buffer(-0.01), union.buffer(0.01)
    x0, y0, x1, y1 = world.bounds
    n_in = 0
    for _ in range(600):
        p = Point(rng.uniform(x0, x1), rng.uniform(y0, y1))
        if robot.contains(p):
            continue
        if inner.contains(p):
            z, g = _ray_height(model, data, p.x, p.y)
            assert z == pytest.approx(h, abs=1e-6) and g in idx.obstacles, (p.x, p.y)
            n_in += 1
        elif not outer.contains(p):
            z, g = _ray_height(model, data, p.x, p.y)
            assert g == idx.ground and z == pytest.approx(0.0, abs=1e-9), (p.x, p.y)
    assert n_in >= 5


def test_mjcf_command_writes_a_loadable_model(tmp_path):
    from typer.testing import CliRunner

    from cobra_cli.cli import app

    out = tmp_path / "cobra.xml"
    res = CliRunner().invoke(app, ["mjcf", "-o", str(out), "--map", "maps/narrow_corridor.yaml"])
    assert res.exit_code == 0, res.output
    model = mujoco.MjModel.from_xml_path(str(out))
    desc = load_description()
    assert model.nu == desc.n_joints
    assert model.ngeom > desc.n_links + 1  # walls present
    assert "wrote" in res.output


@pytest.mark.slow
def test_other_robot_simulates():
    """The same builder and engine serve an 8-link robot with another axis pattern."""
    from cobra_cli.robot.cpg import CPG, CPGParams, CPGSchedule, run_schedule
    from cobra_cli.sim.mujoco_engine import simulate_run

    desc = _other_robot()
    n = desc.n_joints
    params = CPGParams(np.full(n, 0.4), np.full(n, 2 * np.pi * 0.5), np.full(n - 1, 0.8))
    joints, _ = run_schedule(CPG(n), CPGSchedule.constant(params), 1.5)
    s = mjcf.load_mujoco_settings()
    s = dataclasses.replace(s, control=dataclasses.replace(s.control, settle_s=0.05))
    run = simulate_run(desc, joints, (0.5, -0.2, 0.3), settings=s)
    T = len(run.t)
    assert len(run.t) == len(joints.t)
    assert run.P_links.shape == (T, 3, desc.n_links) and run.grf.shape == (T, desc.n_links)
    # starts at the requested CoM, resting on the ground
    np.testing.assert_allclose(run.com[0, :2], [0.5, -0.2], atol=0.01)
    assert np.all(np.abs(run.P_links[0, 2] - desc.radius) < 0.005)
    # the servos follow the reference (within the lag of kp = 30)
    assert np.sqrt(np.mean((run.X_b[:, 6:] - run.q_cmd) ** 2)) < 0.15
    # the ground carries the weight on average
    assert run.grf.sum(axis=1).mean() == pytest.approx(desc.total_mass * 9.81, rel=0.1)
    kin = Kinematics(desc)
    np.testing.assert_allclose(kin.fk_batch(run.X_b), run.P_links, atol=1e-9)
