"""Batch evaluation (cobra_cli.batch, `cobra batch`).

The runner tests use a stand-in plan program (tests/batch/fake_plan.py) to make jobs sleep, crash or
report gait metrics on demand; the executor tests run the real `cobra plan` on small generated maps.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cobra_cli.batch.evaluate import PlanOptions, run_batch
from cobra_cli.batch.results import deterministic_columns, read_results
from cobra_cli.batch.runner import COLUMNS, expand_maps, row_from_plan
from cobra_cli.batch.summary import summarize
from cobra_cli.errors import InvalidInput
from cobra_cli.world.generate import generate_map, load_generate_settings
from cobra_cli.world.mapfile import load_world_settings

FAKE = (sys.executable, str(Path(__file__).with_name("fake_plan.py")))


def _fake_maps(folder: Path, names: list[str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / f"{n}.yaml").write_text(f"name: {n}\nbounds: [0, 0, 1, 1]\n")
    return folder


def _cobra(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


# ------------------------------------------------------------------------------------------------------
# input expansion


def test_expand_maps_globs_directories_and_duplicates(tmp_path):
    _fake_maps(tmp_path / "a", ["x-s0001", "x-s0002"])
    _fake_maps(tmp_path / "b", ["x-s0001"])
    got = expand_maps(
        [str(tmp_path / "a" / "*.yaml"), str(tmp_path / "a"), str(tmp_path / "b" / "x-s0001.yaml")]
    )
    assert [p.parent.name + "/" + p.name for p in got] == [
        "a/x-s0001.yaml",
        "b/x-s0001.yaml",
        "a/x-s0002.yaml",
    ]
    with pytest.raises(InvalidInput, match="no map file matched"):
        expand_maps([str(tmp_path / "*.nothing")])
    with pytest.raises(InvalidInput, match="not found"):
        expand_maps([str(tmp_path / "missing.yaml")])


def test_batch_command_exit_2_when_no_map_matches(tmp_path):
    r = _cobra("batch", str(tmp_path / "none-*.yaml"), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"error: {tmp_path / 'none-*.yaml'}: no map file matched"]
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------------
# rows from jobs that crash, time out, are refused or report metrics


def test_crash_timeout_and_refusal_become_rows(tmp_path):
    maps = _fake_maps(
        tmp_path / "maps", ["a-sleep", "b-abort", "c-refuse", "d-gait-ok", "e-gait-bad", "f-plain"]
    )
    res = run_batch([str(maps)], tmp_path / "out", workers=2, timeout_s=3.0, progress=False, program=FAKE)
    rows = {r.map: r for r in res.rows}
    assert [r.map for r in res.rows] == sorted(rows)
    assert rows["a-sleep"].status == "timeout" and "timed out after 3 s" in rows["a-sleep"].error
    assert rows["a-sleep"].wall_s < 30
    assert rows["b-abort"].status == "error" and "signal" in rows["b-abort"].error
    assert (
        rows["c-refuse"].status == "invalid"
        and rows["c-refuse"].error == "c-refuse.yaml:1: bounds: degenerate"
    )
    ok, bad = rows["d-gait-ok"], rows["e-gait-bad"]
    assert (ok.status, ok.reached, ok.error) == ("reached", True, "")
    assert (ok.final_distance_m, ok.traverse_time_s, ok.plan_wall_s, ok.nmpc_solve_ms_median) == (
        0.1,
        8.0,
        3.0,
        12.5,
    )
    assert (bad.status, bad.reached, bad.error) == ("failed", False, "gait: goal not reached")
    assert (ok.gait_attempts, bad.gait_attempts) == (1, 1)  # one closed loop each (no gait_attempts section)
    plain = rows["f-plain"]  # before the gait stage: no metrics, plan time = the stages' timings
    assert plain.gait_attempts is None
    assert (plain.status, plain.reached, plain.final_distance_m, plain.plan_wall_s) == (
        "corridor",
        None,
        None,
        0.75,
    )

    csv_rows = read_results(res.results_csv)
    assert list(csv_rows[0]) == list(COLUMNS)
    by_map = {r["map"]: r for r in csv_rows}
    assert by_map["f-plain"]["reached"] == "" and by_map["f-plain"]["final_distance_m"] == ""
    assert by_map["d-gait-ok"]["reached"] == "true" and by_map["e-gait-bad"]["reached"] == "false"
    summary = json.loads(res.summary_json.read_text())
    assert summary["maps"] == 6 and summary["successes"] == 1
    assert summary["counts"] == {
        "corridor": 1,
        "error": 1,
        "failed": 1,
        "invalid": 1,
        "reached": 1,
        "timeout": 1,
    }
    assert summary["success_rate"] == pytest.approx(1 / 6)
    assert res.figure.stat().st_size > 0


def test_success_follows_the_requested_stage():
    rows = [
        row_from_plan(f"clutter-moderate-s000{i}", {"status": s})
        for i, s in enumerate(["corridor", "path", "no_path"])
    ]
    assert summarize(rows, "corridor")["success_rate"] == pytest.approx(1 / 3)
    assert summarize(rows, None)["success_rate"] == 0.0  # the full pipeline succeeds only with "reached"
    assert "successes_within_corridor" not in summarize(rows, "corridor")  # no corridor to leave yet


def test_success_within_the_corridor_needs_zero_violation():
    """Issue 7's criterion: reached with the box never out of the corridor (violation exactly 0)."""
    def plan(status, viol):
        return {"status": status, "metrics": {"corridor_violation_max_m": viol}}

    rows = [row_from_plan(f"clutter-moderate-s000{i}", p) for i, p in enumerate(
        [plan("reached", 0.0), plan("reached", 0.004), plan("reached", None), plan("failed", 0.0)])]
    s = summarize(rows, None)
    assert s["successes"] == 3 and s["successes_within_corridor"] == 1
    assert s["success_rate_within_corridor"] == pytest.approx(0.25)
    assert s["by_family"]["clutter-moderate"]["successes_within_corridor"] == 1
    assert list(summarize(rows, "path")["by_family"]) == ["clutter-moderate"]


