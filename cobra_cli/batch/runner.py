"""One batch job = one ``cobra plan MAP --out DIR/runs/<name>`` in its own subprocess, read back as a row.

With ``--repeats K`` every map is K jobs: run 0 plans the map as written, run k > 0 a copy of it whose
start pose is moved by a small uniform jitter (:func:`start_jitter`, amplitudes in ``configs/batch.yaml``)
drawn from a seed derived from the map's run name and k, so that a batch repeats exactly. The copy keeps
the map's file name and ``name`` and is written into the run's own folder (``runs/<name>.run<k>``);
``cobra plan`` itself is unchanged. A jitter that makes the map invalid is that run's row (``invalid``).

Running the plan in a subprocess isolates crashes and timeouts (the whole process group is killed at the
deadline) and makes the job function trivially serialisable, so the local executor and a Dask cluster
run exactly the same :func:`run_job`. The row is built from the plan file the job wrote
(``plan.json``, format ``cobra-plan/1``) and the exit code; metrics that the plan did not produce (for
example before the gait stage runs) are ``None`` (empty in results.csv).
"""

from __future__ import annotations

import contextlib
import glob
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cobra_cli.config import load_settings
from cobra_cli.errors import InvalidInput

#: results.csv columns, in order.
COLUMNS = (
    "map",
    "run",
    "status",
    "reached",
    "final_distance_m",
    "corridor_violation_max_m",
    "traverse_time_s",
    "plan_wall_s",
    "nmpc_solve_ms_median",
    "gait_attempts",
    "goal_body_room_m",
    "start_dx_m",
    "start_dy_m",
    "start_dyaw_deg",
    "error",
)
#: Columns that depend on the machine's speed, not on the plan: excluded when comparing executors.
TIMING_COLUMNS = ("plan_wall_s", "nmpc_solve_ms_median")

#: Row statuses beyond the plan file's own ("path", "corridor", "no_path", "reached", "failed").
STATUS_INVALID = "invalid"  # cobra plan refused the map or an option (exit 2)
STATUS_ERROR = "error"  # cobra plan crashed or exited without a plan file
STATUS_TIMEOUT = "timeout"


@dataclass(frozen=True)
class BatchSettings:
    """Tunables of the batch runner (``configs/batch.yaml``)."""

    workers: int = 0
    timeout_s: float = 900.0
    threads_per_job: int = 1
    max_error_chars: int = 300
    dask_connect_timeout_s: float = 10.0
    start_jitter_xy_m: float = 0.01
    start_jitter_yaw_deg: float = 1.0
    bootstrap_resamples: int = 2000
    bootstrap_seed: int = 0


def load_batch_settings(path: str | os.PathLike[str] | None = None) -> BatchSettings:
    return load_settings(BatchSettings, "batch", path)


@dataclass(frozen=True)
class Job:
    """One map to plan: ``name`` is the unique run name (directory ``runs/<name>``, column ``map``)."""

    name: str
    map_path: str  # absolute
    run_dir: str  # absolute
    plan_args: tuple[str, ...] = ()
    timeout_s: float = 900.0
    threads: int = 1
    max_error_chars: int = 300
    # Command run instead of ``python -m cobra_cli plan`` (it gets MAP --out DIR ARGS...); None: cobra plan.
    program: tuple[str, ...] | None = None
    # Engine to replay the gait plan on (``cobra simulate plan.json --engine E``); None: no simulation.
    engine: str | None = None
    # Repeat index of this map (0 = the map as written) and the start pose offset (dx m, dy m, dyaw deg).
    run: int = 0
    start_jitter: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Row:
    """One results.csv row (:data:`COLUMNS`) plus bookkeeping that is not written to the CSV:
    ``map_name`` (the map's own name, from which the family is read), ``exit_code`` and ``wall_s`` (the
    job's wall time including interpreter start)."""

    map: str
    status: str
    run: int = 0
    reached: bool | None = None
    final_distance_m: float | None = None
    corridor_violation_max_m: float | None = None
    traverse_time_s: float | None = None
    plan_wall_s: float | None = None
    nmpc_solve_ms_median: float | None = None
    gait_attempts: int | None = None
    goal_body_room_m: float | None = None
    start_dx_m: float | None = None
    start_dy_m: float | None = None
    start_dyaw_deg: float | None = None
    error: str = ""
    map_name: str = ""
    exit_code: int | None = None
    wall_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def csv_values(self) -> dict[str, Any]:
        return {c: getattr(self, c) for c in COLUMNS}


