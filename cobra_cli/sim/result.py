"""The result of a simulation run, whatever the engine, and its file ``sim.json``.

Every engine (kinematic, mujoco) returns a :class:`SimResult`; the ROM quantities (eqs. 2-7) are
evaluated on the engine's link positions, so results of different engines compare directly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cobra_cli.errors import InvalidInput
from cobra_cli.io import write_json


@dataclass(frozen=True, eq=False)
class SimResult:
    """One run, T samples.

    engine: engine name; t (T,) s; com (T, 3) m (eq. 2); heading (T,) rad, yaw of the CoM frame's x
    axis (toward the head), continuous; box_half_extents (T, 3) m (eq. 6, along the CoM frame's axes);
    contacts (T, N) bool (eq. 7 for the kinematic engine; the ROM estimate for mujoco too);
    realtime_factor: simulated time / wall time.

    Optional: links (T, 3, N) world link origins (for figures, not written to sim.json); box_center
    (T, 3) box centre in CoM-frame coordinates; joints_q (T, n) joint angles; physics_contacts (T, N)
    bool (engine's own contact); grf (T, N) vertical ground force per link, N; collisions (T,) int
    robot-obstacle contacts; metrics: any extra numbers; source: what was run (gait name, plan file);
    start_pose (x, y, yaw); outcome: a plan replay's score against the plan's goal and corridor
    (planning.outcome.replay_outcome), None for a gait run.
    """

    engine: str
    t: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    box_half_extents: np.ndarray
    contacts: np.ndarray
    realtime_factor: float
    links: np.ndarray | None = None
    box_center: np.ndarray | None = None
    joints_q: np.ndarray | None = None
    physics_contacts: np.ndarray | None = None
    grf: np.ndarray | None = None
    collisions: np.ndarray | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    start_pose: tuple[float, float, float] | None = None
    outcome: dict[str, Any] | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def summary(self) -> dict[str, Any]:
        """A few headline numbers: CoM displacement, distance, heading change, max box extents."""
        d = self.com[-1, :2] - self.com[0, :2]
        h0 = float(self.heading[0])
        ax = np.array([np.cos(h0), np.sin(h0)])
        lat = np.array([-np.sin(h0), np.cos(h0)])
        return {
            "duration_s": self.duration,
            "com_displacement_m": [float(d[0]), float(d[1])],
            "distance_m": float(np.hypot(*d)),
            "forward_m": float(d @ ax),
            "lateral_m": float(d @ lat),
            "turn_rad": float(self.heading[-1] - h0),
            "max_box_half_extents_m": np.max(self.box_half_extents, axis=0).tolist(),
            "mean_contacts": float(np.mean(np.sum(self.contacts, axis=1))),
        }

    def to_json_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "engine": self.engine,
            "source": self.source,
            "start_pose": list(self.start_pose) if self.start_pose is not None else None,
            "realtime_factor": float(self.realtime_factor),
            "summary": self.summary(),
            "t": self.t,
            "com": self.com,
            "heading": self.heading,
            "box_half_extents": self.box_half_extents,
            "contacts": np.asarray(self.contacts, bool),
        }
        for name in ("box_center", "joints_q", "physics_contacts", "grf", "collisions"):
            v = getattr(self, name)
            if v is not None:
                out[name] = np.asarray(v)
        if self.metrics:
            out["metrics"] = self.metrics
        if self.outcome is not None:
            out["outcome"] = self.outcome
        return out


def write_sim_json(path: str | Path, result: SimResult) -> Path:
    """Write ``sim.json`` atomically (compact numbers: one sample per list entry)."""
    return write_json(path, result.to_json_dict(), indent=None)


def read_sim_json(path: str | Path) -> SimResult:
    """Read a ``sim.json`` back (links are not stored)."""
    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
        opt = {k: np.asarray(d[k]) for k in ("box_center", "joints_q", "physics_contacts", "grf", "collisions") if k in d}
        return SimResult(
            engine=d["engine"],
            t=np.asarray(d["t"], float),
            com=np.asarray(d["com"], float),
            heading=np.asarray(d["heading"], float),
            box_half_extents=np.asarray(d["box_half_extents"], float),
            contacts=np.asarray(d["contacts"], bool),
            realtime_factor=float(d["realtime_factor"]),
            metrics=d.get("metrics", {}),
            source=d.get("source", ""),
            start_pose=tuple(d["start_pose"]) if d.get("start_pose") else None,
            outcome=d.get("outcome"),
            **opt,
        )
    except FileNotFoundError:
        raise InvalidInput(f"{p}: sim file not found") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InvalidInput(f"{p}: not a valid sim.json: {exc}") from None
