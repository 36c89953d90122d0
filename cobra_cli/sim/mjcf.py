"""MJCF model generated from the robot description (configs/cobra.yaml) and, optionally, a map.

The kinematic tree reproduces the forward kinematics of :mod:`cobra_cli.robot.kinematics` (paper
eq. 1) exactly: body ``link1`` (the head, the paper's base frame) carries a free joint; link i+1 is a
child of link i placed ``spacing[i]`` behind it along -x, with hinge ``J{i+1}`` at the midpoint about
the link's y axis (pitch) or z axis (yaw). Each link is a point mass at its origin (explicit inertial,
as the ROM assumes) with a collision geom spanning one link (joint to joint), chosen by ``links.shape``:
a flat-bottomed box 2r wide and 2r high (default; its origin rests at height r) or a capsule of the
description's radius r (:func:`link_body`, which the URDF of :mod:`cobra_cli.sim.urdf` uses too).
Joints carry the description's limits; position servos apply at most the servo torque limit.

Map obstacles become static walls of ``walls.height_m``: boxes, cylinders for circles and convex
prisms (meshes) for polygons (non-convex polygons are split into triangles), all in geom group 1
named ``obstacle*`` so that robot-obstacle contacts can be counted.

The XML is built with :mod:`xml.etree` (no hand-kept model file); :func:`build_model` compiles it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.description import RobotDescription


@dataclass(frozen=True)
class PhysicsSettings:
    timestep_s: float = 0.001
    integrator: str = "implicitfast"
    solver: str = "Newton"
    cone: str = "pyramidal"
    iterations: int = 50
    noslip_iterations: int = 0
    impratio: float = 1.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class ContactSettings:
    condim: int = 3
    friction: float = 0.6
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    margin_m: float = 0.0
    self_collision: bool = True


@dataclass(frozen=True)
class LinkGeometrySettings:
    shape: str = "box"
    box_clearance_m: float = 0.0


@dataclass(frozen=True)
class ActuatorSettings:
    kp: float = 49.0
    kv: float = 3.4
    armature: float = 0.01
    damping: float = 0.05


@dataclass(frozen=True)
class WallSettings:
    height_m: float = 0.3
    friction: float = 0.3


@dataclass(frozen=True)
class ControlSettings:
    rate_hz: float = 200.0
    log_rate_hz: float = 200.0
    settle_s: float = 0.2


@dataclass(frozen=True)
class GroundContactSettings:
    force_on_n: float = 0.5
    force_off_n: float = 0.2
    min_off_s: float = 0.015


@dataclass(frozen=True)
class VideoSettings:
    width: int = 480
    height: int = 360
    fps: int = 20


@dataclass(frozen=True)
class ValidationSettings:
    gait: str = "sidewind-left"
    duration_s: float = 10.0
    horizon_s: float = 0.1
    reset_period_s: float = 0.1
    joints_source: str = "commanded"
    open_loop_joints: str = "commanded"
    contact_links: tuple[int, ...] = (3, 8)


@dataclass(frozen=True)
class MujocoSettings:
    """All MuJoCo tunables (configs/mujoco.yaml)."""

    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    contact: ContactSettings = field(default_factory=ContactSettings)
    links: LinkGeometrySettings = field(default_factory=LinkGeometrySettings)
    actuator: ActuatorSettings = field(default_factory=ActuatorSettings)
    walls: WallSettings = field(default_factory=WallSettings)
    control: ControlSettings = field(default_factory=ControlSettings)
    ground_contact: GroundContactSettings = field(default_factory=GroundContactSettings)
    video: VideoSettings = field(default_factory=VideoSettings)
    validation: ValidationSettings = field(default_factory=ValidationSettings)


def load_mujoco_settings(path: str | Path | None = None) -> MujocoSettings:
    s = load_settings(MujocoSettings, "mujoco", path)
    where = str(path) if path is not None else "configs/mujoco.yaml"
    if s.physics.timestep_s <= 0:
        raise InvalidInput(f"{where}: physics.timestep_s: must be > 0")
    if s.physics.integrator not in ("Euler", "RK4", "implicit", "implicitfast"):
        raise InvalidInput(f"{where}: physics.integrator: must be Euler, RK4, implicit or implicitfast")
    if s.physics.solver not in ("PGS", "CG", "Newton"):
        raise InvalidInput(f"{where}: physics.solver: must be PGS, CG or Newton")
    if s.physics.cone not in ("pyramidal", "elliptic"):
        raise InvalidInput(f"{where}: physics.cone: must be pyramidal or elliptic")
    if s.contact.condim not in (1, 3, 4, 6):
        raise InvalidInput(f"{where}: contact.condim: must be 1, 3, 4 or 6")
    if s.contact.solref[0] < 2 * s.physics.timestep_s:
        raise InvalidInput(
            f"{where}: contact.solref: time constant {s.contact.solref[0]} below twice the timestep "
            f"(MuJoCo would clamp it)"
        )
    if s.links.shape not in ("box", "capsule"):
        raise InvalidInput(f"{where}: links.shape: must be box or capsule")
    if s.links.box_clearance_m < 0.0:
        raise InvalidInput(f"{where}: links.box_clearance_m: must be >= 0")
    if s.ground_contact.force_off_n > s.ground_contact.force_on_n:
        raise InvalidInput(f"{where}: ground_contact: force_off_n must not exceed force_on_n")
    for key in ("joints_source", "open_loop_joints"):
        if getattr(s.validation, key) not in ("commanded", "simulated"):
            raise InvalidInput(f"{where}: validation.{key}: must be commanded or simulated")
    control_steps(s)
    return s


def control_steps(s: MujocoSettings) -> tuple[int, int]:
    """(physics steps per control period, control periods per log sample); both must be whole."""
    dt = s.physics.timestep_s
    n_ctrl = 1.0 / (s.control.rate_hz * dt)
    n_log = s.control.rate_hz / s.control.log_rate_hz
    if s.control.rate_hz <= 0 or abs(n_ctrl - round(n_ctrl)) > 1e-6 or round(n_ctrl) < 1:
        raise InvalidInput(
            f"configs/mujoco.yaml: control.rate_hz: the control period must be a whole number of "
            f"physics steps (1/({s.control.rate_hz} * {dt}) = {n_ctrl:g})"
        )
    if s.control.log_rate_hz <= 0 or abs(n_log - round(n_log)) > 1e-6 or round(n_log) < 1:
        raise InvalidInput("configs/mujoco.yaml: control.log_rate_hz: must divide control.rate_hz")
    return int(round(n_ctrl)), int(round(n_log))


def _f(*vals: float) -> str:
    return " ".join(f"{float(v):.9g}" for v in vals)


def link_names(desc: RobotDescription) -> list[str]:
    return [f"link{i + 1}" for i in range(desc.n_links)]


def quat_from_euler_xyz(Phi: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of R = Rz(Phi[2]) Ry(Phi[1]) Rx(Phi[0])."""
    r, p, y = (float(v) / 2.0 for v in Phi)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )


