"""Typed lattice-planner settings (``configs/lattice.yaml``)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput


@dataclass(frozen=True)
class LatticeSettings:
    """Tunables of the primitive table, the footprint collision check and the search; meanings in
    configs/lattice.yaml."""

    gaits: tuple[str, ...] = ("forward", "backward", "sidewind-left", "sidewind-right", "turn-left", "turn-right",
                              "compact")
    reduced_gaits: tuple[str, ...] = ("turn-left", "turn-right", "sidewind-left", "sidewind-right")
    reduced_amplitudes: tuple[float, ...] = (0.5,)
    switch_settle_s: float = 0.5
    multi_cycle_min_m: float = 0.15
    multi_cycle_extra: tuple[int, ...] = ()
    warmup_cycles: int = 3
    footprint_sample_step_m: float = 0.03
    footprint_simplify_m: float = 0.01
    margin_m: float = 0.02
    collision: str = "hybrid"
    sdf_resolution_m: float = 0.02
    xy_bin_m: float = 0.1
    heading_bins: int = 16
    refine_heading_bins: int = 0
    refine_xy_bin_m: float = 1e9
    closed_set_gait: bool = False
    shot_range_m: float = 0.0
    goal_heading_tolerance_rad: float = 0.3
    heuristic_resolution_m: float = 0.05
    heuristic_weight: float = 1.0
    body_heuristic: bool = False
    body_heuristic_resolution_m: float = 0.1
    body_heuristic_headings: int = 16
    body_heuristic_slack_m: float = 0.03
    body_heuristic_weight: float = 1.5
    max_expansions: int = 60000
    time_budget_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("footprint_simplify_m", "footprint_sample_step_m", "sdf_resolution_m", "xy_bin_m", "heuristic_resolution_m",
                     "time_budget_s", "goal_heading_tolerance_rad", "body_heuristic_resolution_m",
                     "refine_xy_bin_m"):
            if getattr(self, name) <= 0:
                raise InvalidInput(f"lattice settings: {name}: must be > 0, got {getattr(self, name)!r}")
        if self.switch_settle_s < 0:
            raise InvalidInput(f"lattice settings: switch_settle_s: must be >= 0, got {self.switch_settle_s!r}")
        if self.margin_m < 0:
            raise InvalidInput(f"lattice settings: margin_m: must be >= 0, got {self.margin_m!r}")
        if not self.gaits:
            raise InvalidInput("lattice settings: gaits: at least one gait is needed")
        if any(not 0 < a < 1 for a in self.reduced_amplitudes):
            raise InvalidInput("lattice settings: reduced_amplitudes: each must be in (0, 1)")
        if self.collision not in ("shapely", "sdf", "hybrid"):
            raise InvalidInput(f"lattice settings: collision: 'shapely', 'sdf' or 'hybrid', got {self.collision!r}")
        if self.heading_bins < 4 or self.max_expansions < 1 or self.warmup_cycles < 1:
            raise InvalidInput("lattice settings: heading_bins must be >= 4, max_expansions and warmup_cycles >= 1")
        if self.body_heuristic_headings < 2 or self.body_heuristic_slack_m < 0:
            raise InvalidInput("lattice settings: body_heuristic_headings must be >= 2, body_heuristic_slack_m >= 0")
        if self.heuristic_weight < 1 or self.body_heuristic_weight < 1:
            raise InvalidInput("lattice settings: heuristic_weight, body_heuristic_weight: must be >= 1")


def load_lattice_settings(path: str | os.PathLike[str] | None = None) -> LatticeSettings:
    """Settings from ``configs/lattice.yaml`` or from ``--config FILE`` (section ``lattice`` or the file)."""
    return load_settings(LatticeSettings, "lattice", path)
