"""rosbag2 export (``cobra export-gait --format rosbag``): a bag folder that ROS 2's own tools read.

Written with the ``rosbags`` library (no ROS install), MCAP or SQLite 3 storage, CDR-serialised
messages with the definitions of one ROS 2 distribution (configs/export.yaml ``rosbag``). Topics:

* ``rosbag.trajectory_topic`` (default ``/joint_trajectory_controller/joint_trajectory``): one
  trajectory_msgs/msg/JointTrajectory, positions and velocities per point, header stamp 0 (a
  joint_trajectory_controller starts it on receipt), time_from_start the export's t;
* ``/joint_states`` (sensor_msgs/msg/JointState): every sample of the export (the CPG rate, or --rate);
* ``/robot_description`` (std_msgs/msg/String): the URDF of :mod:`cobra_cli.sim.urdf`;

and from a plan (not for a preset gait):

* ``/tf`` (tf2_msgs/msg/TFMessage): ``map_frame`` -> ``com_frame`` at each sample of the plan's
  ``trajectory`` (CoM position, yaw = the body heading);
* ``/plan/nominal_path`` (nav_msgs/msg/Path), ``/plan/corridor`` (visualization_msgs/msg/MarkerArray,
  one closed line strip per polygon), ``/map/obstacles`` (MarkerArray: cylinders, boxes and prisms of the
  MJCF's wall height, from the plan's map file), ``/plan/goal`` (geometry_msgs/msg/PoseStamped).

Log times (and header stamps) are the plan's time base plus ``rosbag.start_stamp_s``. The topics that
hold one message (robot description, plan, map, goal) are offered as transient-local ("latched"), so
``ros2 bag play`` delivers them to late subscribers. Positions are rad (ROS units).

The folder is written into a temporary folder beside the target and renamed into place at the end
(:func:`cobra_cli.io.atomic_dir`): a failed export leaves nothing.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cobra_cli.errors import InvalidInput
from cobra_cli.export.formats import ServoTrajectory

JOINT_STATES = "/joint_states"
TF = "/tf"
ROBOT_DESCRIPTION = "/robot_description"
NOMINAL_PATH = "/plan/nominal_path"
CORRIDOR = "/plan/corridor"
OBSTACLES = "/map/obstacles"
GOAL = "/plan/goal"


BAG_STORAGES = ("mcap", "sqlite3")
BAG_DISTROS = ("humble", "iron", "jazzy", "kilted")


@dataclass(frozen=True)
class RosbagSettings:
    """The rosbag2 export (``--format rosbag``): storage, bag format version, the ROS 2 distribution
    whose message definitions are written, the controller's topic, the first stamp and frame names."""

    storage: str = "mcap"
    version: int = 8
    distro: str = "humble"
    trajectory_topic: str = "/joint_trajectory_controller/joint_trajectory"
    start_stamp_s: float = 0.0
    map_frame: str = "map"
    com_frame: str = "com"


def check_rosbag_settings(b: RosbagSettings, where: str) -> None:
    """InvalidInput naming ``where`` (the config file) for a setting the writer cannot use."""
    if b.storage not in BAG_STORAGES:
        raise InvalidInput(f"{where}: rosbag.storage: must be one of {', '.join(BAG_STORAGES)}, got '{b.storage}'")
    if b.version not in (8, 9):
        raise InvalidInput(f"{where}: rosbag.version: must be 8 or 9, got {b.version}")
    if b.distro not in BAG_DISTROS:
        raise InvalidInput(f"{where}: rosbag.distro: must be one of {', '.join(BAG_DISTROS)}, got '{b.distro}'")
    if not b.trajectory_topic.startswith("/") or " " in b.trajectory_topic:
        raise InvalidInput(f"{where}: rosbag.trajectory_topic: must be an absolute topic name, got '{b.trajectory_topic}'")
    if not (math.isfinite(b.start_stamp_s) and 0.0 <= b.start_stamp_s < 2**31):
        raise InvalidInput(f"{where}: rosbag.start_stamp_s: must be >= 0 s (and below 2^31), got {b.start_stamp_s:g}")
    for key in ("map_frame", "com_frame"):
        if not getattr(b, key):
            raise InvalidInput(f"{where}: rosbag.{key}: must not be empty")


