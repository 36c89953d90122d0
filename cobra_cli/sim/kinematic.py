"""Settings of `cobra simulate` / `cobra gaits` (configs/sim.yaml) and the obstacle check of the engines
that do not simulate obstacles (:func:`link_collisions`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobra_cli.config import load_settings


@dataclass(frozen=True)
class SimSettings:
    """``configs/sim.yaml``."""

    snapshots: int = 6
    gait_warmup_cycles: int = 3
    max_duration_s: float = 3600.0


def load_sim_settings(path=None) -> SimSettings:
    return load_settings(SimSettings, "sim", path)


def link_collisions(world, P: np.ndarray, radius: float) -> np.ndarray:
    """(T,) number of links whose capsule centre is within ``radius`` of an obstacle."""
    from shapely import points
    from shapely.prepared import prep

    geom = world.obstacle_union
    if geom.is_empty:
        return np.zeros(P.shape[0], int)
    g = prep(geom.buffer(radius))
    pts = points(P[:, 0, :].ravel(), P[:, 1, :].ravel())
    hit = np.array([g.contains(p) for p in pts], bool).reshape(P.shape[0], P.shape[2])
    return hit.sum(axis=1)