# ------------------------------------------------------------------------------------------------------
# input expansion

_GLOB_CHARS = set("*?[")


def expand_maps(patterns: list[str]) -> list[Path]:
    """Map files from paths, directories (their ``*.yaml``/``*.yml``) and glob patterns (``**`` recursive).

    Sorted, duplicates removed. A pattern or path that matches nothing is refused (InvalidInput).
    """
    if not patterns:
        raise InvalidInput("MAPS: no map files or patterns given")
    found: list[Path] = []
    for pat in patterns:
        if any(ch in _GLOB_CHARS for ch in pat):
            try:
                hits = sorted(glob.glob(pat, recursive=True))
            except (ValueError, OSError) as exc:
                raise InvalidInput(f"{pat}: bad pattern: {exc}") from None
            hits = [h for h in hits if Path(h).is_file()]
            if not hits:
                raise InvalidInput(f"{pat}: no map file matched")
            found.extend(Path(h) for h in hits)
        else:
            p = Path(pat)
            if p.is_dir():
                hits = sorted([*p.glob("*.yaml"), *p.glob("*.yml")])
                if not hits:
                    raise InvalidInput(f"{pat}: directory has no *.yaml map files")
                found.extend(hits)
            elif p.exists():
                found.append(p)
            else:
                raise InvalidInput(f"{pat}: map file not found")
    unique: dict[str, Path] = {}
    for p in found:
        unique.setdefault(str(p.resolve()), p)
    return sorted(unique.values(), key=lambda p: (p.stem, str(p)))


def start_jitter(name: str, run: int, xy_m: float, yaw_deg: float) -> tuple[float, float, float]:
    """Start pose offset (dx m, dy m, dyaw deg) of repeat ``run`` of map ``name``: zero for run 0, else
    uniform in [-xy_m, xy_m]^2 x [-yaw_deg, yaw_deg] from the seed crc32("name:run") (a stable hash, not
    Python's salted ``hash``), rounded to 1e-6 (the offsets are written to results.csv as applied)."""
    if run == 0:
        return (0.0, 0.0, 0.0)
    import numpy as np

    u = np.random.default_rng(zlib.crc32(f"{name}:{run}".encode())).uniform(-1.0, 1.0, size=3)
    return (round(float(u[0]) * xy_m, 6), round(float(u[1]) * xy_m, 6), round(float(u[2]) * yaw_deg, 6))


def make_jobs(
    maps: list[Path],
    out_dir: str | os.PathLike[str],
    plan_args: tuple[str, ...] = (),
    settings: BatchSettings | None = None,
    timeout_s: float | None = None,
    program: tuple[str, ...] | None = None,
    engine: str | None = None,
    repeats: int = 1,
) -> list[Job]:
    """``repeats`` jobs per map, sorted by (run name, run); run names are file stems, suffixed ``-2``,
    ``-3`` on clashes; run 0 plans into ``runs/<name>``, run k > 0 into ``runs/<name>.run<k>``."""
    if settings is None:
        raise ValueError("make_jobs: needs the BatchSettings (configs/batch.yaml), loaded by the caller")
    st = settings
    timeout = st.timeout_s if timeout_s is None else float(timeout_s)
    if not (timeout > 0 and math.isfinite(timeout)):
        raise InvalidInput(f"--timeout: expected a positive number of seconds, got {timeout_s!r}")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InvalidInput(f"--repeats: expected a whole number >= 1, got {repeats!r}")
    out = Path(out_dir).resolve()
    seen: dict[str, int] = {}
    names = []
    for p in maps:
        stem = p.stem
        seen[stem] = seen.get(stem, 0) + 1
        names.append((stem if seen[stem] == 1 else f"{stem}-{seen[stem]}", p))
    dirs = {n for n, _ in names}
    jobs = []
    for name, p in names:
        for run in range(repeats):
            folder = name if run == 0 else f"{name}.run{run}"
            if run and folder in dirs:  # a map whose stem looks like a repeat's folder
                raise InvalidInput(f"{p}: its name clashes with the folder of a repeat of map {name!r}")
            jobs.append(
                Job(
                    name=name,
                    map_path=str(p.resolve()),
                    run_dir=str(out / "runs" / folder),
                    plan_args=tuple(plan_args),
                    timeout_s=timeout,
                    threads=st.threads_per_job,
                    max_error_chars=st.max_error_chars,
                    program=program,
                    engine=engine,
                    run=run,
                    start_jitter=start_jitter(name, run, st.start_jitter_xy_m, st.start_jitter_yaw_deg),
                )
            )
    return sorted(jobs, key=lambda j: (j.name, j.run))


