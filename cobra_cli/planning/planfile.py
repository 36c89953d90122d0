"""plan.json, format "cobra-plan/2" (readers accept "cobra-plan/1" too): the record every stage reads and extends.

Fields: ``format``, ``status`` ("path", "corridor", "no_path"; later stages add "reached",
"failed"), ``map`` {name, file, bounds, start, goal, goal_tolerance, goal_heading; from the corridor stage on
also goal_body_room_m, the room the straight body has at the goal (planning.goal_pose.body_room)},
``nominal_path`` [[x, y], ...],
``corridor`` [{"A", "b", "vertices", "segment"}, ...] in path order, ``timings`` {path_s, corridor_s, ...}.
Format 2 adds, for a body-aware (lattice) plan, ``nominal_heading`` [heading per waypoint, rad] and
``nominal_gait`` [the gait run from each waypoint to the next; null at the last], both as long as
``nominal_path``, and a ``lattice`` section (primitives, durations, footprints, search effort). A version 1
file is a version 2 file without them.
Later stages add their own top-level sections (``trajectory``, ``cpg``, ``joints``, ``metrics``, ...)
through :meth:`PlanRecord.with_section`; :func:`read_plan` keeps unknown sections as they are.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cobra_cli.errors import InvalidInput
from cobra_cli.io import read_input_bytes, to_jsonable, write_json
from cobra_cli.planning.corridor import Corridor, CorridorPolygon
from cobra_cli.robot.cpg import CPG, CPGSchedule, JointTrajectory, run_schedule
from cobra_cli.robot.description import RobotDescription
from cobra_cli.world.model import World

FORMAT = "cobra-plan/2"
PLAN_FORMAT = FORMAT
READ_FORMATS = ("cobra-plan/1", FORMAT)
STATUSES = ("path", "corridor", "no_path", "reached", "failed")
_CORE = ("format", "status", "map", "nominal_path", "corridor", "timings", "nominal_heading", "nominal_gait")


@dataclass(frozen=True)
class PlanRecord:
    """Contents of plan.json. nominal_path: (M, 2) or None; corridor: polygons or None;
    sections: extra top-level sections of later stages (JSON-ready values)."""

    status: str
    map: dict
    nominal_path: np.ndarray | None = None
    corridor: tuple[CorridorPolygon, ...] | None = None
    timings: dict = field(default_factory=dict)
    sections: dict = field(default_factory=dict)
    planner: str | None = None
    message: str | None = None
    nominal_heading: np.ndarray | None = None  # (M,) rad, with a body-aware path
    nominal_gait: tuple | None = None  # (M,) gait from each waypoint to the next (None at the last)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"unknown plan status {self.status!r}")
        n = None if self.nominal_path is None else len(self.nominal_path)
        for name in ("nominal_heading", "nominal_gait"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name}: {len(v)} values for {n} waypoints")

    def with_section(self, name: str, value: Any) -> PlanRecord:
        """A copy with one extra top-level section (e.g. "trajectory", "cpg", "joints", "metrics")."""
        if name in _CORE:
            raise ValueError(f"section name {name!r} is reserved")
        return replace(self, sections={**self.sections, name: value})

    def with_status(self, status: str, **timings: float) -> PlanRecord:
        return replace(self, status=status, timings={**self.timings, **timings})

    def corridor_object(self) -> Corridor | None:
        if self.corridor is None or self.nominal_path is None:
            return None
        return Corridor(tuple(self.corridor), np.asarray(self.nominal_path, dtype=float))

    def to_dict(self) -> dict:
        d: dict[str, Any] = {
            "format": FORMAT,
            "status": self.status,
            "map": to_jsonable(self.map),
            "nominal_path": None if self.nominal_path is None else to_jsonable(np.asarray(self.nominal_path)),
            "corridor": None
            if self.corridor is None
            else [
                {
                    "A": to_jsonable(p.A),
                    "b": to_jsonable(p.b),
                    "vertices": to_jsonable(p.vertices),
                    "segment": p.segment_index,
                }
                for p in self.corridor
            ],
            "timings": to_jsonable(self.timings),
        }
        if self.nominal_heading is not None:
            d["nominal_heading"] = to_jsonable(np.asarray(self.nominal_heading, float))
        if self.nominal_gait is not None:
            d["nominal_gait"] = list(self.nominal_gait)
        if self.planner is not None:
            d["planner"] = self.planner
        if self.message is not None:
            d["message"] = self.message
        for k, v in self.sections.items():
            d[k] = to_jsonable(v)
        return d


def map_section(world: World) -> dict:
    return {
        "name": world.name,
        "file": world.file,
        "bounds": list(world.bounds),
        "start": list(world.start),
        "goal": list(world.goal),
        "goal_tolerance": world.goal_tolerance,
        "goal_heading": world.goal_heading,
    }


def write_plan(path: str | os.PathLike[str], record: PlanRecord) -> Path:
    """Write plan.json atomically."""
    return write_json(path, record.to_dict())


def _array(v: Any, shape_tail: tuple[int, ...], where: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{where}: expected numbers") from None
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or not np.all(np.isfinite(a)):
        raise InvalidInput(
            f"{where}: expected finite numbers of shape (n, {', '.join(map(str, shape_tail))})"
        )
    return a


def _load_plan_object(p: Path) -> dict:
    """The JSON object of the plan file ``p`` with format FORMAT; InvalidInput (one line) otherwise."""
    f = str(p)
    raw = read_input_bytes(p, "plan file", "a plan.json file")
    try:
        plan = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InvalidInput(f"{f}: not UTF-8 text, expected a plan.json file") from None
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{f}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise InvalidInput(f"{f}: not valid JSON: nested too deeply") from None
    if not isinstance(plan, dict):
        raise InvalidInput(f"{f}: expected a JSON object of format '{FORMAT}' (not a plan file)")
    fmt = plan.get("format")
    if fmt not in READ_FORMATS:
        raise InvalidInput(f"{f}: format: expected one of {', '.join(map(repr, READ_FORMATS))}, got {json.dumps(fmt)}")
    return plan


def read_plan(path: str | os.PathLike[str]) -> PlanRecord:
    """Read and validate a plan.json; InvalidInput (exit 2) for missing, corrupt or other-format files."""
    p = Path(path)
    if p.is_dir():
        p = p / "plan.json"
    d = _load_plan_object(p)
    status = d.get("status")
    if status not in STATUSES:
        raise InvalidInput(f"{p}: status: expected one of {', '.join(STATUSES)}, got {status!r}")
    m = d.get("map")
    if not isinstance(m, dict):
        raise InvalidInput(f"{p}: map: missing or not an object")
    for k in ("name", "file", "bounds", "start", "goal", "goal_tolerance"):
        if k not in m:
            raise InvalidInput(f"{p}: map.{k}: missing")
    for k, n in (("bounds", 4), ("start", 3), ("goal", 2)):
        v = m[k]
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
            )
        ):
            raise InvalidInput(f"{p}: map.{k}: expected {n} finite numbers")
    path = None
    if d.get("nominal_path") is not None:
        path = _array(d["nominal_path"], (2,), f"{p}: nominal_path")
    corridor = None
    if d.get("corridor") is not None:
        if not isinstance(d["corridor"], list):
            raise InvalidInput(f"{p}: corridor: expected a list of polygons")
        polys = []
        for i, c in enumerate(d["corridor"]):
            where = f"{p}: corridor[{i}]"
            if not isinstance(c, dict) or not all(k in c for k in ("A", "b", "vertices")):
                raise InvalidInput(f"{where}: expected an object with A, b, vertices")
            A = _array(c["A"], (2,), f"{where}.A")
            b = np.asarray(c["b"], dtype=float) if isinstance(c["b"], list) else None
            if b is None or b.shape != (len(A),) or not np.all(np.isfinite(b)):
                raise InvalidInput(f"{where}.b: expected {len(A)} finite numbers")
            V = _array(c["vertices"], (2,), f"{where}.vertices")
            seg = c.get("segment", i)
            if isinstance(seg, bool) or not isinstance(seg, int):
                raise InvalidInput(f"{where}.segment: expected an integer")
            polys.append(CorridorPolygon(A, b, V, seg))
        corridor = tuple(polys)
    if status in ("path", "corridor") and path is None:
        raise InvalidInput(f"{p}: nominal_path: missing for status {status!r}")
    if status == "corridor" and corridor is None:
        raise InvalidInput(f"{p}: corridor: missing for status 'corridor'")
    timings = d.get("timings") or {}
    if not isinstance(timings, dict):
        raise InvalidInput(f"{p}: timings: expected an object")
    heading = gait = None
    if d.get("nominal_heading") is not None:
        heading = np.asarray(_array([[v] for v in d["nominal_heading"]] if isinstance(d["nominal_heading"], list)
                                    else d["nominal_heading"], (1,), f"{p}: nominal_heading")[:, 0])
        if path is None or len(heading) != len(path):
            raise InvalidInput(f"{p}: nominal_heading: expected one value per nominal_path waypoint")
    if d.get("nominal_gait") is not None:
        gait = d["nominal_gait"]
        if (not isinstance(gait, list) or path is None or len(gait) != len(path)
                or not all(g is None or isinstance(g, str) for g in gait)):
            raise InvalidInput(f"{p}: nominal_gait: expected one gait name (or null) per nominal_path waypoint")
        gait = tuple(gait)
    known = {*_CORE, "planner", "message"}
    sections = {k: v for k, v in d.items() if k not in known}
    return PlanRecord(
        status=status,
        map=m,
        nominal_path=path,
        corridor=corridor,
        timings=timings,
        sections=sections,
        planner=d.get("planner"),
        message=d.get("message"),
        nominal_heading=heading,
        nominal_gait=gait,
    )


# ---- the gait part of a plan: read by `cobra simulate PLAN` and `cobra export-gait PLAN` ----------------


@dataclass(frozen=True, eq=False)
class PlanTask:
    """What a plan was asked to do, for scoring a replay: goal (2,) m, goal_tolerance m, and the corridor
    as vertex arrays [(V_i, 2)] (empty when the plan has none)."""

    goal: np.ndarray
    goal_tolerance: float
    corridor: list[np.ndarray]


def _plan_task(f: str, m: Any, corridor: Any) -> PlanTask | None:
    """The PlanTask of a plan's ``map`` and ``corridor`` sections, or None where the goal or its
    tolerance is missing or not finite (a replay is then not scored). A corridor that is not a list of
    polygons, each with ``vertices`` of at least 3 finite [x, y] points enclosing an area, is refused
    (InvalidInput naming file ``f`` and the polygon): scoring without it would under-report the violation."""
    if not isinstance(m, dict):
        return None
    try:
        goal = np.asarray(m.get("goal"), float).reshape(-1)[:2]
        tol = float(m.get("goal_tolerance"))
    except (TypeError, ValueError):
        return None
    if goal.shape != (2,) or not np.all(np.isfinite(goal)) or not (math.isfinite(tol) and tol > 0):
        return None
    if corridor is not None and not isinstance(corridor, list):
        raise InvalidInput(f"{f}: corridor: expected a list of polygons, got {type(corridor).__name__}")
    polys = []
    for i, p in enumerate(corridor or []):
        try:
            v = np.asarray(p.get("vertices"), float) if isinstance(p, dict) else None
        except (TypeError, ValueError):
            v = None
        if v is None or v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
            raise InvalidInput(f"{f}: corridor[{i}].vertices: expected 3 or more [x, y] points (finite numbers)")
        x, y = v[:, 0], v[:, 1]
        if not abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) > 1e-12:
            raise InvalidInput(f"{f}: corridor[{i}].vertices: the polygon encloses no area")
        polys.append(v)
    return PlanTask(goal, tol, polys)


@dataclass(frozen=True)
class PlanGait:
    """The gait part of a plan file.

    schedule: CPGSchedule (t (M,), U (M, 3n-1)); joints_t (J,), joints_q (J, n) as recorded at
    ``rate_hz``; map_name and status for the export's metadata."""

    file: str
    map_name: str | None
    status: str | None
    schedule: CPGSchedule
    joint_names: list[str]
    rate_hz: float
    joints_t: np.ndarray | None
    joints_q: np.ndarray | None
    duration_s: float | None = None  # cpg.duration_s, used only when the plan has no joints record
    start: tuple[float, float, float] | None = None  # map.start [x, y, yaw], where the plan starts
    map_file: str | None = None  # map.file
    task: PlanTask | None = None  # map.goal, map.goal_tolerance and the corridor, to score a replay


