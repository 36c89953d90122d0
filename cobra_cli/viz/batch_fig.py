"""Figure of a batch: success rate and plan wall time by map family."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any


def _yerr(rate: float, ci: list[float] | None) -> list[list[float]]:
    lo, hi = ci if ci else (rate, rate)
    return [[max(rate - lo, 0.0)], [max(hi - rate, 0.0)]]


def batch_figure(summary: dict[str, Any], plan_wall_s: dict[str, Sequence[float]]) -> Any:
    """Two panels: success rate per family (bars, with successes/runs; with the full pipeline the
    successes whose box never left the corridor as a darker bar inside; error bars: the 95 % intervals)
    from ``summary`` (the summary.json content: ``success_statuses`` and ``by_family``), and the plan
    wall times ``plan_wall_s`` ({family: [s, ...]}, one dot per run with a value, median as a bar).
    Returns a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ok = tuple(summary["success_statuses"])
    by_fam = summary["by_family"]
    names = sorted(by_fam)
    x = list(range(len(names)))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(max(7.0, 1.6 * len(names) + 4), 4.0))
    runs_of = {f: by_fam[f]["runs"] for f in names}
    rates = [by_fam[f]["successes"] / runs_of[f] for f in names]
    ax1.bar(x, rates, color="tab:green", label=f"status {' or '.join(ok)}")
    for i, f in enumerate(names):
        k = by_fam[f]["successes"]
        ci = by_fam[f].get("success_rate_ci95")
        ax1.errorbar(i + 0.3, rates[i], yerr=_yerr(rates[i], ci), fmt="none", ecolor="k", capsize=3, lw=1)
        top = max(rates[i], ci[1]) if ci else rates[i]
        ax1.annotate(f"{k}/{runs_of[f]}", (i + 0.3, top), ha="center", va="bottom", fontsize=8)
    if names and all("successes_within_corridor" in by_fam[f] for f in names):  # the full pipeline's criterion
        inside = [by_fam[f]["successes_within_corridor"] for f in names]
        ax1.bar(x, [k / runs_of[f] for k, f in zip(inside, names, strict=True)], width=0.5,
                color="darkgreen", label="reached, box inside the corridor throughout")
        for i, f in enumerate(names):
            rate_in = inside[i] / runs_of[f]
            ci = by_fam[f].get("success_rate_within_corridor_ci95")
            ax1.errorbar(i, rate_in, yerr=_yerr(rate_in, ci), fmt="none", ecolor="0.6", capsize=3, lw=1)
            low = rate_in > 0.1  # the count inside its bar, else just above the axis
            ax1.annotate(f"{inside[i]}/{runs_of[f]}", (i - 0.1, rate_in if low else 0.0), ha="center",
                         va="top" if low else "bottom", fontsize=8, color="white" if low else "k")
    ax1.plot([], [], color="k", lw=1, label="95 % interval (bootstrap over maps)")
    ax1.legend(fontsize=7, loc="upper left")
    ax1.set_ylim(0, 1.45)
    ax1.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax1.set_ylabel(f"success rate (status {' or '.join(ok)})")
    runs = max(runs_of.values(), default=0)
    maps = max((by_fam[f]["maps"] for f in names), default=0)
    ax1.set_title("success by map family (successes/runs)" if runs > maps else "success by map family")
    for i, f in enumerate(names):
        vals = [v for v in plan_wall_s.get(f, ()) if v is not None]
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