def test_batch_benchmark_counts_a_success_only_inside_the_corridor():
    """make bench's success row is issue 7's criterion (reached, violation 0), not the status alone, and
    its target is met only when the interval's lower end reaches it."""
    from benchmarks import bench_batch

    def plan(status, viol):
        return {"status": status, "metrics": {"corridor_violation_max_m": viol}}

    rows = [row_from_plan(f"clutter-moderate-s000{i}", p) for i, p in enumerate(
        [plan("reached", 0.0), plan("reached", 0.02), plan("reached", 0.0), plan("failed", 0.0)])]
    s = summarize(rows, None)
    table = bench_batch.rows(s, None, {1: [10.0, 12.0], 2: [6.0, 5.0]}, True, None, False)
    row = table["batch/success_rate"]
    assert row["value"] == pytest.approx(0.5)
    assert table["batch/success_status_only"]["value"] == pytest.approx(0.75)
    lo, hi = s["success_rate_within_corridor_ci95"]
    assert row["ci95"] == f"[{lo:.3f}, {hi:.3f}]" and lo < 0.5 < hi
    assert not row["met"] and row["success_status"] == "reached with violation 0"
    assert table["batch/corridor_violations"]["value"] == 1 and not table["batch/corridor_violations"]["met"]
    scaling = table["batch/scaling"]
    assert (scaling["ratio_1_then_2"], scaling["ratio_2_then_1"]) == pytest.approx((0.6, 5.0 / 12.0))
    assert scaling["value"] == pytest.approx((0.6 + 5.0 / 12.0) / 2) and scaling["met"]
    # all of many maps reached inside: the interval's lower end passes the target
    good = [row_from_plan(f"clutter-moderate-s{i:04d}", plan("reached", 0.0)) for i in range(40)]
    assert bench_batch.rows(summarize(good, None), None, {}, True, None, False)["batch/success_rate"]["met"]
    # a path-only batch has no corridor to leave: the status is the success
    paths = [row_from_plan(f"clutter-moderate-s000{i}", {"status": "path"}) for i in range(2)]
    assert bench_batch.rows(summarize(paths, "path"), "path", {}, True, None, False)[
        "batch/success_rate"]["value"] == 1.0


def test_batch_benchmark_uses_the_held_out_seeds():
    from benchmarks import bench_batch
    from cobra_cli.world.generate import load_generate_settings

    seeds = load_generate_settings().seeds
    assert set(seeds.seeds("tuning")).isdisjoint(seeds.seeds("held_out"))
    assert bench_batch.held_out_seeds(4) == list(seeds.seeds("held_out"))[:4]
    with pytest.raises(ValueError, match="held-out seeds"):
        bench_batch.held_out_seeds(len(seeds.seeds("held_out")) + 1)


def test_plan_options_refuse_options_plan_does_not_have():
    from cobra_cli.cli import plan_option_names

    known = plan_option_names()
    assert {"--out", "--until", "--planner", "--seed", "--config"} <= known
    with pytest.raises(InvalidInput, match="has no option --no-such-option"):
        PlanOptions(extra="--no-such-option 1").args(known)
    assert PlanOptions(seed=None).args(known) == ()
    assert PlanOptions(until="path", seed=3, extra="--planner=astar").args(known) == (
        "--until", "path", "--seed", "3", "--planner=astar")


