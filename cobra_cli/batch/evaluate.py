"""The batch command's work: expand the maps, run one plan job per map on the chosen executor with a
progress bar, and write ``results.csv``, ``summary.json`` and ``batch.png`` into the output folder."""

from __future__ import annotations

import os
import shlex
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cobra_cli.batch.executors import connect, run_dask, run_local
from cobra_cli.batch.results import write_results
from cobra_cli.batch.runner import BatchSettings, Row, expand_maps, load_batch_settings, make_jobs
from cobra_cli.batch.summary import plan_wall_times, summarize
from cobra_cli.errors import InvalidInput
from cobra_cli.io import save_figure, write_json


@dataclass(frozen=True)
class BatchResult:
    rows: tuple[Row, ...]
    summary: dict[str, Any]
    results_csv: Path
    summary_json: Path
    figure: Path


@dataclass(frozen=True)
class PlanOptions:
    """The `cobra plan` options every run of a batch gets (None: plan's own default), and ``extra``:
    further `cobra plan` arguments, shell-quoted (``--plan-args``). Plain data: the CLI (or a script)
    builds it, :meth:`args` turns it into the arguments of each run."""

    until: str | None = None
    planner: str | None = None
    seed: int | None = None
    config: Path | None = None
    extra: str | None = None

    def args(self, known: Collection[str] | None = None) -> tuple[str, ...]:
        """The arguments, ``("--until", "corridor", ...)``. With ``known`` (the long option names
        `cobra plan` has), an option not among them is refused (InvalidInput) instead of failing every
        map."""
        args: list[str] = []
        for opt, value in (("--until", self.until), ("--planner", self.planner), ("--seed", self.seed),
                           ("--config", self.config)):
            if value is not None:
                args += [opt, str(value)]
        if self.extra:
            try:
                args += shlex.split(self.extra)
            except ValueError as exc:
                raise InvalidInput(f"--plan-args: {exc}") from None
        if known is not None:
            for a in args:
                name = a.split("=", 1)[0]
                if a.startswith("--") and name not in known:
                    raise InvalidInput(
                        f"batch: `cobra plan` has no option {name} (it has {', '.join(sorted(known))})"
                    )
        return tuple(args)


def run_batch(
    maps: Sequence[str],
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | Any = "local",
    args: tuple[str, ...] = (),
    until: str | None = None,
    timeout_s: float | None = None,
    settings: BatchSettings | None = None,
    progress: bool = True,
    program: tuple[str, ...] | None = None,
    engine: str | None = None,
    repeats: int = 1,
) -> BatchResult:
    """Run the batch and write its outputs. ``scheduler`` is ``"local"``, a Dask scheduler address, or a
    ``dask.distributed.Client``; ``until`` only decides which status counts as success (pass the same
    value inside ``args`` to make the plans stop there); ``program`` replaces ``python -m cobra_cli plan``
    (tests use it for a job that sleeps or crashes). With ``engine``, every gait plan (one with a ``cpg``
    schedule) is replayed with ``cobra simulate --engine ENGINE`` and its row reports the simulated
    outcome (reached, final distance, traverse time, corridor violation of the body's box). With
    ``repeats`` K > 1 every map runs K times, runs 1..K-1 from a jittered start (runner.start_jitter)."""
    st = settings or load_batch_settings()
    paths = expand_maps(list(maps))
    out = Path(out_dir)
    jobs = make_jobs(paths, out, args, st, timeout_s, program, engine, repeats)
    n_workers = workers if workers is not None else (st.workers or os.cpu_count() or 1)
    if n_workers < 1:
        raise InvalidInput(f"--workers: expected at least 1, got {n_workers}")

    client = None
    own_client = False
    if isinstance(scheduler, str):
        if scheduler != "local":
            client = connect(scheduler, st.dask_connect_timeout_s)
            own_client = True
    else:
        client = scheduler
    executor = (
        "local"
        if client is None
        else f"dask:{getattr(client, 'scheduler', None) and client.scheduler.address}"
    )

    t0 = time.perf_counter()
    with _progress(len(jobs), progress) as advance:
        try:
            if client is None:
                rows = run_local(jobs, n_workers, advance)
            else:
                rows = run_dask(jobs, client, advance)
        finally:
            if own_client:
                client.close()
    wall = time.perf_counter() - t0

    summary = summarize(
        rows,
        until,
        resamples=st.bootstrap_resamples,
        seed=st.bootstrap_seed,
        executor=executor,
        repeats=repeats,
        start_jitter={"xy_m": st.start_jitter_xy_m, "yaw_deg": st.start_jitter_yaw_deg},
        engine=engine,
        workers=n_workers if client is None else None,
        plan_args=list(args),
        timeout_s=jobs[0].timeout_s if jobs else None,
        wall_s=wall,
        job_wall_s_total=sum(r.wall_s for r in rows),
    )
    csv_path = write_results(out / "results.csv", rows)
    json_path = write_json(out / "summary.json", summary)
    from cobra_cli.viz.batch_fig import batch_figure

    fig_path = save_figure(batch_figure(summary, plan_wall_times(rows)), out / "batch.png")
    return BatchResult(tuple(rows), summary, csv_path, json_path, fig_path)


class _progress:
    """A rich progress bar over runs on stderr (no-op when disabled); yields a per-row callback."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.bar = total, enabled, None

    def __enter__(self):
        if not self.enabled:
            return lambda row: None
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

        from cobra_cli.io import stderr_progress

        self.bar = stderr_progress(
            TextColumn("batch"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[last]}"),
            transient=False,
        )
        self.bar.start()
        task = self.bar.add_task("runs", total=self.total, last="")

        def advance(row: Row) -> None:
            run = f" (run {row.run})" if row.run else ""
            self.bar.update(task, advance=1, last=f"{row.map}{run}: {row.status}")

        return advance

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False


__all__ = ["BatchResult", "PlanOptions", "run_batch"]
