"""Batch benchmark: generated clutter maps of moderate difficulty from the held-out seeds
(``configs/generate.yaml`` ``seeds.held_out``, never used for tuning), every map run ``repeats`` times
(run 0 as written, the others from a jittered start, ``cobra batch --repeats``).

Success is a statistic: each rate comes with its 95 % interval (cluster bootstrap over maps,
cobra_cli.batch.summary.rate_ci95), and a target counts as met only when the interval's lower end
reaches it. Targets: success rate (reached with the box inside the corridor throughout) >= 0.9; the
deterministic results.csv columns identical between --workers 1, --workers 2 (and a Dask LocalCluster
in the full run); 2 workers take <= 0.65 x the wall time of 1 worker on this 2-core machine.

Scaling is timed on a separate set of batches (run 0 of the maps, no repeats; in the quick run only up to
the corridor stage, see COBRA_BENCH_BATCH_SCALING_UNTIL) in the order 1, 2, 2, 1 workers, so that neither worker count always runs first on a machine whose load
drifts; both ratios (the 2-worker batch after / before its 1-worker partner) and their median are
reported.

Environment knobs: COBRA_BENCH_BATCH_MAPS (default 50; `make bench` 4, `make bench-batch` 50),
COBRA_BENCH_BATCH_REPEATS (default 3 from 20 maps on, else 2), COBRA_BENCH_BATCH_WORKERS (workers of the
statistics batch, default 2), COBRA_BENCH_BATCH_SCALING_MAPS (default: all maps; 0 skips the scaling
runs), COBRA_BENCH_BATCH_SCALING_UNTIL (`--until` of the scaling batches, "full" for the whole pipeline;
default: the statistics batch's from 20 maps on, else "corridor", so that the quick `make bench` stays
within minutes: its scaling then times the path and corridor stages and the interpreter starts, not the
closed loop), COBRA_BENCH_BATCH_UNTIL (passed to `cobra plan --until`; default the full
pipeline), COBRA_BENCH_BATCH_DASK=0/1 (default: on from 20 maps on), COBRA_BENCH_BATCH_TIMEOUT (s per
map), COBRA_BENCH_BATCH_OUT (keep the outputs there); BENCH_QUICK=1: 4 maps, --until path, no Dask run.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from cobra_cli.world.mapfile import load_world_settings

TITLE = "batch: held-out generated clutter maps (moderate), cobra batch --repeats; scaling 1/2 workers"
NOTES = (
    "Rates are successes / runs with their 95 % interval (cluster bootstrap over maps: the runs of one map\n"
    "are related); `met` needs the interval's lower end at the target. Wall time of each whole batch (one\n"
    "`cobra plan` subprocess per run, interpreter start included; map generation excluded), scaling batches\n"
    "in the order 1, 2, 2, 1 workers (quick run: up to the corridor stage, column until); ratio = 2-worker\n"
    "time / 1-worker time of each pair, on a machine shared with other work. identical_results compares\n"
    "results.csv without its timing columns."
)
TARGET_SUCCESS = 0.9
TARGET_RATIO = 0.65
SCALING_ORDER = (1, 2, 2, 1)


def _env_int(name: str, default: int) -> int:
    v = os.environ.get(name)
    return int(v) if v not in (None, "") else default


def held_out_seeds(n: int) -> list[int]:
    from cobra_cli.world.generate import load_generate_settings

    seeds = list(load_generate_settings().seeds.seeds("held_out"))
    if n > len(seeds):
        raise ValueError(f"COBRA_BENCH_BATCH_MAPS={n}: only {len(seeds)} held-out seeds in configs/generate.yaml")
    return seeds[:n]


def _generate(folder: Path, seeds: list[int]) -> None:
    from cobra_cli.world.generate import generate_map, load_generate_settings

    folder.mkdir(parents=True, exist_ok=True)
    for seed in seeds:
        gm = generate_map("clutter", seed, difficulty="moderate", settings=load_generate_settings(), world_settings=load_world_settings())
        (folder / f"{gm.name}.yaml").write_text(gm.text)


def _batch(maps: Path, out: Path, until: str | None, timeout: float | None, **kw: Any) -> tuple[float, Any]:
    from cobra_cli.batch.evaluate import PlanOptions, run_batch

    args = PlanOptions(until=until).args()
    t0 = time.perf_counter()
    res = run_batch(
        [str(maps / "*.yaml")], out, args=args, until=until, timeout_s=timeout, progress=False, **kw
    )
    return time.perf_counter() - t0, res


def run() -> dict[str, Any]:
    from cobra_cli.batch.results import deterministic_columns, read_results

    quick = os.environ.get("BENCH_QUICK") == "1"
    n = _env_int("COBRA_BENCH_BATCH_MAPS", 4 if quick else 50)
    big = n >= 20
    repeats = _env_int("COBRA_BENCH_BATCH_REPEATS", 3 if big else 2)
    workers = _env_int("COBRA_BENCH_BATCH_WORKERS", 2)
    n_scaling = min(n, _env_int("COBRA_BENCH_BATCH_SCALING_MAPS", n))
    until = os.environ.get("COBRA_BENCH_BATCH_UNTIL") or ("path" if quick else None)
    scaling_until = os.environ.get("COBRA_BENCH_BATCH_SCALING_UNTIL") or (until if big or quick else "corridor")
    if scaling_until == "full":
        scaling_until = None
    with_dask = os.environ.get("COBRA_BENCH_BATCH_DASK", "1" if big and not quick else "0") != "0"
    keep = os.environ.get("COBRA_BENCH_BATCH_OUT")
    timeout = float(os.environ["COBRA_BENCH_BATCH_TIMEOUT"]) if os.environ.get("COBRA_BENCH_BATCH_TIMEOUT") else None
    seeds = held_out_seeds(n)
    with tempfile.TemporaryDirectory(prefix="cobra-bench-batch-") as tmp:
        root = Path(keep) if keep else Path(tmp)
        maps = root / "maps"
        _generate(maps, seeds)
        t_stats, stats = _batch(maps, root / "stats", until, timeout, workers=workers, repeats=repeats)
        stats_rows = read_results(stats.results_csv)
        times: dict[int, list[float]] = {1: [], 2: []}
        same = True
        t_dask = None
        if n_scaling:
            scale_maps = root / "scaling-maps"
            _generate(scale_maps, seeds[:n_scaling])
            first = None
            for i, w in enumerate(SCALING_ORDER):
                t, res = _batch(scale_maps, root / f"scaling-{i}-w{w}", scaling_until, timeout, workers=w)
                times[w].append(t)
                cols = deterministic_columns(read_results(res.results_csv))
                first = cols if first is None else first
                same = same and cols == first
            # run 0 of the statistics batch is the same plan as the scaling batches' rows
            names = {r["map"] for r in read_results(res.results_csv)}
            run0 = [r for r in stats_rows if r["run"] == "0" and r["map"] in names]
            if scaling_until == until:
                same = same and deterministic_columns(run0) == first
            if with_dask:
                from dask.distributed import Client, LocalCluster

                with (
                    LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cl,
                    Client(cl) as client,
                ):
                    t_dask, rd = _batch(scale_maps, root / "dask", scaling_until, timeout, scheduler=client)
                same = same and deterministic_columns(read_results(rd.results_csv)) == first
    return rows(stats.summary, until, times, same, t_dask, with_dask, t_stats, n_scaling, scaling_until,
                scaling_until == until)


def _blank(v: Any) -> Any:
    return "" if v is None else v


def _ci(ci: list[float] | None) -> str:
    return f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else ""


def scaling_ratios(times: dict[int, list[float]]) -> list[float]:
    """2-worker / 1-worker time of each pair of the order 1, 2, 2, 1: (t[1] / t[0], t[2] / t[3])."""
    # the 1st 1-worker batch with the 1st 2-worker one, the 2nd with the 2nd
    pairs = list(zip(times.get(1, []), times.get(2, []), strict=False))
    return [t2 / t1 for t1, t2 in pairs if t1 > 0]


def rows(
    s: dict[str, Any],
    until: str | None,
    times: dict[int, list[float]],
    same: bool,
    t_dask: float | None,
    with_dask: bool,
    t_stats: float | None = None,
    n_scaling: int = 0,
    scaling_until: str | None = None,
    compared_run0: bool = True,
) -> dict[str, Any]:
    """The benchmark's table from the statistics batch's summary ``s`` (cobra_cli.batch.summary) and the
    wall times of the scaling batches (``times[workers]``, in the order they ran)."""
    med = s["medians"]
    # the success: a run that succeeds with zero corridor violation (full pipeline); with
    # --until path|corridor there is no gait to leave the corridor, so the status alone counts
    inside = "success_rate_within_corridor" in s
    key = "success_rate_within_corridor" if inside else "success_rate"
    rate, ci = s[key], s[key + "_ci95"]
    r0 = s.get("run0", s)
    ratios = scaling_ratios(times)
    ratio = statistics.median(ratios) if ratios else None
    violations = s["corridor_violations"]
    return {
        "batch/success_rate": {
            "value": rate,
            "ci95": _ci(ci),
            "target": f">= {TARGET_SUCCESS}",
            "met": ci is not None and ci[0] >= TARGET_SUCCESS,
            "maps": s["maps"],
            "runs": s["runs"],
            "success_status": "/".join(s["success_statuses"]) + (" with violation 0" if inside else ""),
            "counts": ", ".join(f"{k} {v}" for k, v in s["counts"].items()),
        },
        "batch/success_status_only": {
            "value": s["success_rate"],
            "ci95": _ci(s["success_rate_ci95"]),
            "success_status": "/".join(s["success_statuses"]),
        },
        "batch/success_run0": {
            "value": r0[key],
            "ci95": _ci(r0[key + "_ci95"]),
            "status_only": r0["success_rate"],
            "status_only_ci95": _ci(r0["success_rate_ci95"]),
            "runs": r0["runs"],
        },
        "batch/corridor_violations": {
            "value": violations,
            "target": "0",
            "met": violations == 0 and s["corridor_violation_reported"] == s["runs"],
            "runs_reporting": s["corridor_violation_reported"],
        },
        "batch/scaling": {
            "workers1_s": ", ".join(f"{t:.1f}" for t in times.get(1, [])),
            "workers2_s": ", ".join(f"{t:.1f}" for t in times.get(2, [])),
            "ratio_1_then_2": ratios[0] if ratios else "",
            "ratio_2_then_1": ratios[1] if len(ratios) > 1 else "",
            "value": ratio if ratio is not None else "",
            "target": f"<= {TARGET_RATIO}",
            "met": ratio is not None and ratio <= TARGET_RATIO,
            "maps": n_scaling,
            "until": scaling_until or "(plan default)",
        },
        "batch/identical_results": {
            "value": same,
            "target": "True (workers 1 = workers 2" + (" = run 0 of --repeats" if compared_run0 else "")
            + (" = dask)" if with_dask else ")"),
            "met": same,
            "dask2_s": t_dask if t_dask is not None else "",
        },
        "batch/medians": {
            "plan_wall_s": med["plan_wall_s"] if med["plan_wall_s"] is not None else "",
            "traverse_time_s": med["traverse_time_s"] if med["traverse_time_s"] is not None else "",
            "traverse_time_s_success": _blank(s.get("medians_success", {}).get("traverse_time_s")),
            "nmpc_solve_ms": med["nmpc_solve_ms_median"] if med["nmpc_solve_ms_median"] is not None else "",
            "final_distance_m": med["final_distance_m"] if med["final_distance_m"] is not None else "",
            "until": until or "(plan default)",
            "stats_batch_s": t_stats if t_stats is not None else "",
        },
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