def euler_xyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll); R (3, 3) or (T, 3, 3) -> (3,) or (T, 3)."""
    R = np.asarray(R)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in MuJoCo's (w, x, y, z) order."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _link_capsule(desc: RobotDescription, i: int) -> tuple[float, float]:
    """(front, back) x extents of link i's capsule axis in its frame: from joint i-1 to joint i."""
    n = desc.n_links
    s = desc.spacing
    front = s[i - 1] / 2.0 if i > 0 else s[0] / 2.0
    back = s[i] / 2.0 if i < n - 1 else s[n - 2] / 2.0
    return float(front), -float(back)


@dataclass(frozen=True)
class LinkBody:
    """One link as every robot model renders it, in the link's frame (origin at its point mass, x
    forward): the collision/visual shape spanning joint to joint ([back, front] along x), the mass and
    the diagonal inertia about the origin, and a colour."""

    shape: str  # "box" (half extents half_size) or "capsule" (radius, axis from front to back)
    front: float
    back: float
    radius: float
    half_size: tuple[float, float, float]
    mass: float
    inertia: tuple[float, float, float]
    rgba: tuple[float, float, float, float]

    @property
    def center_x(self) -> float:
        return (self.front + self.back) / 2.0


def link_body(desc: RobotDescription, links: LinkGeometrySettings, i: int) -> LinkBody:
    """Link ``i``'s shape, mass and inertia (the MJCF and the URDF share it)."""
    front, back = _link_capsule(desc, i)
    m = float(desc.mass[i])
    r = desc.radius
    length = front - back
    rgba = (0.85, 0.35, 0.1, 1.0) if i == 0 else ((0.2, 0.45, 0.8, 1.0) if i % 2 else (0.25, 0.6, 0.85, 1.0))
    if links.shape == "box":
        # Flat-bottomed link, 2r wide and 2r high, spanning joint to joint less the clearance: its
        # bottom face gives roll stiffness (a capsule rolls freely about its axis, so a body bent
        # only in pitch would stand on one line of contacts and topple).
        box_len = length - links.box_clearance_m
        if box_len <= 0.0:
            raise InvalidInput(
                f"configs/mujoco.yaml: links.box_clearance_m {links.box_clearance_m} is not shorter "
                f"than link {i + 1} ({length:g} m)"
            )
        half = (box_len / 2.0, r, r)
        # Point mass at the link origin (the ROM's assumption, eq. 2) with a solid-box inertia.
        ixx = m * (8.0 * r * r) / 12.0
        iyy = m * (4.0 * r * r + length * length) / 12.0
    else:
        half = (length / 2.0, r, r)
        # Point mass at the link origin (the ROM's assumption, eq. 2) with a capsule-like inertia.
        ixx = 0.5 * m * r * r
        iyy = m * (3 * r * r + length * length) / 12.0
    return LinkBody(links.shape, front, back, r, half, m, (ixx, iyy, iyy), rgba)