def _numbers(f: str, data: dict, key: str, where: str, cols: int | None = None) -> np.ndarray:
    """``data[key]`` as a finite, non-empty float array: a vector (cols None) or rows of ``cols`` numbers."""
    if key not in data:
        raise InvalidInput(f"{f}: {where}.{key}: missing")
    v = data[key]
    shape = "list of numbers" if cols is None else f"list of rows of {cols} numbers"
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        what = "a list of numbers" if cols is None else f"a list of {cols}-number rows"
        raise InvalidInput(f"{f}: {where}.{key}: expected {what}") from None
    ok = arr.ndim == 1 if cols is None else arr.ndim == 2 and arr.shape[1] == cols
    if isinstance(v, bool) or not ok or arr.shape[0] == 0:
        raise InvalidInput(f"{f}: {where}.{key}: expected a non-empty {shape}")
    if _has_bool(v):
        raise InvalidInput(f"{f}: {where}.{key}: expected numbers, got true/false")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{f}: {where}.{key}: values must be finite numbers")
    return arr


def _has_bool(v: Any) -> bool:
    if isinstance(v, bool):
        return True
    if isinstance(v, list):
        return any(_has_bool(x) for x in v)
    return False


def _section(f: str, plan: dict, key: str) -> dict:
    if key not in plan or plan[key] is None:
        status = plan.get("status")
        hint = (
            f" (plan status '{status}': make the plan with the gait stage)" if isinstance(status, str) else ""
        )
        raise InvalidInput(f"{f}: {key}: missing, the plan has no gait{hint}")
    if not isinstance(plan[key], dict):
        raise InvalidInput(f"{f}: {key}: expected an object")
    return plan[key]


