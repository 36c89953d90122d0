"""plan.json, format "cobra-plan/1": the record every stage reads and extends.

Fields (issue 2): ``format``, ``status`` ("path", "corridor", "no_path"; later stages add "reached",
"failed"), ``map`` {name, file, bounds, start, goal, goal_tolerance}, ``nominal_path`` [[x, y], ...],
``corridor`` [{"A", "b", "vertices", "segment"}, ...] in path order, ``timings`` {path_s, corridor_s, ...}.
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
from cobra_cli.io import to_jsonable, write_json
from cobra_cli.planning.corridor import Corridor, CorridorPolygon
from cobra_cli.world.model import World

FORMAT = "cobra-plan/1"
STATUSES = ("path", "corridor", "no_path", "reached", "failed")
_CORE = ("format", "status", "map", "nominal_path", "corridor", "timings")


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

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"unknown plan status {self.status!r}")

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
                {"A": to_jsonable(p.A), "b": to_jsonable(p.b), "vertices": to_jsonable(p.vertices), "segment": p.segment_index}
                for p in self.corridor
            ],
            "timings": to_jsonable(self.timings),
        }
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
        raise InvalidInput(f"{where}: expected finite numbers of shape (n, {', '.join(map(str, shape_tail))})")
    return a


def read_plan(path: str | os.PathLike[str]) -> PlanRecord:
    """Read and validate a plan.json; InvalidInput (exit 2) for missing, corrupt or other-format files."""
    p = Path(path)
    if p.is_dir():
        p = p / "plan.json"
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidInput(f"{p}: plan file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"{p}: cannot read plan file: {exc}") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{p}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    if not isinstance(d, dict):
        raise InvalidInput(f"{p}: not a plan file (expected a JSON object)")
    fmt = d.get("format")
    if fmt != FORMAT:
        raise InvalidInput(f"{p}: format: expected {FORMAT!r}, got {fmt!r}")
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
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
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
    )