def _obstacle_geoms(world, walls: WallSettings, worldbody: ET.Element, asset: ET.Element) -> int:
    """Add each map obstacle as static wall geoms; returns the number of geoms added."""
    from shapely.geometry import Polygon

    h = walls.height_m
    count = 0

    def add(attrs: dict[str, str]) -> None:
        nonlocal count
        attrs = {"name": f"obstacle{count}", "group": "1", "rgba": "0.55 0.5 0.45 1",
                 "friction": _f(walls.friction, 0.005, 0.0001), **attrs}
        ET.SubElement(worldbody, "geom", attrs)
        count += 1

    def prism(poly: Polygon) -> None:
        xy = np.asarray(poly.exterior.coords)[:-1]
        c = xy.mean(axis=0)
        verts = []
        for z in (0.0, h):
            for x, y in xy - c:
                verts += [x, y, z]
        name = f"obstacle_mesh{count}"
        ET.SubElement(asset, "mesh", {"name": name, "vertex": _f(*verts)})
        add({"type": "mesh", "mesh": name, "pos": _f(c[0], c[1], 0.0)})

    for ob in getattr(world, "obstacles", ()):
        g = ob.geometry
        if ob.kind == "circle":
            minx, miny, maxx, maxy = g.bounds
            r = max(maxx - minx, maxy - miny) / 2.0
            cx, cy = g.centroid.x, g.centroid.y
            add({"type": "cylinder", "size": _f(r, h / 2), "pos": _f(cx, cy, h / 2)})
            continue
        polys = list(getattr(g, "geoms", [g]))
        for poly in polys:
            if poly.is_empty or poly.area <= 0:
                continue
            hull = poly.convex_hull
            if ob.kind == "box" or abs(hull.area - poly.area) <= 1e-9 * max(poly.area, 1.0):
                rect = poly.minimum_rotated_rectangle
                if ob.kind == "box" and abs(rect.area - poly.area) <= 1e-6 * max(poly.area, 1.0):
                    pts = np.asarray(rect.exterior.coords)[:4]
                    e0, e1 = pts[1] - pts[0], pts[2] - pts[1]
                    c = pts.mean(axis=0)
                    ang = math.atan2(e0[1], e0[0])
                    add({"type": "box", "pos": _f(c[0], c[1], h / 2),
                         "size": _f(np.linalg.norm(e0) / 2, np.linalg.norm(e1) / 2, h / 2),
                         "euler": _f(0.0, 0.0, ang)})
                else:
                    prism(Polygon(hull.exterior.coords).normalize())
            else:
                import shapely

                for tri in shapely.constrained_delaunay_triangles(poly).geoms:
                    prism(tri)
    return count