def jittered_map(job: Job) -> str:
    """The map file the job plans: the map itself for run 0, else a copy with the start pose moved by
    ``job.start_jitter`` (same file name, same ``name``) in the run folder. A map whose start cannot be
    read (not YAML, no ``[x, y, yaw]`` numbers) is planned as it is: ``cobra plan`` refuses it the same way."""
    dx, dy, dyaw = job.start_jitter
    if job.run == 0 and dx == dy == dyaw == 0.0:
        return job.map_path
    import yaml

    from cobra_cli.io import write_text

    src = Path(job.map_path)
    try:
        data = yaml.safe_load(src.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return job.map_path
    start = data.get("start") if isinstance(data, dict) else None
    if not (
        isinstance(start, list)
        and len(start) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in start)
    ):
        return job.map_path
    data["start"] = [float(start[0]) + dx, float(start[1]) + dy, float(start[2]) + math.radians(dyaw)]
    data.setdefault("name", src.stem)
    note = (
        f"# {src.name} with the start moved by dx {dx:g} m, dy {dy:g} m, dyaw {dyaw:g} deg "
        f"(cobra batch, repeat {job.run})\n"
    )
    dest = Path(job.run_dir) / src.name
    write_text(dest, note + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return str(dest)


def tag_row(row: Row, job: Job) -> Row:
    """The row with the job's repeat index and start offset."""
    dx, dy, dyaw = job.start_jitter
    return _replace(row, run=job.run, start_dx_m=dx, start_dy_m=dy, start_dyaw_deg=dyaw)


# ------------------------------------------------------------------------------------------------------
# the job


def _error_line(stderr: str, limit: int, map_path: str = "") -> str:
    """The one-line message of a failed run: its last ``error: ...`` line, else its last line; a leading
    ``MAP_PATH:`` is shortened to the file name (messages then do not depend on where the maps are)."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    msg = next((ln for ln in reversed(lines) if ln.startswith("error:")), lines[-1] if lines else "")
    msg = msg.removeprefix("error:").strip()
    if map_path and msg.startswith(map_path + ":"):
        msg = Path(map_path).name + msg[len(map_path) :]
    return msg if len(msg) <= limit else msg[: limit - 3] + "..."


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def row_from_plan(name: str, plan: dict[str, Any]) -> Row:
    """Row fields from a plan file's content (``cobra-plan/1``); absent metrics become None.

    Metrics are read from ``plan["metrics"]`` (the gait stage). ``plan_wall_s`` falls back to the sum of
    ``plan["timings"]`` (the stages that ran) when the gait stage did not report one.
    """
    status = str(plan.get("status", "")) or STATUS_ERROR
    metrics = plan.get("metrics") if isinstance(plan.get("metrics"), dict) else {}
    reached = metrics.get("reached")
    if not isinstance(reached, bool):
        reached = True if status == "reached" else False if status == "failed" else None
    solve = metrics.get("nmpc_solve_ms")
    solve_median = _num(solve.get("median")) if isinstance(solve, dict) else _num(solve)
    wall = _num(metrics.get("plan_wall_s"))
    if wall is None:
        timings = plan.get("timings") if isinstance(plan.get("timings"), dict) else {}
        vals = [_num(v) for v in timings.values()]
        vals = [v for v in vals if v is not None]
        wall = sum(vals) if vals else None
    m = plan.get("map") if isinstance(plan.get("map"), dict) else {}
    return Row(
        map=name,
        status=status,
        reached=reached,
        final_distance_m=_num(metrics.get("final_distance_m")),
        corridor_violation_max_m=_num(metrics.get("corridor_violation_max_m")),
        traverse_time_s=_num(metrics.get("traverse_time_s")),
        plan_wall_s=wall,
        nmpc_solve_ms_median=solve_median,
        gait_attempts=_attempts(plan),
        goal_body_room_m=_num(m.get("goal_body_room_m")),
        map_name=str(m.get("name") or name),
        extra={"solver_failures": metrics.get("solver_failures")} if "solver_failures" in metrics else {},
    )


def _attempts(plan: dict[str, Any]) -> int | None:
    """How many closed loops ran (the gait stage's fallback paths, control/stage.py); None without one."""
    att = plan.get("gait_attempts")
    if isinstance(att, list):
        return len(att)
    return 1 if isinstance(plan.get("metrics"), dict) and "reached" in plan["metrics"] else None


def _map_name(map_path: str, fallback: str) -> str:
    """The map's ``name`` key if the file is readable YAML with one, else ``fallback`` (for crashed jobs)."""
    import yaml

    with contextlib.suppress(Exception):
        data = yaml.safe_load(Path(map_path).read_text(encoding="utf-8"))
        if isinstance(data, dict) and isinstance(data.get("name"), str) and data["name"].strip():
            return data["name"]
    return fallback


def plan_command(job: Job, map_path: str | None = None) -> list[str]:
    """``python -m cobra_cli plan MAP --out DIR ARGS...`` (the worker's own interpreter); MAP is
    ``map_path`` (the jittered copy) or the job's map."""
    program = list(job.program) if job.program else [sys.executable, "-m", "cobra_cli", "plan"]
    return [*program, map_path or job.map_path, "--out", job.run_dir, *job.plan_args]


def run_job(job: Job) -> Row:
    """Run ``cobra plan`` for one map in a subprocess and return its row. Never raises: a crash, a
    timeout or an unreadable plan file is a row with status error/timeout/invalid and its message."""
    t0 = time.perf_counter()
    try:
        return tag_row(_run_job(job, t0), job)
    except Exception as exc:  # the job must always come back as a row
        return tag_row(Row(
            map=job.name,
            status=STATUS_ERROR,
            error=f"batch job failed: {type(exc).__name__}: {exc}"[: job.max_error_chars],
            map_name=_map_name(job.map_path, job.name),
            wall_s=time.perf_counter() - t0,
        ), job)


def _run_job(job: Job, t0: float) -> Row:
    run_dir = Path(job.run_dir)
    plan_file = run_dir / "plan.json"
    with contextlib.suppress(FileNotFoundError):
        plan_file.unlink()  # never read a previous batch's plan
    run_dir.mkdir(parents=True, exist_ok=True)
    map_path = jittered_map(job)
    rc, err = _call(plan_command(job, map_path), job, job.timeout_s)
    if rc is None:
        return Row(
            map=job.name,
            status=STATUS_TIMEOUT,
            error=f"timed out after {job.timeout_s:g} s",
            map_name=_map_name(job.map_path, job.name),
            exit_code=None,
            wall_s=time.perf_counter() - t0,
        )
    wall = time.perf_counter() - t0
    msg = _error_line(err, job.max_error_chars, map_path) if rc != 0 else ""
    if rc in (0, 1) and plan_file.is_file():
        try:
            plan = json.loads(plan_file.read_text(encoding="utf-8"))
            if not isinstance(plan, dict):
                raise ValueError("not a JSON object")
        except (ValueError, OSError) as exc:
            return Row(
                map=job.name,
                status=STATUS_ERROR,
                error=f"unreadable plan.json: {exc}"[: job.max_error_chars],
                map_name=_map_name(job.map_path, job.name),
                exit_code=rc,
                wall_s=wall,
            )
        row = _replace(row_from_plan(job.name, plan), error=msg, exit_code=rc)
        if job.engine and isinstance(plan.get("cpg"), dict):
            row = _simulate(job, row, job.timeout_s - (time.perf_counter() - t0))
        return _replace(row, wall_s=time.perf_counter() - t0)
    if rc == 2:
        status = STATUS_INVALID
    else:
        status = STATUS_ERROR
        if rc < 0:
            msg = f"killed by signal {-rc}" + (f": {msg}" if msg else "")
        elif not msg:
            msg = f"exit code {rc} without a plan file"
    return Row(
        map=job.name,
        status=status,
        error=msg or f"exit code {rc}",
        map_name=_map_name(job.map_path, job.name),
        exit_code=rc,
        wall_s=wall,
    )


def _env(job: Job) -> dict[str, str]:
    env = dict(os.environ)
    n = str(job.threads)
    env.update(OMP_NUM_THREADS=n, OPENBLAS_NUM_THREADS=n, MKL_NUM_THREADS=n, COBRA_SOLVE_THREADS=n, MPLBACKEND="Agg")
    return env


_LIVE: set[int] = set()  # process groups of the running jobs in this process (see kill_running)
_LIVE_LOCK = threading.Lock()
# Set by kill_running: a job whose process starts while (or after) the others are killed kills its own
# (a plan just forked when Ctrl-C arrives is not in _LIVE yet, and the interpreter would wait for it).
_STOPPING = threading.Event()


def allow_jobs() -> None:
    """Let jobs start again after a kill_running (a new batch in the same process)."""
    _STOPPING.clear()


def kill_running() -> int:
    """Kill the process groups of all jobs this process is running (on Ctrl-C), and of any job that
    starts from now until :func:`allow_jobs`; returns how many were running."""
    _STOPPING.set()
    with _LIVE_LOCK:
        pgids = list(_LIVE)
    for pgid in pgids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, signal.SIGKILL)
    return len(pgids)


def _call(cmd: list[str], job: Job, timeout: float) -> tuple[int | None, str]:
    """Run ``cmd`` in its own process group; (exit code or None on timeout, stderr)."""
    proc = subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        errors="replace",
        env=_env(job),
        start_new_session=True,  # own process group: a timeout kills the run and all its children
    )
    with _LIVE_LOCK:
        _LIVE.add(proc.pid)
        stopping = _STOPPING.is_set()
    if stopping:  # the batch is being interrupted: kill_running may not have seen this one
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    try:
        _out, err = proc.communicate(timeout=max(timeout, 0.001))
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None, ""
    finally:
        if proc.poll() is None:  # interrupted while waiting: do not leave it running
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        with _LIVE_LOCK:
            _LIVE.discard(proc.pid)
    return proc.returncode, err


