"""Figure of a batch: success rate and plan wall time by map family."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

from cobra_cli.batch.runner import Row
from cobra_cli.batch.summary import (
    family,
    has_corridor_criterion,
    success_statuses,
    summarize,
    within_corridor,
)


def _yerr(rate: float, ci: list[float] | None) -> list[list[float]]:
    lo, hi = ci if ci else (rate, rate)
    return [[max(rate - lo, 0.0)], [max(hi - rate, 0.0)]]


def batch_figure(rows: Sequence[Row], until: str | None = None, summary: dict[str, Any] | None = None) -> Any:
    """Two panels: success rate per family (bars, with successes/runs; with the full pipeline the
    successes whose box never left the corridor as a darker bar inside; error bars: the 95 % intervals
    of ``summary``'s ``by_family``, computed from the rows when not given) and plan_wall_s per family
    (one dot per run with a value, median as a bar). Returns a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ok = success_statuses(until)
    by_fam = (summary or summarize(rows, until))["by_family"]
    fams: dict[str, list[Row]] = {}
    for r in sorted(rows, key=lambda r: r.map):
        fams.setdefault(family(r), []).append(r)
    names = sorted(fams)
    x = list(range(len(names)))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(max(7.0, 1.6 * len(names) + 4), 4.0))
    rates = [sum(r.status in ok for r in fams[f]) / len(fams[f]) for f in names]
    ax1.bar(x, rates, color="tab:green", label=f"status {' or '.join(ok)}")
    for i, f in enumerate(names):
        k = sum(r.status in ok for r in fams[f])
        ci = by_fam[f].get("success_rate_ci95")
        ax1.errorbar(i + 0.3, rates[i], yerr=_yerr(rates[i], ci), fmt="none", ecolor="k", capsize=3, lw=1)
        top = max(rates[i], ci[1]) if ci else rates[i]
        ax1.annotate(f"{k}/{len(fams[f])}", (i + 0.3, top), ha="center", va="bottom", fontsize=8)
    if has_corridor_criterion(ok):
        inside = [sum(within_corridor(r, ok) for r in fams[f]) for f in names]
        ax1.bar(x, [k / len(fams[f]) for k, f in zip(inside, names, strict=True)], width=0.5,
                color="darkgreen", label="reached, box inside the corridor throughout")
        for i, f in enumerate(names):
            rate_in = inside[i] / len(fams[f])
            ci = by_fam[f].get("success_rate_within_corridor_ci95")
            ax1.errorbar(i, rate_in, yerr=_yerr(rate_in, ci), fmt="none", ecolor="0.6", capsize=3, lw=1)
            low = rate_in > 0.1  # the count inside its bar, else just above the axis
            ax1.annotate(f"{inside[i]}/{len(fams[f])}", (i - 0.1, rate_in if low else 0.0), ha="center",
                         va="top" if low else "bottom", fontsize=8, color="white" if low else "k")
    ax1.plot([], [], color="k", lw=1, label="95 % interval (bootstrap over maps)")
    ax1.legend(fontsize=7, loc="upper left")
    ax1.set_ylim(0, 1.45)
    ax1.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax1.set_ylabel(f"success rate (status {' or '.join(ok)})")
    runs = max((len(v) for v in fams.values()), default=0)
    maps = max((len({r.map for r in v}) for v in fams.values()), default=0)
    ax1.set_title("success by map family (successes/runs)" if runs > maps else "success by map family")
    for i, f in enumerate(names):
        vals = [r.plan_wall_s for r in fams[f] if r.plan_wall_s is not None]
        if vals:
            ax2.scatter([i] * len(vals), vals, s=12, color="tab:blue", alpha=0.7)
            med = statistics.median(vals)
            ax2.hlines(med, i - 0.3, i + 0.3, color="k", lw=2)
    ax2.set_ylabel("plan wall time, s")
    ax2.set_title("plan time by map family (bar: median)")
    ax2.set_ylim(bottom=0)
    for ax in (ax1, ax2):
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


__all__ = ["batch_figure"]
