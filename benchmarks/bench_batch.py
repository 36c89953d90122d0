"""Batch benchmark (issue 7): 50 generated clutter maps of moderate difficulty.

Targets: success rate >= 0.9 with zero corridor violations; the deterministic results.csv columns
identical between --workers 1, --workers 2 and a Dask LocalCluster; 2 workers take <= 0.65 x the wall
time of 1 worker on this 2-core machine.

Environment knobs (for a quicker look): COBRA_BENCH_BATCH_MAPS (default 50), COBRA_BENCH_BATCH_UNTIL
(passed to `cobra plan --until`; default: the plan's own default, the full pipeline),
COBRA_BENCH_BATCH_DASK=0 to skip the Dask run, COBRA_BENCH_BATCH_TIMEOUT (s per map), COBRA_BENCH_BATCH_OUT (keep the outputs there);
BENCH_QUICK=1 (used by tests): 4 maps, --until path, no Dask run.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

TITLE = "batch: 50 generated clutter maps (moderate), cobra batch --workers 1 / 2 / Dask LocalCluster"
NOTES = (
    "Wall time of each whole batch (one `cobra plan` subprocess per map, interpreter start included; map\n"
    "generation excluded); ratio = workers-2 time / workers-1 time, measured in the same run on a machine\n"
    "shared with other work. identical_results compares results.csv without its timing columns.\n"
    "BENCH_QUICK=1: 4 maps, --until path, no Dask run."
)
TARGET_SUCCESS = 0.9
TARGET_RATIO = 0.65


def _generate(folder: Path, n: int) -> None:
    from cobra_cli.world.generate import generate_map

    folder.mkdir(parents=True, exist_ok=True)
    for seed in range(n):
        gm = generate_map("clutter", seed, difficulty="moderate")
        (folder / f"{gm.name}.yaml").write_text(gm.text)


def _batch(maps: Path, out: Path, until: str | None, timeout: float | None, **kw: Any) -> tuple[float, Any]:
    from cobra_cli.batch.evaluate import plan_args, run_batch

    args = plan_args({"--until": until})
    t0 = time.perf_counter()
    res = run_batch(
        [str(maps / "*.yaml")], out, args=args, until=until, timeout_s=timeout, progress=False, **kw
    )
    return time.perf_counter() - t0, res


def run() -> dict[str, Any]:
    from cobra_cli.batch.results import deterministic_columns, read_results

    quick = os.environ.get("BENCH_QUICK") == "1"
    n = int(os.environ.get("COBRA_BENCH_BATCH_MAPS", "4" if quick else "50"))
    until = os.environ.get("COBRA_BENCH_BATCH_UNTIL") or ("path" if quick else None)
    with_dask = os.environ.get("COBRA_BENCH_BATCH_DASK", "0" if quick else "1") != "0"
    keep = os.environ.get("COBRA_BENCH_BATCH_OUT")
    timeout = (
        float(os.environ["COBRA_BENCH_BATCH_TIMEOUT"])
        if os.environ.get("COBRA_BENCH_BATCH_TIMEOUT")
        else None
    )
    with tempfile.TemporaryDirectory(prefix="cobra-bench-batch-") as tmp:
        root = Path(keep) if keep else Path(tmp)
        maps = root / "maps"
        _generate(maps, n)
        t1, r1 = _batch(maps, root / "w1", until, timeout, workers=1)
        t2, r2 = _batch(maps, root / "w2", until, timeout, workers=2)
        same = deterministic_columns(read_results(r1.results_csv)) == deterministic_columns(
            read_results(r2.results_csv)
        )
        t_dask = None
        if with_dask:
            from dask.distributed import Client, LocalCluster

            with (
                LocalCluster(
                    n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
                ) as cl,
                Client(cl) as client,
            ):
                t_dask, rd = _batch(maps, root / "dask", until, timeout, scheduler=client)
            same = same and deterministic_columns(read_results(r1.results_csv)) == deterministic_columns(
                read_results(rd.results_csv)
            )
    return rows(r1.summary, n, until, t1, t2, same, t_dask, with_dask)


def rows(
    s: dict[str, Any], n: int, until: str | None, t1: float, t2: float, same: bool,
    t_dask: float | None, with_dask: bool,
) -> dict[str, Any]:
    """The benchmark's table from the 1-worker batch's summary ``s`` (cobra_cli.batch.summary) and the
    timings of the three batches."""
    ratio = t2 / t1 if t1 > 0 else None
    violations = s["corridor_violations"]
    med = s["medians"]
    # the success: a run that succeeds with zero corridor violation (full pipeline); with
    # --until path|corridor there is no gait to leave the corridor, so the status alone counts
    rate = s.get("success_rate_within_corridor", s["success_rate"])
    return {
        "batch/success_rate": {
            "value": rate,
            "target": f">= {TARGET_SUCCESS}",
            "met": rate is not None and rate >= TARGET_SUCCESS,
            "maps": n,
            "success_status": "/".join(s["success_statuses"])
            + (" with violation 0" if "success_rate_within_corridor" in s else ""),
            "counts": ", ".join(f"{k} {v}" for k, v in s["counts"].items()),
            "status_only_rate": s["success_rate"],
        },
        "batch/corridor_violations": {
            "value": violations,
            "target": "0",
            "met": violations == 0 and s["corridor_violation_reported"] == n,
            "maps_reporting": s["corridor_violation_reported"],
        },
        "batch/scaling": {
            "workers1_s": t1,
            "workers2_s": t2,
            "value": ratio,
            "target": f"<= {TARGET_RATIO}",
            "met": ratio is not None and ratio <= TARGET_RATIO,
        },
        "batch/identical_results": {
            "value": same,
            "target": "True (workers 1 = workers 2" + (" = dask)" if with_dask else ")"),
            "met": same,
            "dask2_s": t_dask if t_dask is not None else "",
        },
        "batch/medians": {
            "plan_wall_s": med["plan_wall_s"] if med["plan_wall_s"] is not None else "",
            "traverse_time_s": med["traverse_time_s"] if med["traverse_time_s"] is not None else "",
            "nmpc_solve_ms": med["nmpc_solve_ms_median"] if med["nmpc_solve_ms_median"] is not None else "",
            "final_distance_m": med["final_distance_m"] if med["final_distance_m"] is not None else "",
            "until": until or "(plan default)",
        },
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