def simulate_command(job: Job) -> list[str]:
    run = Path(job.run_dir)
    return [
        sys.executable,
        "-m",
        "cobra_cli",
        "simulate",
        str(run / "plan.json"),
        "--engine",
        str(job.engine),
    ] + ["--out", str(run / "sim")] + _plan_config_args(job.plan_args)


def _plan_config_args(plan_args) -> list[str]:  # noqa: ANN001
    """``--config FILE`` of the plan's arguments, for the replay: it regenerates the plan's joints with the
    plan's CPG settings and simulates with its settings (nothing when the plan had none)."""
    args = list(plan_args)
    for i, a in enumerate(args):
        if a == "--config" and i + 1 < len(args):
            return ["--config", args[i + 1]]
        if a.startswith("--config="):
            return ["--config", a.split("=", 1)[1]]
    return []


def sim_outcome(sim: dict[str, Any]) -> dict[str, Any]:
    """The outcome columns of a replayed plan: ``cobra simulate`` scores the replay against the plan's
    goal and corridor (sim.json ``outcome``, cobra_cli.planning.outcome)."""
    o = sim["outcome"]
    if not isinstance(o, dict):
        raise TypeError("outcome: expected an object (the plan has no goal to score the replay by)")
    return {k: o[k] for k in ("reached", "final_distance_m", "traverse_time_s", "corridor_violation_max_m")}