def mjcf_tree(desc: RobotDescription, settings: MujocoSettings | None = None, world=None) -> ET.ElementTree:
    """The MJCF document (an ElementTree) for ``desc`` and, optionally, the obstacles of ``world``.

    The robot is placed straight with its head origin at (0, 0, radius) heading +x; the engine sets
    the initial state (free joint qpos) itself.
    """
    s = settings or MujocoSettings()
    c, a = s.contact, s.actuator
    root = ET.Element("mujoco", {"model": desc.name})
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    ET.SubElement(
        root,
        "option",
        {
            "timestep": _f(s.physics.timestep_s),
            "integrator": s.physics.integrator,
            "solver": s.physics.solver,
            "cone": s.physics.cone,
            "iterations": str(s.physics.iterations),
            "noslip_iterations": str(s.physics.noslip_iterations),
            "impratio": _f(s.physics.impratio),
            "gravity": _f(*s.physics.gravity),
        },
    )
    ET.SubElement(root, "size", {"memory": "20M"})
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", {"offwidth": str(s.video.width), "offheight": str(s.video.height)})
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "geom",
        {
            "condim": str(c.condim),
            "friction": _f(c.friction, 0.005, 0.0001),
            "solref": _f(*c.solref),
            "solimp": _f(*c.solimp),
            "margin": _f(c.margin_m),
        },
    )
    ET.SubElement(default, "joint", {"armature": _f(a.armature), "damping": _f(a.damping)})
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", {"name": "grid", "type": "2d", "builtin": "checker", "width": "512",
                                     "height": "512", "rgb1": "0.82 0.84 0.86", "rgb2": "0.72 0.74 0.76"})
    ET.SubElement(asset, "material", {"name": "grid", "texture": "grid", "texrepeat": "1 1",
                                      "texuniform": "true"})
    worldbody = ET.SubElement(root, "worldbody")
    ET.SubElement(worldbody, "light", {"pos": "0 0 4", "dir": "0 0 -1", "directional": "true"})
    # The ground: robot contact bit 1 collides with it; obstacles likewise.
    ET.SubElement(worldbody, "geom", {"name": "ground", "type": "plane", "size": "0 0 0.05",
                                      "material": "grid", "contype": "1", "conaffinity": "1"})
    if world is not None:
        _obstacle_geoms(world, s.walls, worldbody, asset)

    # Robot links: contype 2 / conaffinity 1 -> they hit the ground and walls (contype 1) but not
    # each other, unless self_collision is set (then conaffinity 3). Parent-child pairs are always
    # excluded by MuJoCo.
    link_aff = "3" if c.self_collision else "1"
    names = link_names(desc)
    parent = worldbody
    r = desc.radius
    for i in range(desc.n_links):
        if i == 0:
            body = ET.SubElement(parent, "body", {"name": names[0], "pos": _f(0.0, 0.0, r)})
            ET.SubElement(body, "freejoint", {"name": "root"})
        else:
            sp = float(desc.spacing[i - 1])
            body = ET.SubElement(parent, "body", {"name": names[i], "pos": _f(-sp, 0.0, 0.0)})
            axis = "0 1 0" if desc.axes[i - 1] == "pitch" else "0 0 1"
            ET.SubElement(
                body,
                "joint",
                {
                    "name": desc.joint_names[i - 1],
                    "type": "hinge",
                    "pos": _f(sp / 2.0, 0.0, 0.0),
                    "axis": axis,
                    "range": _f(desc.q_min[i - 1], desc.q_max[i - 1]),
                },
            )
        lb = link_body(desc, s.links, i)
        geom = {"name": f"{names[i]}_geom", "contype": "2", "conaffinity": link_aff, "mass": "0",
                "rgba": _f(*lb.rgba)}
        if lb.shape == "box":
            geom.update({"type": "box", "pos": _f(lb.center_x, 0.0, 0.0), "size": _f(*lb.half_size)})
        else:
            geom.update({"type": "capsule", "fromto": _f(lb.front, 0.0, 0.0, lb.back, 0.0, 0.0),
                         "size": _f(lb.radius)})
        ET.SubElement(body, "inertial", {"pos": "0 0 0", "mass": _f(lb.mass), "diaginertia": _f(*lb.inertia)})
        ET.SubElement(body, "geom", geom)
        ET.SubElement(body, "site", {"name": f"{names[i]}_origin", "pos": "0 0 0", "size": _f(r / 4)})
        parent = body
    actuator = ET.SubElement(root, "actuator")
    for j, jn in enumerate(desc.joint_names):
        tau = float(desc.torque_limit[j])
        ET.SubElement(
            actuator,
            "position",
            {
                "name": f"servo_{jn}",
                "joint": jn,
                "kp": _f(a.kp),
                "kv": _f(a.kv),
                "ctrlrange": _f(desc.q_min[j], desc.q_max[j]),
                "forcerange": _f(-tau, tau),
            },
        )
    ET.indent(root)
    return ET.ElementTree(root)