def read_plan_gait(
    path: str | os.PathLike[str], desc: RobotDescription, max_duration_s: float = 3600.0
) -> PlanGait:
    """Read and validate the gait part of ``plan.json``. Missing, corrupt or other-format files raise
    InvalidInput (exit 2) with one line; so does a gait longer than ``max_duration_s``."""
    f = str(path)
    plan = _load_plan_object(Path(path))
    n = desc.n_joints
    cpg = _section(f, plan, "cpg")
    if plan.get("joints") is None and "duration_s" in cpg:
        joints = None  # a schedule without the recorded joints: exported unverified (with a warning)
    else:
        joints = _section(f, plan, "joints")
    t = _numbers(f, cpg, "t", "cpg")
    a = _numbers(f, cpg, "amplitude", "cpg", n)
    w = _numbers(f, cpg, "frequency", "cpg", n)
    ph = _numbers(f, cpg, "phase", "cpg", n - 1)
    if not (len(t) == len(a) == len(w) == len(ph)):
        raise InvalidInput(
            f"{f}: cpg: t, amplitude, frequency and phase must have the same number of rows, "
            f"got {len(t)}, {len(a)}, {len(w)}, {len(ph)}"
        )
    if t[0] != 0.0 or np.any(np.diff(t) < 0):
        raise InvalidInput(f"{f}: cpg.t: must start at 0 and never decrease")
    m = plan.get("map")
    map_name = m.get("name") if isinstance(m, dict) and isinstance(m.get("name"), str) else None
    status = plan.get("status") if isinstance(plan.get("status"), str) else None
    schedule = CPGSchedule(t=t, U=np.hstack([a, w, ph]))
    start = _start_pose(m)
    map_file = m.get("file") if isinstance(m, dict) and isinstance(m.get("file"), str) else None
    task = _plan_task(f, m, plan.get("corridor"))
    if joints is None:
        d = cpg["duration_s"]
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise InvalidInput(f"{f}: cpg.duration_s: expected a positive number, got {d!r}")
        if d > max_duration_s:
            raise InvalidInput(
                f"{f}: cpg.duration_s: {d:g} s is longer than the {max_duration_s:g} s accepted"
            )
        return PlanGait(
            f, map_name, status, schedule, desc.joint_names, 1.0, None, None, float(d), start, map_file, task
        )
    names = joints.get("names")
    if not isinstance(names, list) or names != desc.joint_names:
        raise InvalidInput(f"{f}: joints.names: expected {desc.joint_names} (the robot file), got {names!r}")
    rate = joints.get("rate_hz")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise InvalidInput(f"{f}: joints.rate_hz: expected a positive number, got {rate!r}")
    jt = _numbers(f, joints, "t", "joints")
    jq = _numbers(f, joints, "q", "joints", n)
    if len(jt) != len(jq):
        raise InvalidInput(f"{f}: joints: t has {len(jt)} samples but q has {len(jq)}")
    if jt[0] < 0 or np.any(np.diff(jt) <= 0):
        raise InvalidInput(f"{f}: joints.t: must be >= 0 and increasing")
    if jt[-1] > max_duration_s:
        raise InvalidInput(f"{f}: joints.t: {jt[-1]:g} s is longer than the {max_duration_s:g} s accepted")
    return PlanGait(f, map_name, status, schedule, list(names), float(rate), jt, jq, None, start, map_file, task)


