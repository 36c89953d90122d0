"""Plain data of a loaded map (the first stage's output). Produced by :mod:`cobra_cli.world.mapfile`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from shapely.geometry.base import BaseGeometry


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: its kind as written in the map, its parameters, and its exact shapely geometry
    (a Polygon; circles are exact in ``params`` and buffered finely in ``geometry``)."""

    kind: Literal["polygon", "circle", "box"]
    params: dict
    geometry: BaseGeometry
    line: int | None = None  # line in the map file, for messages


@dataclass(frozen=True)
class World:
    """A validated map.

    bounds: (xmin, ymin, xmax, ymax) metres; start: (x, y, yaw) CoM and heading of the straight body;
    goal: (x, y); goal_heading: optional rad; corridor: optional prescribed list of convex polygons,
    each an (K, 2) array of vertices.
    """

    name: str
    file: str
    bounds: tuple[float, float, float, float]
    start: tuple[float, float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    obstacles: tuple[Obstacle, ...] = ()
    goal_heading: float | None = None
    corridor: tuple[np.ndarray, ...] | None = None

    @property
    def obstacle_union(self) -> BaseGeometry:
        from shapely.ops import unary_union

        return unary_union([o.geometry for o in self.obstacles])
