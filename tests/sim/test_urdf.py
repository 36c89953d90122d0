"""The URDF generator, read by two parsers not written here (MuJoCo's URDF import and yourdfpy): the
same joint tree, limits, masses, inertias, link lengths and kinematics as the generated MJCF and the
forward kinematics of eq. (1); the ros2_control block; the `cobra urdf` command."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import yourdfpy
from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.robot.description import description_from_mapping, load_description
from cobra_cli.robot.kinematics import Kinematics
from cobra_cli.sim import mjcf
from cobra_cli.sim.urdf import urdf_xml


def _five_links():
    """5 links, uneven spacing and masses, yaw-pitch-pitch-yaw, per-joint limits."""
    return description_from_mapping(
        {
            "name": "five",
            "links": {"count": 5, "spacing_m": [0.11, 0.13, 0.09, 0.12], "mass_kg": [0.9, 0.3, 0.45, 0.35, 0.2],
                      "radius_m": 0.028},
            "joints": {"axes": ["yaw", "pitch", "pitch", "yaw"], "lower_rad": [-1.0, -0.8, -1.3, -0.5],
                       "upper_rad": [0.9, 1.1, 1.2, 1.4]},
            "servo": {"torque_limit_nm": [3.0, 4.0, 5.0, 6.0], "velocity_limit_rad_s": [2.0, 2.5, 3.0, 3.5]},
        },
        "<five>",
    )


DESCS = {"cobra": load_description(), "five": _five_links()}
SHAPES = ("box", "capsule")


def _settings(shape: str) -> mjcf.MujocoSettings:
    return mjcf.MujocoSettings(links=mjcf.LinkGeometrySettings(shape=shape))


def _mujoco_from_urdf(xml: str):
    spec = mujoco.MjSpec.from_string(xml)
    spec.compiler.fusestatic = False  # keep the root link a body of its own (it is fixed to the world)
    return spec.compile()


def _ids(model, kind, names):
    return [mujoco.mj_name2id(model, kind, n) for n in names]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("which", list(DESCS))
def test_mujoco_urdf_import_matches_the_mjcf(which, shape):
    desc = DESCS[which]
    s = _settings(shape)
    um = _mujoco_from_urdf(urdf_xml(desc, s))
    mm = mjcf.build_model(desc, s)
    links = mjcf.link_names(desc)
    ub, mb = _ids(um, mujoco.mjtObj.mjOBJ_BODY, links), _ids(mm, mujoco.mjtObj.mjOBJ_BODY, links)
    uj, mj = _ids(um, mujoco.mjtObj.mjOBJ_JOINT, desc.joint_names), _ids(mm, mujoco.mjtObj.mjOBJ_JOINT, desc.joint_names)
    assert min(ub) >= 0 and min(uj) >= 0 and um.njnt == desc.n_joints
    # the joint tree: joint Ji moves link i+1, whose parent is link i
    assert [um.jnt_bodyid[j] for j in uj] == ub[1:]
    assert [int(um.body_parentid[b]) for b in ub[1:]] == ub[:-1]
    np.testing.assert_allclose(um.jnt_range[uj], mm.jnt_range[mj])
    np.testing.assert_allclose(um.dof_damping[um.jnt_dofadr[uj]], mm.dof_damping[mm.jnt_dofadr[mj]])
    np.testing.assert_allclose(um.body_mass[ub].sum(), mm.body_mass[mb].sum(), rtol=1e-12)
    np.testing.assert_allclose(um.body_mass[ub], desc.mass, rtol=1e-12)
    # the same kinematics for random joint angles: point masses, joint anchors and axes, link geometry
    ud, md = mujoco.MjData(um), mujoco.MjData(mm)
    idx = mjcf.model_index(mm, desc)
    rng = np.random.default_rng(5)
    for trial in range(6):
        q = np.zeros(desc.n_joints) if trial == 0 else rng.uniform(desc.q_min, desc.q_max)
        ud.qpos[um.jnt_qposadr[uj]] = q
        mjcf.set_base_state(mm, md, desc, np.concatenate([np.zeros(6), q]), idx)
        mujoco.mj_kinematics(um, ud)
        mujoco.mj_kinematics(mm, md)
        np.testing.assert_allclose(ud.xipos[ub], md.xipos[mb], atol=1e-9)
        # inertia tensors in the world frame (the URDF import stores them in principal axes of its choice)
        for u, m in zip(ub, mb, strict=True):
            Ru, Rm = ud.ximat[u].reshape(3, 3), md.ximat[m].reshape(3, 3)
            np.testing.assert_allclose(Ru @ np.diag(um.body_inertia[u]) @ Ru.T,
                                       Rm @ np.diag(mm.body_inertia[m]) @ Rm.T, atol=1e-12)
        np.testing.assert_allclose(ud.xanchor[uj], md.xanchor[mj], atol=1e-9)
        np.testing.assert_allclose(ud.xaxis[uj], md.xaxis[mj], atol=1e-9)
        if shape == "box":  # one box per link, same size and place
            ug = [int(um.body_geomadr[b]) for b in ub]
            np.testing.assert_allclose(um.geom_size[ug], mm.geom_size[idx.geom], atol=1e-9)
            np.testing.assert_allclose(ud.geom_xpos[ug], md.geom_xpos[idx.geom], atol=1e-9)
        if trial == 0:  # straight body: link lengths between joints and between point masses
            anchors = ud.xanchor[uj]
            np.testing.assert_allclose(np.linalg.norm(np.diff(ud.xipos[ub], axis=0), axis=1), desc.spacing, atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(np.diff(anchors, axis=0), axis=1),
                                       (desc.spacing[:-1] + desc.spacing[1:]) / 2, atol=1e-12)


def test_capsule_links_are_a_cylinder_and_two_spheres_of_the_capsule_size():
    desc = DESCS["cobra"]
    um = _mujoco_from_urdf(urdf_xml(desc, _settings("capsule")))
    mm = mjcf.build_model(desc, _settings("capsule"))
    idx = mjcf.model_index(mm, desc)
    for i, b in enumerate(_ids(um, mujoco.mjtObj.mjOBJ_BODY, mjcf.link_names(desc))):
        g = range(um.body_geomadr[b], um.body_geomadr[b] + um.body_geomnum[b])
        types = sorted(int(um.geom_type[k]) for k in g)
        sph, cyl_t = int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)
        assert types == sorted([cyl_t, sph, sph])
        cyl = next(k for k in g if um.geom_type[k] == cyl_t)
        np.testing.assert_allclose(um.geom_size[cyl, :2], mm.geom_size[idx.geom[i], :2], atol=1e-9)


def _yourdf(desc, shape="box"):
    return yourdfpy.URDF.load(io.StringIO(urdf_xml(desc, _settings(shape))), build_scene_graph=True,
                              load_meshes=False)


@pytest.mark.parametrize("which", list(DESCS))
def test_yourdfpy_reads_tree_limits_masses_and_kinematics(which):
    desc = DESCS[which]
    r = _yourdf(desc)
    links = mjcf.link_names(desc)
    assert r.actuated_joint_names == desc.joint_names
    assert r.base_link == links[0]
    for j, name in enumerate(desc.joint_names):
        jt = r.joint_map[name]
        assert (jt.type, jt.parent, jt.child) == ("revolute", links[j], links[j + 1])
        lim = jt.limit
        assert (lim.lower, lim.upper, lim.velocity, lim.effort) == pytest.approx(
            (desc.q_min[j], desc.q_max[j], desc.velocity_limit[j], desc.torque_limit[j]), rel=1e-8)
    masses = [r.link_map[n].inertial.mass for n in links]
    np.testing.assert_allclose(masses, desc.mass, rtol=1e-8)
    assert sum(masses) == pytest.approx(desc.total_mass, rel=1e-8)
    for i, n in enumerate(links):
        lb = mjcf.link_body(desc, mjcf.LinkGeometrySettings(), i)
        np.testing.assert_allclose(np.diag(r.link_map[n].inertial.inertia), lb.inertia, rtol=1e-8)
    # forward kinematics of the parsed model = eq. (1) of the kinematics module (independent code)
    kin = Kinematics(desc)
    rng = np.random.default_rng(11)
    for trial in range(5):
        q = np.zeros(desc.n_joints) if trial == 0 else rng.uniform(desc.q_min, desc.q_max)
        r.update_cfg(q)
        pts = np.array([(r.get_transform(n, links[0]) @ r.link_map[n].inertial.origin)[:3, 3] for n in links])
        np.testing.assert_allclose(pts.T, kin.fk(np.concatenate([np.zeros(6), q])), atol=1e-9)
        if trial == 0:
            np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), desc.spacing, atol=1e-9)


def test_ros2_control_block_declares_the_interfaces():
    desc = DESCS["five"]
    root = ET.fromstring(urdf_xml(desc, hardware_plugin="my_pkg/MyHardware"))
    (rc,) = root.findall("ros2_control")
    assert rc.get("type") == "system" and rc.findtext("hardware/plugin") == "my_pkg/MyHardware"
    joints = rc.findall("joint")
    assert [j.get("name") for j in joints] == desc.joint_names
    for j, el in enumerate(joints):
        assert [c.get("name") for c in el.findall("command_interface")] == ["position"]
        assert [c.get("name") for c in el.findall("state_interface")] == ["position", "velocity"]
        params = {p.get("name"): float(p.text) for p in el.findall("command_interface/param")}
        assert params == pytest.approx({"min": desc.q_min[j], "max": desc.q_max[j]})


def test_cli_writes_the_urdf_and_refuses_an_unwritable_path(tmp_path):
    out = tmp_path / "cobra.urdf"
    res = CliRunner().invoke(app, ["urdf", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_text() == urdf_xml(load_description(), mjcf.load_mujoco_settings())
    assert "12 links, 11 revolute joints" in res.stdout
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    res = CliRunner().invoke(app, ["urdf", "-o", str(blocker / "c.urdf")])
    assert res.exit_code != 0 and "cannot write" in str(res.exception)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "cobra.urdf"]
