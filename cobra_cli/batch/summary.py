"""summary.json of a batch: counts by status, success rate, medians, and the same per map family.

A map succeeds when its plan ends in a success status: ``reached`` (the gait stage brought the CoM to
the goal) by default, or the requested stage when the batch ran ``--until path`` / ``--until corridor``.
With the full pipeline a success *within the corridor* is also counted: reached with
``corridor_violation_max_m`` exactly 0 (the box never left the corridor), the issue-7 criterion.
The family of a map is read from its name (``clutter-moderate-s0007`` -> ``clutter-moderate``, see
:func:`cobra_cli.world.generate.family_of`).
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Sequence
from typing import Any

from cobra_cli.batch.runner import Row
from cobra_cli.world.generate import family_of

MEDIAN_FIELDS = (
    "final_distance_m",
    "corridor_violation_max_m",
    "traverse_time_s",
    "plan_wall_s",
    "nmpc_solve_ms_median",
)


def success_statuses(until: str | None) -> tuple[str, ...]:
    """Statuses that count as success for a batch run with ``--until until`` (None: the full pipeline)."""
    if until in ("path", "corridor"):
        return (until,)
    return ("reached",)


def has_corridor_criterion(ok: tuple[str, ...]) -> bool:
    """Whether the success statuses are those of the full pipeline (a gait that can leave the corridor)."""
    return ok == success_statuses(None)


def within_corridor(row: Row, ok: tuple[str, ...]) -> bool:
    """A success whose box never left the corridor (violation reported and 0)."""
    return row.status in ok and row.corridor_violation_max_m is not None and row.corridor_violation_max_m <= 0.0


def _median(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(statistics.median(vals)) if vals else None


def _group(rows: Sequence[Row], ok: tuple[str, ...]) -> dict[str, Any]:
    n = len(rows)
    k = sum(r.status in ok for r in rows)
    viol = [r.corridor_violation_max_m for r in rows if r.corridor_violation_max_m is not None]
    return {
        "maps": n,
        "counts": dict(sorted(Counter(r.status for r in rows).items())),
        "successes": k,
        "success_rate": (k / n) if n else None,
        **({} if not has_corridor_criterion(ok) else {
            "successes_within_corridor": (kc := sum(within_corridor(r, ok) for r in rows)),
            "success_rate_within_corridor": (kc / n) if n else None,
        }),
        "corridor_violations": sum(v > 0 for v in viol),
        "corridor_violation_reported": len(viol),
        "medians": {f: _median([getattr(r, f) for r in rows]) for f in MEDIAN_FIELDS},
    }


def family(row: Row) -> str:
    return family_of(row.map_name or row.map)


def summarize(rows: Sequence[Row], until: str | None = None, **info: Any) -> dict[str, Any]:
    """The summary.json content; ``info`` (options, wall time) is stored under ``batch``."""
    ok = success_statuses(until)
    fams: dict[str, list[Row]] = {}
    for r in sorted(rows, key=lambda r: r.map):
        fams.setdefault(family(r), []).append(r)
    out: dict[str, Any] = {"format": "cobra-batch-summary/1", "success_statuses": list(ok)}
    out.update(_group(rows, ok))
    out["by_family"] = {f: _group(rs, ok) for f, rs in sorted(fams.items())}
    out["batch"] = dict(info)
    return out


__all__ = ["MEDIAN_FIELDS", "family", "has_corridor_criterion", "success_statuses", "summarize",
           "within_corridor"]