def _simulate(job: Job, row: Row, remaining_s: float) -> Row:
    """Replay the plan on ``job.engine``; the row's outcome columns then come from the simulation."""
    if remaining_s <= 0:
        return _replace(
            row, status=STATUS_TIMEOUT, error=f"timed out after {job.timeout_s:g} s (before simulate)"
        )
    sim_file = Path(job.run_dir) / "sim" / "sim.json"
    with contextlib.suppress(FileNotFoundError):
        sim_file.unlink()
    rc, err = _call(simulate_command(job), job, remaining_s)
    if rc is None:
        return _replace(
            row, status=STATUS_TIMEOUT, error=f"timed out after {job.timeout_s:g} s (in simulate)"
        )
    if rc != 0 or not sim_file.is_file():
        return _replace(
            row,
            status=STATUS_ERROR,
            error=("simulate: " + (_error_line(err, job.max_error_chars) or f"exit code {rc}"))[
                : job.max_error_chars
            ],
        )
    try:
        out = sim_outcome(json.loads(sim_file.read_text(encoding="utf-8")))
    except (ValueError, KeyError, TypeError, IndexError, OSError) as exc:
        return _replace(row, status=STATUS_ERROR, error=f"unreadable sim.json: {exc}"[: job.max_error_chars])
    status = "reached" if out["reached"] else "failed"
    error = "" if out["reached"] else (row.error or f"goal not reached on the {job.engine} engine")
    extra = {**row.extra, "plan_status": row.status, "engine": job.engine}
    return _replace(row, status=status, error=error, extra=extra, **out)


def _replace(row: Row, **kw: Any) -> Row:
    import dataclasses

    return dataclasses.replace(row, **kw)


__all__ = [
    "COLUMNS",
    "TIMING_COLUMNS",
    "BatchSettings",
    "Job",
    "Row",
    "expand_maps",
    "load_batch_settings",
    "make_jobs",
    "plan_command",
    "row_from_plan",
    "run_job",
    "start_jitter",
    "tag_row",
]