# ------------------------------------------------------------------------------------------------------
# the real pipeline on small generated maps: identical results on every executor

UNTIL = "path"


@pytest.fixture(scope="module")
def small_maps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("maps")
    for kind, seed in (("clutter", 1), ("corridor", 2), ("gap", 3)):
        gm = generate_map(kind, seed, settings=load_generate_settings(), world_settings=load_world_settings())
        (folder / f"{gm.name}.yaml").write_text(gm.text)
    (folder / "broken.yaml").write_text("bounds: [0, 0, 1]\nstart: [0.5, 0.5, 0]\ngoal: [0.6, 0.6]\n")
    return folder


def _run_cli(maps: Path, out: Path, *extra: str) -> list[dict[str, str]]:
    r = _cobra("batch", str(maps / "*.yaml"), "--out", str(out), "--until", UNTIL, *extra)
    assert r.returncode == 0, r.stderr
    assert "4 maps" in r.stdout
    return read_results(out / "results.csv")


def test_workers_1_2_and_dask_give_identical_results(small_maps, tmp_path):
    from dask.distributed import Client, LocalCluster

    one = _run_cli(small_maps, tmp_path / "w1", "--workers", "1")
    two = _run_cli(small_maps, tmp_path / "w2", "--workers", "2")
    with (
        LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):
        res = run_batch(
            [str(small_maps / "*.yaml")],
            tmp_path / "dask",
            scheduler=client,
            args=PlanOptions(until=UNTIL).args(),
            until=UNTIL,
            progress=False,
        )
    dask = read_results(res.results_csv)
    assert deterministic_columns(one) == deterministic_columns(two) == deterministic_columns(dask)
    by_map = {r["map"]: r for r in one}
    assert sorted(by_map) == [
        "broken",
        "clutter-moderate-s0001",
        "corridor-moderate-s0002",
        "gap-moderate-s0003",
    ]
    broken = by_map["broken"]
    assert broken["status"] == "invalid" and broken["error"].startswith("broken.yaml:1: bounds"), broken
    for name in ("clutter-moderate-s0001", "corridor-moderate-s0002", "gap-moderate-s0003"):
        assert by_map[name]["status"] == UNTIL, by_map[name]
        assert by_map[name]["error"] == ""
        assert float(by_map[name]["plan_wall_s"]) > 0
        assert (tmp_path / "w1" / "runs" / name / "plan.json").is_file()
    summary = json.loads((tmp_path / "w2" / "summary.json").read_text())
    assert summary["counts"] == {"invalid": 1, UNTIL: 3}
    assert summary["success_rate"] == pytest.approx(0.75)
    assert set(summary["by_family"]) == {"broken", "clutter-moderate", "corridor-moderate", "gap-moderate"}
    assert (tmp_path / "w2" / "batch.png").stat().st_size > 0


def test_dask_scheduler_address_from_the_command_line(small_maps, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=":0"
    ) as cluster:
        from typer.testing import CliRunner

        from cobra_cli.cli import app

        out = tmp_path / "addr"
        r = CliRunner().invoke(
            app,
            ["batch", str(small_maps / "gap-*.yaml"), "--out", str(out), "--until", UNTIL]
            + ["--scheduler", cluster.scheduler_address],
        )
    assert r.exit_code == 0, r.output
    rows = read_results(out / "results.csv")
    assert [(row["map"], row["status"]) for row in rows] == [("gap-moderate-s0003", UNTIL)]
    assert json.loads((out / "summary.json").read_text())["batch"]["executor"].startswith("dask:tcp://")


def test_unreachable_scheduler_is_invalid_input(small_maps, tmp_path):
    cfg = tmp_path / "batch.yaml"
    cfg.write_text("dask_connect_timeout_s: 1.0\n")
    r = _cobra(
        "batch", str(small_maps / "gap-*.yaml"), "--out", str(tmp_path / "o"), "--config", str(cfg),
        "--scheduler", "tcp://127.0.0.1:9",
    )  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --scheduler: cannot connect"), lines


