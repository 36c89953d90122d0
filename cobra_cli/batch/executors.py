"""Executors for batch jobs: local (``concurrent.futures``) or a Dask distributed cluster.

Both run the same :func:`cobra_cli.batch.runner.run_job`, which starts one ``cobra plan`` subprocess per
map; the local executor therefore uses a thread pool of ``workers`` threads, each waiting on its own
subprocess (``workers`` plan processes run at once). The Dask executor submits the jobs to a
``dask.distributed.Client`` (an address, or a Client passed in by the caller, e.g. on a LocalCluster);
its workers must have cobra installed and see the map and output paths (shared file system). Rows come
back sorted by (map, run), so results do not depend on the executor or on completion order.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Any

from cobra_cli.batch.runner import STATUS_ERROR, Job, Row, allow_jobs, kill_running, run_job, tag_row
from cobra_cli.errors import InvalidInput

OnDone = Callable[[Row], None]


def _sorted(rows: list[Row]) -> list[Row]:
    return sorted(rows, key=lambda r: (r.map, r.run))


def run_local(jobs: Sequence[Job], workers: int, on_done: OnDone | None = None) -> list[Row]:
    """Run the jobs with at most ``workers`` at a time on this machine."""
    if workers < 1:
        raise InvalidInput(f"--workers: expected at least 1, got {workers}")
    rows: list[Row] = []
    allow_jobs()
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="cobra-batch")
    try:
        futures = {pool.submit(run_job, job): job for job in jobs}
        for fut in as_completed(futures):
            row = fut.result()  # run_job never raises
            rows.append(row)
            if on_done is not None:
                on_done(row)
    except BaseException:  # Ctrl-C: drop the queued maps and kill the running plans
        pool.shutdown(wait=False, cancel_futures=True)
        kill_running()
        raise
    pool.shutdown()
    return _sorted(rows)


def connect(address: str, timeout_s: float) -> Any:
    """A dask.distributed Client for a scheduler address (``tcp://host:8786``, ...)."""
    from dask.distributed import Client

    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InvalidInput(f"--scheduler: cannot connect to Dask scheduler {address!r}: {exc}") from None


def run_dask(jobs: Sequence[Job], client: Any, on_done: OnDone | None = None) -> list[Row]:
    """Run the jobs on a Dask cluster through ``client`` (a dask.distributed.Client)."""
    if not jobs:
        return []
    token = uuid.uuid4().hex[:8]
    futures = client.map(
        run_job, list(jobs), key=[f"cobra-batch-{token}-{i}" for i in range(len(jobs))], pure=False
    )
    by_key = {f.key: job for f, job in zip(futures, jobs, strict=True)}
    rows: list[Row] = []
    try:
        _collect(futures, by_key, rows, on_done)
    except BaseException:  # Ctrl-C: cancel what the cluster has not finished
        client.cancel(futures)
        kill_running()  # plans started by in-process workers (LocalCluster(processes=False))
        raise
    return _sorted(rows)


def _collect(futures: list, by_key: dict, rows: list[Row], on_done: OnDone | None) -> None:
    from dask.distributed import as_completed as dask_as_completed

    for fut in dask_as_completed(futures):
        job = by_key[fut.key]
        try:
            row = fut.result()
        except Exception as exc:  # a worker died or the task could not run: still one row
            row = tag_row(Row(
                map=job.name,
                status=STATUS_ERROR,
                error=f"dask task failed: {type(exc).__name__}: {exc}"[: job.max_error_chars],
                map_name=job.name,
            ), job)
        rows.append(row)
        if on_done is not None:
            on_done(row)


__all__ = ["connect", "run_dask", "run_local"]
