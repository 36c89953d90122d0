"""`cobra batch --repeats K`: jittered starts, the run columns and the success intervals over maps."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.batch.results import deterministic_columns, read_results, results_csv
from cobra_cli.batch.runner import (
    COLUMNS,
    Job,
    jittered_map,
    load_batch_settings,
    make_jobs,
    row_from_plan,
    start_jitter,
    tag_row,
)
from cobra_cli.batch.summary import plan_wall_times, rate_ci95, summarize, wilson_ci95
from cobra_cli.errors import InvalidInput
from cobra_cli.world.mapfile import load_world_settings

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = [ROOT / "maps" / "narrow_corridor.yaml", ROOT / "maps" / "scattered.yaml"]


def _cobra(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, timeout=600)


# ------------------------------------------------------------------------------------------------------
# the whole command on two bundled maps (stopped after the corridor stage to stay fast)


@pytest.fixture(scope="module")
def two_batches(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("repeats")
    outs = []
    for i in (1, 2):
        out = tmp / f"b{i}"
        r = _cobra("batch", *map(str, BUNDLED), "--out", str(out), "--repeats", "3", "--until", "corridor",
                   "--workers", "2")
        assert r.returncode == 0, r.stderr
        assert "2 maps x 3 runs" in r.stdout
        outs.append(out)
    return outs


def test_summary_has_runs_repeats_and_intervals_containing_the_rate(two_batches):
    s = json.loads((two_batches[0] / "summary.json").read_text())
    assert (s["maps"], s["runs"], s["repeats"]) == (2, 6, 3)
    assert s["batch"]["repeats"] == 3
    groups = [s, *s["by_family"].values()]
    assert set(s["by_family"]) == {"narrow-corridor", "scattered"}
    for g in groups:
        lo, hi = g["success_rate_ci95"]
        assert 0.0 <= lo <= g["success_rate"] <= hi <= 1.0, g
    for g in s["by_family"].values():
        assert (g["maps"], g["runs"], g["repeats"]) == (1, 3, 3)
    assert s["run0"]["runs"] == 2


def test_runs_differ_in_their_start_pose(two_batches):
    rows = read_results(two_batches[0] / "results.csv")
    assert [(r["map"], r["run"]) for r in rows] == [
        (m, str(k)) for m in ("narrow_corridor", "scattered") for k in range(3)
    ]
    st = load_batch_settings()
    for name, src in zip(("narrow_corridor", "scattered"), BUNDLED, strict=True):
        mine = [r for r in rows if r["map"] == name]
        offsets = {(r["start_dx_m"], r["start_dy_m"], r["start_dyaw_deg"]) for r in mine}
        assert len(offsets) == 3  # run 0 and two different jitters
        assert (mine[0]["start_dx_m"], mine[0]["start_dyaw_deg"]) == ("0", "0")
        import yaml

        x0, y0, yaw0 = yaml.safe_load(src.read_text())["start"]
        starts = []
        for r in mine:
            folder = name if r["run"] == "0" else f"{name}.run{r['run']}"
            plan = json.loads((two_batches[0] / "runs" / folder / "plan.json").read_text())
            sx, sy, syaw = plan["map"]["start"]
            assert sx - x0 == pytest.approx(float(r["start_dx_m"]), abs=1e-9)
            assert sy - y0 == pytest.approx(float(r["start_dy_m"]), abs=1e-9)
            assert math.degrees(syaw - yaw0) == pytest.approx(float(r["start_dyaw_deg"]), abs=1e-6)
            assert abs(sx - x0) <= st.start_jitter_xy_m and abs(math.degrees(syaw - yaw0)) <= st.start_jitter_yaw_deg
            assert plan["nominal_path"]  # the jittered map was planned, not refused
            starts.append((sx, sy, syaw))
        assert len(set(starts)) == 3


def test_the_same_command_twice_gives_the_same_results(two_batches):
    a, b = (deterministic_columns(read_results(out / "results.csv")) for out in two_batches)
    assert a == b
    sa, sb = (json.loads((out / "summary.json").read_text()) for out in two_batches)
    assert sa["success_rate_ci95"] == sb["success_rate_ci95"]


def test_repeats_below_one_are_refused(tmp_path):
    r = _cobra("batch", str(BUNDLED[0]), "--out", str(tmp_path / "o"), "--repeats", "0")
    assert r.returncode == 2 and "--repeats" in r.stderr
    with pytest.raises(InvalidInput, match="--repeats"):
        make_jobs(BUNDLED, tmp_path, repeats=0, settings=load_batch_settings())


# ------------------------------------------------------------------------------------------------------
# the jitter


def test_jitter_is_zero_for_run_0_bounded_and_reproducible():
    assert start_jitter("m", 0, 0.01, 1.0) == (0.0, 0.0, 0.0)
    draws = [start_jitter(f"clutter-moderate-s{i:04d}", k, 0.01, 1.0) for i in range(40) for k in (1, 2, 3)]
    arr = np.array(draws)
    assert np.all(np.abs(arr[:, :2]) <= 0.01) and np.all(np.abs(arr[:, 2]) <= 1.0)
    assert len(set(draws)) == len(draws)
    # spread over the whole range, not a few values near zero
    assert arr[:, 0].max() > 0.008 and arr[:, 0].min() < -0.008 and arr[:, 2].max() > 0.8
    assert start_jitter("m", 2, 0.01, 1.0) == start_jitter("m", 2, 0.01, 1.0)
    assert start_jitter("m", 2, 0.02, 2.0) == pytest.approx(tuple(2 * v for v in start_jitter("m", 2, 0.01, 1.0)),
                                                            abs=2e-6)


def test_jitter_does_not_depend_on_the_interpreter_hash_seed():
    code = "from cobra_cli.batch.runner import start_jitter; print(start_jitter('scattered', 1, 0.01, 1.0))"
    outs = {
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env={**os.environ, "PYTHONHASHSEED": seed}).stdout
        for seed in ("1", "2")
    }
    assert len(outs) == 1


def test_jittered_copy_moves_only_the_start(tmp_path):
    import yaml

    src = tmp_path / "m.yaml"
    src.write_text("bounds: [0, 0, 4, 4]\nstart: [2, 2, 0.5]  # comment\ngoal: [3, 3]\n")
    job = Job(name="m", map_path=str(src), run_dir=str(tmp_path / "run"), run=1,
              start_jitter=(0.004, -0.003, 0.5))
    (tmp_path / "run").mkdir()
    copy = Path(jittered_map(job))
    assert copy.name == "m.yaml" and copy.parent == tmp_path / "run"
    data = yaml.safe_load(copy.read_text())
    assert data["start"] == pytest.approx([2.004, 1.997, 0.5 + math.radians(0.5)])
    assert (data["name"], data["bounds"], data["goal"]) == ("m", [0, 0, 4, 4], [3, 3])
    # run 0, and a map whose start cannot be read, are planned as they are (cobra plan refuses those)
    assert jittered_map(Job(name="m", map_path=str(src), run_dir=str(tmp_path / "r0"))) == str(src)
    bad = tmp_path / "bad.yaml"
    bad.write_text("bounds: [0, 0, 1]\nstart: [0.5, 0.5]\n")
    assert jittered_map(Job(name="bad", map_path=str(bad), run_dir=str(tmp_path / "rb"), run=1,
                            start_jitter=(0.001, 0.0, 0.0))) == str(bad)


def test_jobs_per_map_and_their_folders(tmp_path):
    jobs = make_jobs(BUNDLED, tmp_path, repeats=3, settings=load_batch_settings())
    assert [(j.name, j.run) for j in jobs] == [(n, k) for n in ("narrow_corridor", "scattered") for k in range(3)]
    assert [Path(j.run_dir).name for j in jobs[:3]] == ["narrow_corridor", "narrow_corridor.run1",
                                                        "narrow_corridor.run2"]
    assert jobs[0].start_jitter == (0.0, 0.0, 0.0) and jobs[1].start_jitter != jobs[2].start_jitter


# ------------------------------------------------------------------------------------------------------
# results.csv and summary.json with repeats


def _rows(outcomes: dict[str, list[tuple[str, float | None]]]):
    rows = []
    for name, runs in outcomes.items():
        for k, (status, viol) in enumerate(runs):
            job = Job(name=name, map_path="", run_dir="", run=k, start_jitter=start_jitter(name, k, 0.01, 1.0))
            plan = {"status": status, "metrics": {"corridor_violation_max_m": viol}}
            rows.append(tag_row(row_from_plan(name, plan), job))
    return rows


def test_results_csv_has_a_run_column_and_is_sorted_by_map_and_run():
    rows = _rows({"clutter-moderate-s0002": [("reached", 0.0)] * 2, "clutter-moderate-s0001": [("failed", 0.0)] * 2})
    text = results_csv(list(reversed(rows)))
    lines = text.splitlines()
    assert lines[0].split(",") == list(COLUMNS) and COLUMNS[:2] == ("map", "run")
    assert [ln.split(",")[:2] for ln in lines[1:]] == [
        ["clutter-moderate-s0001", "0"], ["clutter-moderate-s0001", "1"],
        ["clutter-moderate-s0002", "0"], ["clutter-moderate-s0002", "1"],
    ]


def test_summary_counts_maps_runs_and_the_rate_within_the_corridor():
    rows = _rows({
        "clutter-moderate-s0001": [("reached", 0.0), ("reached", 0.01), ("failed", 0.0)],
        "clutter-moderate-s0002": [("reached", 0.0)] * 3,
        "gap-moderate-s0003": [("failed", None)] * 3,
    })
    s = summarize(rows, None)
    assert (s["maps"], s["runs"], s["repeats"], s["successes"]) == (3, 9, 3, 5)
    assert s["success_rate"] == pytest.approx(5 / 9)
    assert s["success_rate_within_corridor"] == pytest.approx(4 / 9)
    for key in ("success_rate", "success_rate_within_corridor"):
        lo, hi = s[key + "_ci95"]
        assert lo <= s[key] <= hi and hi - lo > 0.2  # three maps that disagree: a wide interval
    cm = s["by_family"]["clutter-moderate"]
    assert (cm["maps"], cm["runs"], cm["successes"], cm["successes_within_corridor"]) == (2, 6, 5, 4)
    gap = s["by_family"]["gap-moderate"]
    assert gap["success_rate_ci95"] == pytest.approx(wilson_ci95(0, 3))  # one map: Wilson over its runs
    assert s["run0"]["runs"] == 3 and s["run0"]["successes"] == 2
    assert "run0" not in summarize([r for r in rows if r.run == 0], None)


# ------------------------------------------------------------------------------------------------------
# the interval


def test_all_success_and_all_failure_give_degenerate_intervals():
    assert rate_ci95([3] * 10, [3] * 10) == [1.0, 1.0]
    assert rate_ci95([0] * 10, [3] * 10) == [0.0, 0.0]
    assert rate_ci95([], []) is None


@pytest.mark.parametrize("seed", range(20))
def test_the_interval_contains_the_rate(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 60))
    runs = rng.integers(1, 4, size=m)
    succ = rng.binomial(runs, rng.uniform(0, 1))
    lo, hi = rate_ci95(succ, runs)
    assert 0.0 <= lo <= succ.sum() / runs.sum() <= hi <= 1.0


def test_the_interval_is_deterministic_and_narrows_with_more_maps():
    pattern_s, pattern_n = [3, 3, 0, 2, 1], [3, 3, 3, 3, 3]
    few = rate_ci95(pattern_s * 2, pattern_n * 2)
    many = rate_ci95(pattern_s * 10, pattern_n * 10)
    assert few == rate_ci95(pattern_s * 2, pattern_n * 2)
    assert few[0] <= 0.6 <= few[1] and many[0] <= 0.6 <= many[1]
    assert many[1] - many[0] < 0.6 * (few[1] - few[0])  # 5x the maps: about 1/sqrt(5) of the width


def test_related_runs_widen_the_interval_beyond_independent_trials():
    """Half the maps always succeed, half never: 30 runs carry the information of 10 maps."""
    lo, hi = rate_ci95([3] * 5 + [0] * 5, [3] * 10)
    wlo, whi = wilson_ci95(15, 30)
    assert hi - lo > 1.3 * (whi - wlo)
    # and the bootstrap agrees with the binomial spread over 10 maps (+-1.96 sqrt(0.25 / 10) = +-0.31)
    assert hi - lo == pytest.approx(2 * 1.96 * math.sqrt(0.25 / 10), abs=0.12)


def test_wilson_interval_known_values():
    lo, hi = wilson_ci95(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    lo, hi = wilson_ci95(3, 3)
    assert hi == 1.0 and lo == pytest.approx(0.4385, abs=1e-4)
    assert wilson_ci95(0, 0) is None


def test_figure_draws_the_intervals():
    from matplotlib.container import ErrorbarContainer

    from cobra_cli.viz.batch_fig import batch_figure

    rows = _rows({"clutter-moderate-s0001": [("reached", 0.0), ("failed", 0.0)],
                  "clutter-moderate-s0002": [("reached", 0.02), ("reached", 0.0)]})
    s = summarize(rows, None)
    fig = batch_figure(s, plan_wall_times(rows))
    bars = [c for c in fig.axes[0].containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 2  # reached, and reached inside the corridor, for the one family
    lo, hi = s["by_family"]["clutter-moderate"]["success_rate_ci95"]
    segs = bars[0].lines[2][0].get_segments()
    assert segs[0][:, 1] == pytest.approx([lo, hi])


def test_results_csv_reads_back_into_the_same_summary(tmp_path):
    from cobra_cli.batch.results import rows_from_results, write_results

    rows = _rows({"clutter-moderate-s0001": [("reached", 0.0), ("reached", 0.01), ("failed", 0.0)],
                  "clutter-moderate-s0002": [("reached", 0.0), ("failed", None), ("reached", 0.0)]})
    back = rows_from_results(write_results(tmp_path / "results.csv", rows))
    assert [(r.map, r.run, r.status, r.reached, r.corridor_violation_max_m, r.start_dx_m) for r in back] == [
        (r.map, r.run, r.status, r.reached, r.corridor_violation_max_m, r.start_dx_m) for r in rows
    ]
    a, b = summarize(rows, None), summarize(back, None)
    for key in ("success_rate", "success_rate_ci95", "success_rate_within_corridor_ci95", "by_family"):
        assert a[key] == b[key]


def test_jittered_bundled_maps_stay_valid(tmp_path):
    """The jitter (1 cm, 1 degree) is far inside the loader's margins on every bundled map."""
    from cobra_cli.world.mapfile import parse_map

    maps = sorted((ROOT / "maps").glob("*.yaml"))
    assert maps
    for job in make_jobs(maps, tmp_path, repeats=3, settings=load_batch_settings()):
        Path(job.run_dir).mkdir(parents=True, exist_ok=True)
        path = jittered_map(job)
        assert (path != job.map_path) == (job.run > 0)
        world = parse_map(Path(path).read_text(), path, settings=load_world_settings())
        assert world.start[0] == pytest.approx(
            parse_map(Path(job.map_path).read_text(), job.map_path, settings=load_world_settings()).start[0] + job.start_jitter[0], abs=1e-9)


def test_medians_over_the_successful_runs():
    def plan(status, t):
        return {"status": status, "metrics": {"traverse_time_s": t, "corridor_violation_max_m": 0.0}}

    rows = [row_from_plan(f"clutter-moderate-s000{i}", p) for i, p in enumerate(
        [plan("reached", 10.0), plan("reached", 20.0), plan("failed", 150.0), plan("failed", 150.0)])]
    s = summarize(rows, None)
    assert s["medians"]["traverse_time_s"] == pytest.approx(85.0)
    assert s["medians_success"]["traverse_time_s"] == pytest.approx(15.0)