@dataclass(frozen=True, eq=False)
class PlanScene:
    """What a plan shows besides its joints: the nominal path (M, 2), corridor polygons [(V, 2)], the CoM
    trajectory (t (T,), com (T, 3), heading (T,)) or None, goal (2,) and its heading, and the map's
    obstacles (or None when the map file is not found) with the walls' height."""

    nominal_path: np.ndarray | None
    corridor: list[np.ndarray]
    traj_t: np.ndarray | None
    com: np.ndarray | None
    heading: np.ndarray | None
    goal: np.ndarray
    goal_heading: float | None
    obstacles: tuple | None = None
    wall_height: float = 0.3
    warnings: list[str] = field(default_factory=list)


def _trajectory(f: str, sec: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(sec, dict):
        raise InvalidInput(f"{f}: trajectory: expected an object")
    out = []
    for key, cols in (("t", None), ("com", (2, 3)), ("heading", None)):
        try:
            a = np.asarray(sec.get(key), dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"{f}: trajectory.{key}: expected numbers") from None
        ok = a.ndim == 1 if cols is None else a.ndim == 2 and a.shape[1] in cols
        if not ok or a.shape[0] == 0 or not np.all(np.isfinite(a)):
            raise InvalidInput(f"{f}: trajectory.{key}: expected a non-empty list of finite "
                               + ("numbers" if cols is None else "[x, y, z] rows"))
        out.append(a)
    t, com, heading = out
    if not (len(t) == len(com) == len(heading)):
        raise InvalidInput(f"{f}: trajectory: t, com and heading must have the same length")
    if t[0] < 0 or np.any(np.diff(t) < 0):
        raise InvalidInput(f"{f}: trajectory.t: must be >= 0 and never decrease")
    if com.shape[1] == 2:
        com = np.hstack([com, np.zeros((len(com), 1))])
    return t, com, heading


def _resolve_map(plan_file: Path, map_file: str) -> Path | None:
    """The plan's map file: as written (relative to the working folder) or beside the plan."""
    mf = Path(map_file)
    for cand in ([mf] if mf.is_absolute() else [mf, plan_file.parent / mf]):
        if cand.is_file():
            return cand
    return None


def read_plan_scene(path: str | os.PathLike[str], world_settings, wall_height_m: float) -> PlanScene:
    """The scene of a plan file (validated: InvalidInput, one line, for a corrupt one), its map read with
    ``world_settings`` (WorldSettings), its walls ``wall_height_m`` high (configs/mujoco.yaml). A plan without a
    ``trajectory`` section, or whose map file is not found, gets a warning and no /tf or /map/obstacles."""
    from cobra_cli.planning.planfile import read_plan

    p = Path(path)
    rec = read_plan(p)
    warnings: list[str] = []
    t = com = heading = None
    if rec.sections.get("trajectory") is not None:
        t, com, heading = _trajectory(str(p), rec.sections["trajectory"])
    else:
        warnings.append(f"{p}: no trajectory section: the bag has no {TF}")
    gh = rec.map.get("goal_heading")
    if gh is not None and not (isinstance(gh, (int, float)) and not isinstance(gh, bool) and math.isfinite(gh)):
        raise InvalidInput(f"{p}: map.goal_heading: expected a number or null")
    obstacles, height = None, 0.3
    mp = _resolve_map(p, rec.map["file"]) if isinstance(rec.map.get("file"), str) else None
    if mp is None:
        warnings.append(f"{p}: map file {rec.map.get('file')!r} not found: the bag has no {OBSTACLES}")
    else:
        from cobra_cli.world.mapfile import load_map

        obstacles = tuple(load_map(mp, settings=world_settings).obstacles)
        height = wall_height_m
    corridor = [np.asarray(c.vertices, float) for c in (rec.corridor or ())]
    return PlanScene(rec.nominal_path, corridor, t, com, heading, np.asarray(rec.map["goal"], float),
                     None if gh is None else float(gh), obstacles, height, warnings)


# ---- messages ------------------------------------------------------------------------------------------


def typestore(distro: str):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(getattr(Stores, f"ROS2_{distro.upper()}"))


_PRIMITIVE = {"bool": bool, "string": str, "float32": float, "float64": float}
_NUMPY = {"byte": "uint8", "char": "uint8", "octet": "uint8"}


def _default(ts, node: tuple) -> Any:
    """The zero value of a field of the typestore's definitions (node: (nodetype, spec); nodetypes 1 base,
    2 message, 3 fixed array, 4 sequence). Arrays of numbers are numpy arrays, as rosbags serialises them."""
    kind, spec = int(node[0]), node[1]
    if kind == 1:
        return _PRIMITIVE.get(spec[0], int)()
    if kind == 2:
        return msg(ts, spec)
    sub, n = spec
    n = n if kind == 3 else 0
    if int(sub[0]) == 1 and sub[1][0] not in ("string", "bool"):
        return np.zeros(n, dtype=_NUMPY.get(sub[1][0], sub[1][0]))
    return [_default(ts, sub) for _ in range(n)]


def msg(ts, msgtype: str, **values: Any):
    """A message of ``msgtype`` with ``values``; every other field zero (as a ROS default-constructed one)."""
    _, fields = ts.fielddefs[msgtype]
    kw = {name: values[name] if name in values else _default(ts, node) for name, node in fields}
    return ts.types[msgtype](**kw)


def _time(ts, ns: int):
    return msg(ts, "builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ts, ns: int, frame: str):
    return msg(ts, "std_msgs/msg/Header", stamp=_time(ts, ns), frame_id=frame)


def _quat_yaw(ts, yaw: float):
    return msg(ts, "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _point(ts, x: float, y: float, z: float = 0.0):
    return msg(ts, "geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))


def _pose(ts, x: float, y: float, z: float, yaw: float):
    return msg(ts, "geometry_msgs/msg/Pose", position=_point(ts, x, y, z), orientation=_quat_yaw(ts, yaw))


def _color(ts, rgba: tuple[float, float, float, float]):
    r, g, b, a = rgba
    return msg(ts, "std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a)


def _vec(ts, x: float, y: float, z: float):
    return msg(ts, "geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))


def to_ns(t: float, start_s: float) -> int:
    """A time of the plan's time base as bag nanoseconds (whole seconds kept apart: a float of an epoch
    stamp in ns would round to 256 ns)."""
    whole = math.floor(start_s)
    return whole * 1_000_000_000 + int(round((start_s - whole) * 1e9)) + int(round(float(t) * 1e9))


@dataclass
class Channel:
    """One topic of the bag and its (log time ns, message) pairs."""

    topic: str
    msgtype: str
    latched: bool
    messages: list[tuple[int, Any]]


def joint_channels(ts, st: ServoTrajectory, urdf: str, s: RosbagSettings) -> list[Channel]:
    """The trajectory, /joint_states and /robot_description of a trajectory in rad."""
    if st.units != "rad":
        raise InvalidInput(f"--units: the rosbag holds ROS units (rad), got '{st.units}'")
    t0 = to_ns(0.0, s.start_stamp_s)
    pos = np.asarray(st.positions, dtype=np.float64)
    vel = np.asarray(st.velocities, dtype=np.float64)
    empty = np.zeros(0, dtype=np.float64)
    points = []
    for k in range(len(st.t)):
        ns = int(round(float(st.t[k]) * 1e9))
        points.append(msg(ts, "trajectory_msgs/msg/JointTrajectoryPoint", positions=pos[k].copy(),
                          velocities=vel[k].copy(), accelerations=empty, effort=empty,
                          time_from_start=msg(ts, "builtin_interfaces/msg/Duration", sec=ns // 1_000_000_000,
                                              nanosec=ns % 1_000_000_000)))
    jt = msg(ts, "trajectory_msgs/msg/JointTrajectory", header=_header(ts, 0, ""),
             joint_names=list(st.joint_names), points=points)
    states = []
    for k in range(len(st.t)):
        ns = to_ns(st.t[k], s.start_stamp_s)
        states.append((ns, msg(ts, "sensor_msgs/msg/JointState", header=_header(ts, ns, ""),
                               name=list(st.joint_names), position=pos[k].copy(), velocity=vel[k].copy(),
                               effort=empty)))
    return [
        Channel(ROBOT_DESCRIPTION, "std_msgs/msg/String", True, [(t0, msg(ts, "std_msgs/msg/String", data=urdf))]),
        Channel(s.trajectory_topic, "trajectory_msgs/msg/JointTrajectory", False, [(t0, jt)]),
        Channel(JOINT_STATES, "sensor_msgs/msg/JointState", False, states),
    ]


def _marker(ts, ns_stamp: int, frame: str, ns: str, mid: int, mtype: str, **values: Any):
    m = ts.types["visualization_msgs/msg/Marker"]
    values.setdefault("pose", _pose(ts, 0.0, 0.0, 0.0, 0.0))
    return msg(ts, "visualization_msgs/msg/Marker", header=_header(ts, ns_stamp, frame), ns=ns, id=mid,
               type=getattr(m, mtype), action=m.ADD, **values)


def _obstacle_markers(ts, stamp: int, frame: str, obstacles, h: float) -> list:
    """Cylinders (circles), boxes and prisms (polygons, side walls and a triangulated top) of height h."""
    import shapely

    grey = _color(ts, (0.55, 0.5, 0.45, 1.0))
    out = []
    for ob in obstacles:
        k = len(out)
        if ob.kind == "circle":
            (cx, cy), r = ob.params["center"], float(ob.params["radius"])
            out.append(_marker(ts, stamp, frame, "obstacles", k, "CYLINDER", pose=_pose(ts, cx, cy, h / 2, 0.0),
                               scale=_vec(ts, 2 * r, 2 * r, h), color=grey))
        elif ob.kind == "box":
            (cx, cy), (w, d), yaw = ob.params["center"], ob.params["size"], float(ob.params["yaw"])
            out.append(_marker(ts, stamp, frame, "obstacles", k, "CUBE", pose=_pose(ts, cx, cy, h / 2, yaw),
                               scale=_vec(ts, w, d, h), color=grey))
        else:
            pts = []
            for poly in getattr(ob.geometry, "geoms", [ob.geometry]):
                ring = np.asarray(poly.exterior.coords)
                for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
                    pts += [(x0, y0, 0.0), (x1, y1, 0.0), (x1, y1, h), (x0, y0, 0.0), (x1, y1, h), (x0, y0, h)]
                for tri in shapely.constrained_delaunay_triangles(poly).geoms:
                    pts += [(x, y, h) for x, y in np.asarray(tri.exterior.coords)[:3]]
            out.append(_marker(ts, stamp, frame, "obstacles", k, "TRIANGLE_LIST", scale=_vec(ts, 1.0, 1.0, 1.0),
                               color=grey, points=[_point(ts, *p) for p in pts]))
    return out


def plan_channels(ts, scene: PlanScene, s: RosbagSettings) -> list[Channel]:
    """/tf, the nominal path, the corridor, the obstacles and the goal of a plan."""
    t0 = to_ns(0.0, s.start_stamp_s)
    frame = s.map_frame
    out = []
    if scene.traj_t is not None:
        tfs = []
        for k in range(len(scene.traj_t)):
            ns = to_ns(scene.traj_t[k], s.start_stamp_s)
            x, y, z = scene.com[k]
            tr = msg(ts, "geometry_msgs/msg/TransformStamped", header=_header(ts, ns, frame),
                     child_frame_id=s.com_frame,
                     transform=msg(ts, "geometry_msgs/msg/Transform", translation=_vec(ts, x, y, z),
                                   rotation=_quat_yaw(ts, float(scene.heading[k]))))
            tfs.append((ns, msg(ts, "tf2_msgs/msg/TFMessage", transforms=[tr])))
        out.append(Channel(TF, "tf2_msgs/msg/TFMessage", False, tfs))
    if scene.nominal_path is not None and len(scene.nominal_path):
        P = np.asarray(scene.nominal_path, float)
        d = np.diff(P, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
        yaw = np.append(yaw, yaw[-1] if len(yaw) else 0.0)
        poses = [msg(ts, "geometry_msgs/msg/PoseStamped", header=_header(ts, t0, frame),
                     pose=_pose(ts, x, y, 0.0, a)) for (x, y), a in zip(P, yaw, strict=True)]
        out.append(Channel(NOMINAL_PATH, "nav_msgs/msg/Path", True,
                           [(t0, msg(ts, "nav_msgs/msg/Path", header=_header(ts, t0, frame), poses=poses))]))
    green = _color(ts, (0.1, 0.7, 0.3, 1.0))
    corridor = [
        _marker(ts, t0, frame, "corridor", i, "LINE_STRIP", scale=_vec(ts, 0.01, 0.0, 0.0), color=green,
                points=[_point(ts, x, y, 0.002) for x, y in np.vstack([V, V[:1]])])
        for i, V in enumerate(scene.corridor)
    ]
    out.append(Channel(CORRIDOR, "visualization_msgs/msg/MarkerArray", True,
                       [(t0, msg(ts, "visualization_msgs/msg/MarkerArray", markers=corridor))]))
    if scene.obstacles is not None:
        obs = _obstacle_markers(ts, t0, frame, scene.obstacles, scene.wall_height)
        out.append(Channel(OBSTACLES, "visualization_msgs/msg/MarkerArray", True,
                           [(t0, msg(ts, "visualization_msgs/msg/MarkerArray", markers=obs))]))
    gx, gy = scene.goal[:2]
    out.append(Channel(GOAL, "geometry_msgs/msg/PoseStamped", True,
                       [(t0, msg(ts, "geometry_msgs/msg/PoseStamped", header=_header(ts, t0, frame),
                                 pose=_pose(ts, gx, gy, 0.0, scene.goal_heading or 0.0)))]))
    return out


# ---- the bag folder ------------------------------------------------------------------------------------


def check_bag_output(out: str | os.PathLike[str]) -> Path:
    """Refuse, before any work, an output that is not a new or empty folder we can write in (one line)."""
    from cobra_cli.io import check_output

    p = check_output(out, folder=True)
    if p.is_dir() and any(p.iterdir()):
        raise InvalidInput(f"{p}: output folder exists and is not empty (a bag is written into a new folder)")
    return p


def _qos(latched: bool):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def write_bag(out: str | os.PathLike[str], channels: list[Channel], ts, s: RosbagSettings,
              storage: str | None = None, metadata: dict | None = None) -> Path:
    """Write the channels as a rosbag2 folder ``out`` atomically; messages in log-time order."""
    import json

    from rosbags.rosbag2 import StoragePlugin, Writer

    from cobra_cli.io import atomic_dir

    storage = storage or s.storage
    if storage not in BAG_STORAGES:
        raise InvalidInput(f"--storage: must be one of {', '.join(BAG_STORAGES)}, got '{storage}'")
    target = check_bag_output(out)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with atomic_dir(target) as tmp:
        writer = Writer(tmp, version=s.version, storage_plugin=plugin)
        if metadata:
            writer.set_custom_data("cobra", json.dumps(metadata, separators=(",", ":")))
        writer.open()
        try:
            conns = [writer.add_connection(c.topic, c.msgtype, typestore=ts, offered_qos_profiles=[_qos(c.latched)])
                     for c in channels]
            queue = sorted(
                ((ns, i, k) for i, c in enumerate(channels) for k, (ns, _) in enumerate(c.messages)),
            )
            for ns, i, k in queue:
                c = channels[i]
                writer.write(conns[i], ns, ts.serialize_cdr(c.messages[k][1], c.msgtype))
        finally:
            writer.close()
    return target


__all__ = [
    "CORRIDOR", "GOAL", "JOINT_STATES", "NOMINAL_PATH", "OBSTACLES", "ROBOT_DESCRIPTION", "TF",
    "Channel", "PlanScene", "check_bag_output", "joint_channels", "msg", "plan_channels", "read_plan_scene",
    "to_ns", "typestore", "write_bag",
]
