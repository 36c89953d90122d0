"""summary.json of a batch: counts by status, success rate with a 95 % interval, medians, and the same
per map family.

``maps`` counts distinct maps, ``runs`` the rows (``repeats`` runs per map with ``--repeats``); rates are
successes / runs. The interval (``success_rate_ci95``, ``success_rate_within_corridor_ci95``: [lo, hi])
treats the runs of one map as related: see :func:`rate_ci95`.

A map succeeds when its plan ends in a success status: ``reached`` (the gait stage brought the CoM to
the goal) by default, or the requested stage when the batch ran ``--until path`` / ``--until corridor``.
With the full pipeline a success *within the corridor* is also counted: reached with
``corridor_violation_max_m`` exactly 0 (the box never left the corridor), the success criterion.
The family of a map is read from its name (``clutter-moderate-s0007`` -> ``clutter-moderate``, see
:func:`cobra_cli.world.generate.family_of`).
"""

from __future__ import annotations

import math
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


def wilson_ci95(successes: int, n: int) -> list[float] | None:
    """Wilson score interval (95 %, z = 1.96) of ``successes`` of ``n`` independent trials."""
    if n <= 0:
        return None
    z = 1.959963984540054
    p = successes / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the rounding of mid -/+ half may step past p at p = 0 or 1
    return [min(max(0.0, mid - half), p), max(min(1.0, mid + half), p)]


def rate_ci95(
    successes: Sequence[int], runs: Sequence[int], resamples: int = 2000, seed: int = 0
) -> list[float] | None:
    """95 % interval of the success rate sum(successes) / sum(runs) over maps, map i having succeeded in
    ``successes[i]`` of its ``runs[i]`` runs.

    The runs of one map are related (a hard map tends to fail on every jittered start), so they are not
    counted as independent trials: the interval is a cluster bootstrap over maps — ``resamples`` times,
    draw as many maps as there are with replacement, each with all its runs, and take the rate of the
    draw; the interval is the 2.5 and 97.5 percentiles of those rates (numpy default_rng(``seed``), so a
    summary repeats exactly). The percentile interval is widened where needed to contain the rate itself
    (possible only for very skewed resample distributions). It is [1, 1] when every run succeeded, and is
    optimistic for very few maps (it sees only the spread among the maps it has).

    With one map there is no spread among maps to resample: the interval is then Wilson's for that map's
    runs as independent trials (effective n = its runs), i.e. how often this map succeeds from a jittered
    start, not how often the planner succeeds on maps like it. None when there are no runs.
    """
    import numpy as np

    s = np.asarray(successes, dtype=float)
    n = np.asarray(runs, dtype=float)
    if len(s) == 0 or n.sum() <= 0:
        return None
    rate = float(s.sum() / n.sum())
    if len(s) == 1:
        return wilson_ci95(int(s[0]), int(n[0]))
    idx = np.random.default_rng(seed).integers(0, len(s), size=(int(resamples), len(s)))
    rates = s[idx].sum(axis=1) / n[idx].sum(axis=1)
    lo, hi = (float(v) for v in np.quantile(rates, [0.025, 0.975]))
    return [min(lo, rate), max(hi, rate)]


def _median(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(statistics.median(vals)) if vals else None


def _per_map(rows: Sequence[Row], hit: Any) -> tuple[list[int], list[int]]:
    """(successes, runs) per map, maps in name order; ``hit(row)`` says whether a run succeeded."""
    by_map: dict[str, list[Row]] = {}
    for r in rows:
        by_map.setdefault(r.map, []).append(r)
    names = sorted(by_map)
    return [sum(bool(hit(r)) for r in by_map[m]) for m in names], [len(by_map[m]) for m in names]


def _group(rows: Sequence[Row], ok: tuple[str, ...], resamples: int, seed: int) -> dict[str, Any]:
    n = len(rows)
    k = sum(r.status in ok for r in rows)
    viol = [r.corridor_violation_max_m for r in rows if r.corridor_violation_max_m is not None]
    succ, runs = _per_map(rows, lambda r: r.status in ok)
    out: dict[str, Any] = {
        "maps": len(runs),
        "runs": n,
        "repeats": max(runs) if runs else 0,
        "counts": dict(sorted(Counter(r.status for r in rows).items())),
        "successes": k,
        "success_rate": (k / n) if n else None,
        "success_rate_ci95": rate_ci95(succ, runs, resamples, seed),
    }
    if has_corridor_criterion(ok):
        succ_c, _ = _per_map(rows, lambda r: within_corridor(r, ok))
        kc = sum(succ_c)
        out.update(
            successes_within_corridor=kc,
            success_rate_within_corridor=(kc / n) if n else None,
            success_rate_within_corridor_ci95=rate_ci95(succ_c, runs, resamples, seed),
        )
    return {
        **out,
        "corridor_violations": sum(v > 0 for v in viol),
        "corridor_violation_reported": len(viol),
        "medians": {f: _median([getattr(r, f) for r in rows]) for f in MEDIAN_FIELDS},
        # over the successful runs only (a failed run's traverse time is the loop's time limit)
        "medians_success": {f: _median([getattr(r, f) for r in rows if r.status in ok]) for f in MEDIAN_FIELDS},
    }


def family(row: Row) -> str:
    return family_of(row.map_name or row.map)


def plan_wall_times(rows: Sequence[Row]) -> dict[str, list[float]]:
    """{family: the runs' plan_wall_s (runs without one left out)}, as batch.png draws them."""
    out: dict[str, list[float]] = {}
    for r in sorted(rows, key=lambda r: (r.map, r.run)):
        if r.plan_wall_s is not None:
            out.setdefault(family(r), []).append(r.plan_wall_s)
    return out


def summarize(
    rows: Sequence[Row],
    until: str | None = None,
    *,
    resamples: int = 2000,
    seed: int = 0,
    **info: Any,
) -> dict[str, Any]:
    """The summary.json content; ``resamples`` and ``seed`` are the bootstrap's (:func:`rate_ci95`);
    ``info`` (options, wall time) is stored under ``batch``."""
    ok = success_statuses(until)
    fams: dict[str, list[Row]] = {}
    for r in sorted(rows, key=lambda r: (r.map, r.run)):
        fams.setdefault(family(r), []).append(r)
    out: dict[str, Any] = {"format": "cobra-batch-summary/1", "success_statuses": list(ok)}
    out.update(_group(rows, ok, resamples, seed))
    out["by_family"] = {f: _group(rs, ok, resamples, seed) for f, rs in sorted(fams.items())}
    if out["repeats"] > 1:  # the maps as written alone (what a batch without --repeats reports)
        first = _group([r for r in rows if r.run == 0], ok, resamples, seed)
        out["run0"] = {k: v for k, v in first.items() if k != "repeats"}
    out["interval"] = {"method": "cluster bootstrap over maps (one map: Wilson over its runs)",
                       "level": 0.95, "resamples": resamples, "seed": seed}
    out["batch"] = dict(info)
    return out


__all__ = ["MEDIAN_FIELDS", "family", "has_corridor_criterion", "plan_wall_times", "rate_ci95", "success_statuses", "summarize",
           "wilson_ci95", "within_corridor"]
