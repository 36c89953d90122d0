"""Typed planning settings (``configs/planning.yaml``)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput


@dataclass(frozen=True)
class PlanningSettings:
    """Tunables of the path planners and the safety corridor; meanings in configs/planning.yaml."""

    clearance_m: float = 0.10
    grid_resolution_m: float = 0.02
    max_grid_cells: int = 4_000_000
    astar_coarse_factor: int = 4
    astar_band_cells: int = 2
    astar_preferred_clearance_m: float = 0.0
    astar_clearance_weight: float = 0.0
    gait_fallback_paths: tuple[tuple[float, float], ...] = ()
    gait_fallback_violation_m: float = 0.01
    ompl_time_limit_s: float = 1.0
    ompl_cost_threshold_factor: float = 1.05
    ompl_check_resolution: float = 0.002
    ompl_max_iterations: int = 20000
    shortcut_passes: int = 3
    corridor_max_segment_m: float = 1.0
    corridor_box_margin_m: float = 2.0
    corridor_keep_radius_m: float = 0.02
    corridor_circle_sides: int = 64
    corridor_contain_start_body: bool = True
    corridor_goal_headings: int = 72
    corridor_native: bool = True

    def __post_init__(self) -> None:
        positive = (
            "grid_resolution_m",
            "ompl_time_limit_s",
            "ompl_check_resolution",
            "corridor_max_segment_m",
            "corridor_box_margin_m",
            "corridor_keep_radius_m",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise InvalidInput(f"planning settings: {name}: must be > 0, got {getattr(self, name)!r}")
        if self.clearance_m < 0:
            raise InvalidInput(f"planning settings: clearance_m: must be >= 0, got {self.clearance_m!r}")
        if self.ompl_cost_threshold_factor < 1:
            raise InvalidInput("planning settings: ompl_cost_threshold_factor: must be >= 1")
        if self.astar_coarse_factor < 0 or self.astar_coarse_factor == 1:
            raise InvalidInput("planning settings: astar_coarse_factor: must be 0 (exact A*) or >= 2")
        if self.astar_preferred_clearance_m < 0 or self.astar_clearance_weight < 0:
            raise InvalidInput("planning settings: astar_preferred_clearance_m and astar_clearance_weight: must be >= 0")
        if any(p < 0 or w < 0 for p, w in self.gait_fallback_paths) or self.gait_fallback_violation_m < 0:
            raise InvalidInput("planning settings: gait_fallback_paths (preferred clearance, weight) and "
                               "gait_fallback_violation_m: must be >= 0")
        if self.corridor_goal_headings < 0:
            raise InvalidInput("planning settings: corridor_goal_headings: must be >= 0 (0 = off)")
        if self.corridor_circle_sides < 8:
            raise InvalidInput("planning settings: corridor_circle_sides: must be >= 8")
        if self.ompl_max_iterations < 1 or self.max_grid_cells < 4 or self.shortcut_passes < 0 or self.astar_band_cells < 1:
            raise InvalidInput("planning settings: max_grid_cells must be >= 4, shortcut_passes >= 0")


def load_planning_settings(path: str | os.PathLike[str] | None = None) -> PlanningSettings:
    """Settings from ``configs/planning.yaml`` or from ``--config FILE`` (section ``planning`` or the file)."""
    return load_settings(PlanningSettings, "planning", path)
