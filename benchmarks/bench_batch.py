"""Batch benchmark (issue 7): 50 generated clutter maps of moderate difficulty.

Targets: success rate >= 0.9 with zero corridor violations; the deterministic results.csv columns
identical between --workers 1, --workers 2 and a Dask LocalCluster; 2 workers take <= 0.65 x the wall
time of 1 worker on this 2-core machine.

Environment knobs (for a quicker look): COBRA_BENCH_BATCH_MAPS (default 50), COBRA_BENCH_BATCH_UNTIL
(passed to `cobra plan --until`; default: the plan's own default, the full pipeline),
COBRA_BENCH_BATCH_DASK=0 to skip the Dask run, COBRA_BENCH_BATCH_OUT (keep the outputs there).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

TARGET_SUCCESS = 0.9
TARGET_RATIO = 0.65


def _generate(folder: Path, n: int) -> None:
    from cobra_cli.world.generate import generate_map

    folder.mkdir(parents=True, exist_ok=True)
    for seed in range(n):
        gm = generate_map("clutter", seed, difficulty="moderate")
        (folder / f"{gm.name}.yaml").write_text(gm.text)


def _batch(maps: Path, out: Path, until: str | None, **kw: Any) -> tuple[float, Any]:
    from cobra_cli.batch.evaluate import plan_args, run_batch

    args = plan_args({"--until": until})
    t0 = time.perf_counter()
    res = run_batch([str(maps / "*.yaml")], out, args=args, until=until, progress=False, **kw)
    return time.perf_counter() - t0, res


def run() -> dict[str, Any]:
    from cobra_cli.batch.results import deterministic_columns, read_results

    n = int(os.environ.get("COBRA_BENCH_BATCH_MAPS", "50"))
    until = os.environ.get("COBRA_BENCH_BATCH_UNTIL") or None
    with_dask = os.environ.get("COBRA_BENCH_BATCH_DASK", "1") != "0"
    keep = os.environ.get("COBRA_BENCH_BATCH_OUT")
    with tempfile.TemporaryDirectory(prefix="cobra-bench-batch-") as tmp:
        root = Path(keep) if keep else Path(tmp)
        maps = root / "maps"
        _generate(maps, n)
        t1, r1 = _batch(maps, root / "w1", until, workers=1)
        t2, r2 = _batch(maps, root / "w2", until, workers=2)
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
                t_dask, rd = _batch(maps, root / "dask", until, scheduler=client)
            same = same and deterministic_columns(read_results(r1.results_csv)) == deterministic_columns(
                read_results(rd.results_csv)
            )
    s = r1.summary
    ratio = t2 / t1 if t1 > 0 else None
    violations = s["corridor_violations"]
    return {
        "name": "batch",
        "maps": n,
        "family": "clutter-moderate",
        "until": until or "(plan default)",
        "counts": s["counts"],
        "success_statuses": s["success_statuses"],
        "success_rate": s["success_rate"],
        "corridor_violations": violations,
        "corridor_violation_reported": s["corridor_violation_reported"],
        "median_plan_wall_s": s["medians"]["plan_wall_s"],
        "median_traverse_time_s": s["medians"]["traverse_time_s"],
        "median_nmpc_solve_ms": s["medians"]["nmpc_solve_ms_median"],
        "wall_s_workers1": t1,
        "wall_s_workers2": t2,
        "wall_s_dask2": t_dask,
        "ratio_workers2_over_1": ratio,
        "identical_results": same,
        "rows_workers1": [
            {"map": r.map, "status": r.status, "final_distance_m": r.final_distance_m,
             "corridor_violation_max_m": r.corridor_violation_max_m, "job_wall_s": r.wall_s}
            for r in r1.rows
        ],  # fmt: skip
        "targets": {
            "success_rate": f">= {TARGET_SUCCESS}",
            "corridor_violations": "0",
            "ratio_workers2_over_1": f"<= {TARGET_RATIO}",
            "identical_results": "true",
        },
        "pass": {
            "success_rate": s["success_rate"] is not None and s["success_rate"] >= TARGET_SUCCESS,
            "corridor_violations": violations == 0 and s["corridor_violation_reported"] == n,
            "ratio_workers2_over_1": ratio is not None and ratio <= TARGET_RATIO,
            "identical_results": same,
        },
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