def mjcf_xml(desc: RobotDescription, settings: MujocoSettings | None = None, world=None) -> str:
    """The MJCF document as a string."""
    tree = mjcf_tree(desc, settings, world)
    return ET.tostring(tree.getroot(), encoding="unicode") + "\n"


def build_model(desc: RobotDescription, settings: MujocoSettings | None = None, world=None):
    """Compile the generated MJCF into a ``mujoco.MjModel``."""
    import mujoco

    xml = mjcf_xml(desc, settings, world)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:  # MuJoCo compile errors
        raise InvalidInput(f"MJCF model of {desc.source or desc.name}: {exc}") from None


@dataclass(frozen=True, eq=False)
class ModelIndex:
    """Ids into a compiled model: link bodies / geoms (n_links,), joint qpos / dof addresses
    (n_joints,), the ground geom and the obstacle geoms (K,)."""

    body: np.ndarray
    geom: np.ndarray
    qpos: np.ndarray
    dof: np.ndarray
    ground: int
    obstacles: np.ndarray


def model_index(model, desc: RobotDescription) -> ModelIndex:
    import mujoco

    names = link_names(desc)
    body = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names])
    geom = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{n}_geom") for n in names])
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in desc.joint_names]
    qpos = np.array([model.jnt_qposadr[j] for j in jids])
    dof = np.array([model.jnt_dofadr[j] for j in jids])
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    obstacles = np.array(
        [g for g in range(model.ngeom) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
         .startswith("obstacle")],
        dtype=int,
    )
    return ModelIndex(body=body, geom=geom, qpos=qpos, dof=dof, ground=int(ground), obstacles=obstacles)


def set_base_state(model, data, desc: RobotDescription, X_b: np.ndarray, index: ModelIndex | None = None) -> None:
    """Write X_b = [p_b (3), Phi_b (3), q (n_joints)] into ``data.qpos`` (velocities zeroed)."""
    idx = index or model_index(model, desc)
    X_b = np.asarray(X_b, dtype=float)
    data.qpos[:] = model.qpos0
    data.qpos[0:3] = X_b[0:3]
    data.qpos[3:7] = quat_from_euler_xyz(X_b[3:6])
    data.qpos[idx.qpos] = X_b[6:]
    data.qvel[:] = 0.0


def base_state(data, index: ModelIndex, qpos: np.ndarray | None = None) -> np.ndarray:
    """X_b (6 + n_joints,) of a MuJoCo state (``qpos``, default the current one): head origin, XYZ
    Euler of the head orientation, joint angles."""
    import mujoco

    qpos = data.qpos if qpos is None else qpos
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, qpos[3:7])
    X = np.empty(6 + len(index.qpos))
    X[0:3] = qpos[0:3]
    X[3:6] = euler_xyz_from_matrix(R.reshape(3, 3))
    X[6:] = qpos[index.qpos]
    return X


def link_low_points(model, data, index: ModelIndex) -> np.ndarray:
    """(N,) height of the lowest surface point of each link's collision geom in the current kinematics
    (``data.geom_xpos/xmat``): a box's lowest corner, or a capsule's lower end centre minus its radius."""
    import mujoco

    g = index.geom
    size = model.geom_size[g]
    zc = data.geom_xpos[g, 2]
    Rz = data.geom_xmat[g, 6:9]  # world-z row of each geom frame: z components of the geom's axes
    box_low = zc - np.sum(size * np.abs(Rz), axis=1)
    cap_low = zc - size[:, 1] * np.abs(Rz[:, 2]) - size[:, 0]  # a capsule's axis is its geom z
    return np.where(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX, box_low, cap_low)


def rest_on_ground(model, data, index: ModelIndex) -> float:
    """Shift the free joint vertically so that the lowest link geom point touches z = 0 (no initial
    penetration for any link shape); returns the shift, m. Runs ``mj_kinematics``."""
    import mujoco

    mujoco.mj_kinematics(model, data)
    dz = -float(np.min(link_low_points(model, data, index)))
    data.qpos[2] += dz
    mujoco.mj_kinematics(model, data)
    return dz