@dataclass(frozen=True)
class CPGSamples:
    """CPG output at its own rate: traj (t (T,), q (T, n), qd (T, n), qd[k] with the input of step k, as
    the plant and run_schedule use it) and qd_left (T, n): q' at sample k with the input of step k-1 (the
    left limit; row 0 equals qd[0])."""

    traj: JointTrajectory
    qd_left: np.ndarray


def cpg_samples(cpg: CPG, schedule: CPGSchedule, duration_s: float) -> CPGSamples:
    traj, X = run_schedule(cpg, schedule, duration_s)
    n, T = cpg.n, len(traj.t)
    U = schedule.step_inputs(max(T - 1, 1), cpg.dt)  # (T-1, 3n-1), input of each step
    qd_left = traj.qd.copy()
    if T > 1:
        Xk = X[1:]
        thd = (Xk @ cpg.Ac.T + U[: T - 1] @ cpg.Bc.T)[:, :n]  # theta' with the previous step's input
        theta, r, rd = Xk[:, :n], Xk[:, n : 2 * n], Xk[:, 2 * n :]
        qd_left[1:] = rd * np.sin(theta) + r * thd * np.cos(theta)  # eq. (8)
    return CPGSamples(traj, qd_left)


def plan_trajectory(plan: PlanGait, cpg: CPG, match_tolerance_rad: float = 1.0e-5) -> CPGSamples:
    """Re-run the plan's CPG schedule (the planner's code path) and check it against the recorded joints.

    Returns the samples at the CPG rate, T = round(t_end rate) + 1."""
    rate = 1.0 / cpg.dt
    if plan.joints_t is None or plan.joints_q is None:
        return cpg_samples(cpg, plan.schedule, float(plan.duration_s))
    if abs(plan.rate_hz - rate) > 1e-9 * rate:
        raise InvalidInput(
            f"{plan.file}: joints.rate_hz: the plan was made at {plan.rate_hz:g} Hz, the CPG runs at {rate:g} Hz "
            "(configs/cpg.yaml rate_hz)"
        )
    k = np.round(plan.joints_t * rate).astype(int)
    if np.any(np.abs(k / rate - plan.joints_t) > 1e-6):
        raise InvalidInput(f"{plan.file}: joints.t: samples are not on the {rate:g} Hz CPG grid")
    samples = cpg_samples(cpg, plan.schedule, float(k[-1]) / rate)
    q = samples.traj.q
    err = np.abs(q[k] - plan.joints_q)
    i, j = np.unravel_index(int(np.argmax(err)), err.shape)
    if err[i, j] > match_tolerance_rad:
        raise InvalidInput(
            f"{plan.file}: joints.q: the plan's CPG schedule regenerates {plan.joint_names[j]} = "
            f"{q[k[i], j]:.6f} rad at t = {plan.joints_t[i]:.3f} s but the plan recorded "
            f"{plan.joints_q[i, j]:.6f} rad (CPG settings differ from the planner's?)"
        )
    return samples


def _start_pose(m: Any) -> tuple[float, float, float] | None:
    start = m.get("start") if isinstance(m, dict) else None
    try:
        pose = tuple(float(v) for v in start)
    except (TypeError, ValueError):
        return None
    return pose if len(pose) == 3 and all(math.isfinite(v) for v in pose) else None  # type: ignore[return-value]