def test_engine_replays_gait_plans_and_reports_the_simulated_outcome(tmp_path):
    import numpy as np

    maps = _fake_maps(tmp_path / "maps", ["far-gait-ok-cpg", "near-gait-ok-cpg-tight", "plain"])
    res = run_batch(
        [str(maps)], tmp_path / "out", workers=2, progress=False, program=FAKE, engine="model"
    )
    rows = {r.map: r for r in res.rows}
    far, near, plain = rows["far-gait-ok-cpg"], rows["near-gait-ok-cpg-tight"], rows["plain"]
    sim = json.loads((tmp_path / "out" / "runs" / "far-gait-ok-cpg" / "sim" / "sim.json").read_text())
    # the plan claimed "reached"; the replay on the engine decides: the goal 5 m away is not reached
    assert far.extra["plan_status"] == "reached" and far.status == "failed" and far.reached is False
    assert far.final_distance_m == pytest.approx(
        float(np.linalg.norm(np.asarray(sim["com"])[-1, :2] - [0.0, 5.0]))
    )
    assert far.traverse_time_s is None and far.corridor_violation_max_m == 0.0
    assert far.error == "goal not reached on the model engine"
    assert (near.status, near.reached, near.traverse_time_s, near.error) == ("reached", True, 0.0, "")
    assert near.corridor_violation_max_m > 0.3  # the 1.7 m body's box sticks out of a 0.6 m square
    assert plain.status == "corridor" and "engine" not in plain.extra  # no gait plan: nothing to replay
    assert res.summary["batch"]["engine"] == "model"


def test_ctrl_c_stops_the_batch_and_its_running_plans(tmp_path):
    import os
    import signal
    import time

    maps = _fake_maps(tmp_path / "maps", ["a-sleep", "b-sleep", "c-sleep"])
    script = (
        "import sys; from cobra_cli.batch.evaluate import run_batch; "
        f"run_batch([{str(maps)!r}], {str(tmp_path / 'out')!r}, workers=2, progress=False, program={FAKE!r})"
    )
    # SIGINT at its default in the batch: a shell ignores it in the jobs it starts in the background
    # (`cmd &`), and an ignored SIGINT is inherited, so the suite run that way never delivered the Ctrl-C
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def running_fakes() -> int:
        n = 0
        for pid in filter(str.isdigit, os.listdir("/proc")):
            if int(pid) == proc.pid:  # the batch itself (its -c script names the fake too)
                continue
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            n += str(maps).encode() in cmd and b"fake_plan.py" in cmd
        return n

    deadline = time.monotonic() + 30
    while running_fakes() < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert running_fakes() == 2  # two workers: two plans at once
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=20)  # well before the 60 s the fake plans sleep
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"the batch did not stop within 20 s of Ctrl-C; its stderr: {proc.communicate()[1][-2000:]}")
    assert proc.returncode != 0
    time.sleep(0.5)
    assert running_fakes() == 0
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_plan_started_during_ctrl_c_is_killed_too(tmp_path):
    """A plan process forked while Ctrl-C is being handled (not yet registered when kill_running ran)
    kills itself instead of keeping the interpreter waiting on it; allow_jobs() lifts that."""
    import time

    from cobra_cli.batch.runner import Job, _call, allow_jobs, kill_running

    job = Job(name="x", map_path=str(tmp_path / "x.yaml"), run_dir=str(tmp_path / "run"))
    sleeper = [sys.executable, "-c", "import time; time.sleep(30)"]
    kill_running()
    try:
        t0 = time.monotonic()
        rc, _err = _call(sleeper, job, timeout=60.0)
        assert rc is not None and rc < 0  # killed by a signal, long before its 30 s
        assert time.monotonic() - t0 < 10
    finally:
        allow_jobs()
    rc, _err = _call([sys.executable, "-c", "pass"], job, timeout=60.0)
    assert rc == 0  # jobs run again


def test_row_counts_the_gait_attempts():
    """A plan whose gait stage fell back to other paths (control/stage.py) reports how many loops ran."""
    plan = {"status": "reached", "metrics": {"reached": True, "final_distance_m": 0.1, "plan_wall_s": 9.0},
            "gait_attempts": [{"path": "shortest", "kept": False}, {"path": [0.85, 3.0], "kept": True}]}
    row = row_from_plan("m", plan)
    assert (row.gait_attempts, row.plan_wall_s, row.reached) == (2, 9.0, True)


def test_row_reads_the_goal_body_room():
    """results.csv carries plan.json's map.goal_body_room_m (None before the corridor stage)."""
    plan = {"status": "reached", "map": {"name": "m", "goal_body_room_m": 0.25},
            "metrics": {"reached": True, "final_distance_m": 0.1}}
    assert row_from_plan("m", plan).goal_body_room_m == 0.25
    assert row_from_plan("m", {"status": "path", "map": {"name": "m"}}).goal_body_room_m is None
