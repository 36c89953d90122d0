"""URDF of the robot, generated from the robot description (configs/cobra.yaml) like the MJCF.

The same rigid bodies as :mod:`cobra_cli.sim.mjcf` (shapes, masses, inertias from
:func:`~cobra_cli.sim.mjcf.link_body`), in URDF's convention that a joint turns its child link's frame
about that frame's origin: ``link1`` (the head, root of the tree) has its frame at its point mass;
link i+1 has its frame on joint ``J{i}``, midway between link origins i and i+1, so its point mass,
inertia and geometry sit ``spacing[i-1] / 2`` behind that frame along -x. The forward kinematics are
those of :mod:`cobra_cli.robot.kinematics` (paper eq. 1).

Joints carry the description's position limits, the servo velocity and torque limits, and the MuJoCo
model's joint damping. A ``ros2_control`` block declares, per joint, a position command interface
(with the joint's range) and position and velocity state interfaces, for a
joint_trajectory_controller. URDF has no capsule: a capsule link is a cylinder with a sphere at each end.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from cobra_cli.robot.description import RobotDescription
from cobra_cli.sim.mjcf import MujocoSettings, _f, link_body, link_names

DEFAULT_HARDWARE_PLUGIN = "mock_components/GenericSystem"


def _origin(parent: ET.Element, x: float, rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", {"xyz": _f(x, 0.0, 0.0), "rpy": _f(*rpy)})


def _shapes(lb, x0: float) -> list[tuple[float, tuple[float, float, float], str, dict[str, str]]]:
    """(origin x, rpy, geometry tag, attributes) of a link's shape with its point mass at x0."""
    if lb.shape == "box":
        hx, hy, hz = lb.half_size
        return [(x0 + lb.center_x, (0.0, 0.0, 0.0), "box", {"size": _f(2 * hx, 2 * hy, 2 * hz)})]
    length = lb.front - lb.back
    cyl = (x0 + lb.center_x, (0.0, math.pi / 2, 0.0), "cylinder", {"radius": _f(lb.radius), "length": _f(length)})
    ends = [(x0 + x, (0.0, 0.0, 0.0), "sphere", {"radius": _f(lb.radius)}) for x in (lb.front, lb.back)]
    return [cyl, *ends]


def urdf_tree(
    desc: RobotDescription,
    settings: MujocoSettings | None = None,
    hardware_plugin: str = DEFAULT_HARDWARE_PLUGIN,
) -> ET.ElementTree:
    """The URDF document (an ElementTree) of ``desc``; ``settings`` gives the link shape and damping."""
    s = settings or MujocoSettings()
    root = ET.Element("robot", {"name": desc.name})
    names = link_names(desc)
    for i in range(desc.n_links):
        lb = link_body(desc, s.links, i)
        x0 = 0.0 if i == 0 else -float(desc.spacing[i - 1]) / 2.0  # point mass in the link frame
        link = ET.SubElement(root, "link", {"name": names[i]})
        inertial = ET.SubElement(link, "inertial")
        _origin(inertial, x0)
        ET.SubElement(inertial, "mass", {"value": _f(lb.mass)})
        ixx, iyy, izz = lb.inertia
        ET.SubElement(inertial, "inertia", {"ixx": _f(ixx), "ixy": "0", "ixz": "0", "iyy": _f(iyy), "iyz": "0",
                                            "izz": _f(izz)})
        for tag in ("visual", "collision"):
            for k, (x, rpy, gtag, attrs) in enumerate(_shapes(lb, x0)):
                el = ET.SubElement(link, tag, {"name": f"{names[i]}_{tag}{k}"})
                _origin(el, x, rpy)
                ET.SubElement(ET.SubElement(el, "geometry"), gtag, attrs)
                if tag == "visual":
                    mat = ET.SubElement(el, "material", {"name": f"{names[i]}_colour"})
                    ET.SubElement(mat, "color", {"rgba": _f(*lb.rgba)})
    for j, jn in enumerate(desc.joint_names):
        # from the parent's frame (link1: its point mass; others: the previous joint) to joint j
        back = float(desc.spacing[j]) / 2.0 + (float(desc.spacing[j - 1]) / 2.0 if j > 0 else 0.0)
        joint = ET.SubElement(root, "joint", {"name": jn, "type": "revolute"})
        ET.SubElement(joint, "parent", {"link": names[j]})
        ET.SubElement(joint, "child", {"link": names[j + 1]})
        _origin(joint, -back)
        ET.SubElement(joint, "axis", {"xyz": "0 1 0" if desc.axes[j] == "pitch" else "0 0 1"})
        ET.SubElement(joint, "limit", {"lower": _f(desc.q_min[j]), "upper": _f(desc.q_max[j]),
                                       "effort": _f(desc.torque_limit[j]),
                                       "velocity": _f(desc.velocity_limit[j])})
        ET.SubElement(joint, "dynamics", {"damping": _f(s.actuator.damping), "friction": "0"})
    rc = ET.SubElement(root, "ros2_control", {"name": desc.name, "type": "system"})
    ET.SubElement(ET.SubElement(rc, "hardware"), "plugin").text = hardware_plugin
    for j, jn in enumerate(desc.joint_names):
        joint = ET.SubElement(rc, "joint", {"name": jn})
        cmd = ET.SubElement(joint, "command_interface", {"name": "position"})
        ET.SubElement(cmd, "param", {"name": "min"}).text = _f(desc.q_min[j])
        ET.SubElement(cmd, "param", {"name": "max"}).text = _f(desc.q_max[j])
        pos = ET.SubElement(joint, "state_interface", {"name": "position"})
        ET.SubElement(pos, "param", {"name": "initial_value"}).text = "0.0"
        ET.SubElement(joint, "state_interface", {"name": "velocity"})
    ET.indent(root)
    return ET.ElementTree(root)


def urdf_xml(
    desc: RobotDescription,
    settings: MujocoSettings | None = None,
    hardware_plugin: str = DEFAULT_HARDWARE_PLUGIN,
) -> str:
    """The URDF document as a string (with its XML declaration)."""
    root = urdf_tree(desc, settings, hardware_plugin).getroot()
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def check_urdf(xml: str, desc: RobotDescription):
    """Load ``xml`` with MuJoCo's URDF import (InvalidInput if it fails); returns the ``mujoco.MjModel``."""
    import mujoco

    from cobra_cli.errors import InvalidInput

    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise InvalidInput(f"URDF of {desc.source or desc.name}: {exc}") from None


__all__ = ["DEFAULT_HARDWARE_PLUGIN", "check_urdf", "urdf_tree", "urdf_xml"]
