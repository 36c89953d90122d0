"""cobra export-gait: each format read back against the plan's joint trajectory; units; resampling;
limits (error and --clamp); bad plans (exit 2); atomic writes."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cobra_cli.errors import InvalidInput, LimitViolation
from cobra_cli.export.formats import from_ticks
from cobra_cli.export.gait_export import export_gait
from cobra_cli.export.limits import clamp, find_violations
from cobra_cli.export.trajectory import load_export_settings, resample
from cobra_cli.robot.cpg import (
    CPG,
    CPGParams,
    CPGSchedule,
    JointTrajectory,
    load_cpg_settings,
    run_schedule,
    start_state,
)
from cobra_cli.robot.description import load_description
from tests.export.export_cli import err_line as _err_line
from tests.export.export_cli import ok as _ok
from tests.export.export_cli import run_export as _run

DESC = load_description()
N = DESC.n_joints
CPG_SETTINGS = load_cpg_settings()


def _params(a_pitch: float, a_yaw: float, f_hz: float, dphi: float) -> CPGParams:
    a = np.array([a_pitch if ax == "pitch" else a_yaw for ax in DESC.axes])
    return CPGParams(a, np.full(N, 2 * math.pi * f_hz), np.full(N - 1, dphi))


def _schedule(scale: float = 1.0) -> CPGSchedule:
    rows = [
        _params(0.2 * scale, 0.25 * scale, 0.5, 0.6),
        _params(0.15 * scale, 0.3 * scale, 0.45, -0.5),
        _params(0.25 * scale, 0.1 * scale, 0.55, 0.7),
    ]
    return CPGSchedule(np.array([0.0, 1.5, 2.75]), np.vstack([p.as_vector() for p in rows]))


def _closed_loop_joints(schedule: CPGSchedule, duration: float):
    """Joints as the planner's plant records them: x <- step(x, u) and q = joints(x, u) per CPG step."""
    cpg = CPG(N, CPG_SETTINGS)
    n = int(round(duration / cpg.dt))
    U = schedule.step_inputs(n + 1, cpg.dt)
    x = start_state(cpg, schedule)  # the planner's convention: straight body, phases locked
    t, q, qd = [], [], []
    for k in range(n + 1):
        qk, qdk, _ = cpg.joints(x, U[k])
        t.append(k * cpg.dt)
        q.append(qk)
        qd.append(qdk)
        x = cpg.step(x, U[k])
    return np.array(t), np.array(q), np.array(qd)


def make_plan(path: Path, schedule: CPGSchedule, duration: float, **over) -> dict:
    t, q, _ = _closed_loop_joints(schedule, duration)
    U = schedule.U
    plan = {
        "format": "cobra-plan/1",
        "status": "reached",
        "map": {"name": "test-map", "file": "maps/x.yaml"},
        "cpg": {
            "t": schedule.t.tolist(),
            "amplitude": U[:, :N].tolist(),
            "frequency": U[:, N : 2 * N].tolist(),
            "phase": U[:, 2 * N :].tolist(),
        },
        "joints": {"rate_hz": 200.0, "names": DESC.joint_names, "t": t.tolist(), "q": q.tolist()},
    }
    plan.update(over)
    path.write_text(json.dumps(plan))
    return plan


@pytest.fixture
def plan(tmp_path):
    p = tmp_path / "plan.json"
    data = make_plan(p, _schedule(), 4.0)
    return p, data


def test_plan_schedule_within_limits():
    """The fixture's gait is meant to be within the servo limits (else the format tests test nothing)."""
    tr, _ = run_schedule(CPG(N, CPG_SETTINGS), _schedule(), 4.0)
    assert not find_violations(tr, DESC)


def test_csv_reads_back_equal_to_plan_joints(plan, tmp_path):
    p, data = plan
    out = tmp_path / "g.csv"
    _ok(_run(p, "-o", out))
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["t", *[f"J{i}" for i in range(1, 12)]]
    arr = np.array(rows[1:], dtype=float)
    q_plan = np.array(data["joints"]["q"])
    assert arr.shape == (len(q_plan), 12)
    np.testing.assert_allclose(arr[:, 0], data["joints"]["t"], atol=1e-9)
    np.testing.assert_allclose(arr[:, 1:], q_plan, rtol=0, atol=1e-12)


def test_json_reads_back(plan, tmp_path):
    p, data = plan
    out = tmp_path / "g.json"
    _ok(_run(p, "-o", out, "--format", "json"))
    g = json.loads(out.read_text())
    assert g["format"] == "cobra-gait/1"
    assert g["robot"] == "COBRA" and g["units"] == "rad" and g["rate_hz"] == 200.0
    assert g["source"]["kind"] == "plan" and g["source"]["map"] == "test-map"
    assert g["joint_names"] == DESC.joint_names and g["servo_ids"] == DESC.servo_ids.tolist()
    assert g["clamped"] is False
    np.testing.assert_allclose(g["positions"], data["joints"]["q"], atol=1e-12)
    np.testing.assert_allclose(g["t"], data["joints"]["t"], atol=1e-9)
    # velocities: the CPG's eq. (8) derivative, consistent with the positions' finite differences
    _, _, qd = _closed_loop_joints(_schedule(), 4.0)
    np.testing.assert_allclose(g["velocities"], qd, atol=1e-9)
    q = np.array(g["positions"])
    fd = (q[2:] - q[:-2]) / (2 / 200)
    err = np.max(np.abs(fd - np.array(g["velocities"])[1:-1]), axis=1)  # at samples 1..T-2
    # theta' jumps where the schedule switches (t = 1.5, 2.75 s: samples 300, 550), so q' does too
    near_switch = np.zeros(len(err), bool)
    for k in (300, 550):
        near_switch[k - 2 : k + 1] = True
    assert np.max(err[~near_switch]) < 0.02
    assert np.max(err[near_switch]) > 0.1  # the jump is real (else this check would be vacuous)


def test_ros2_reads_back(plan, tmp_path):
    p, data = plan
    out = tmp_path / "g.yaml"
    _ok(_run(p, "-o", out))  # format from the suffix
    doc = yaml.safe_load(out.read_text())
    assert doc["joint_names"] == DESC.joint_names
    pts = doc["points"]
    assert len(pts) == len(data["joints"]["t"])
    q = np.array([pt["positions"] for pt in pts])
    np.testing.assert_allclose(q, data["joints"]["q"], atol=1e-12)
    assert all(isinstance(v, float) for pt in pts[:50] for v in pt["velocities"])
    t = np.array([pt["time_from_start"]["sec"] + pt["time_from_start"]["nanosec"] * 1e-9 for pt in pts])
    np.testing.assert_allclose(t, data["joints"]["t"], atol=1e-9)
    assert all(0 <= pt["time_from_start"]["nanosec"] < 1_000_000_000 for pt in pts)
    assert pts[-1]["time_from_start"] == {"sec": 4, "nanosec": 0}


def test_units_deg_and_ticks(plan, tmp_path):
    p, data = plan
    q_plan = np.array(data["joints"]["q"])
    _ok(_run(p, "-o", tmp_path / "d.csv", "--units", "deg"))
    deg = np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=1)[:, 1:]
    np.testing.assert_allclose(deg, np.degrees(q_plan), atol=1e-10)
    _ok(_run(p, "-o", tmp_path / "t.csv", "--units", "ticks"))
    lines = (tmp_path / "t.csv").read_text().splitlines()[1:]
    ticks = [[int(v) for v in ln.split(",")[1:]] for ln in lines]  # integers, int() would fail on "1.0"
    back = from_ticks(np.array(ticks), DESC)
    assert np.max(np.abs(back - q_plan)) <= math.pi / DESC.ticks_per_rev + 1e-12  # half a tick
    assert np.array(ticks)[0].tolist() == [2048] * N  # straight body at rest
    _ok(_run(p, "-o", tmp_path / "t.json", "--units", "ticks"))
    g = json.loads((tmp_path / "t.json").read_text())
    assert g["units"] == "ticks" and all(isinstance(v, int) for row in g["positions"] for v in row)
    assert g["positions"] == ticks
    assert g["ticks"]["ticks_per_rev"] == 4096


def test_ticks_direction_and_offset():
    desc = dataclasses.replace(
        DESC,
        servo_direction=np.array([1, -1] * 5 + [1]),
        servo_zero_offset=np.arange(N) * 10 - 50,
    )
    sched = _schedule()
    res = export_gait(gait="x", duration_s=1.0, units="ticks", fmt="json", desc=desc, gaits=_gaits(sched), cpg_settings=load_cpg_settings(), settings=load_export_settings())
    tr, _ = run_schedule(CPG(N, CPG_SETTINGS), CPGSchedule.ramped_start(sched.params_at(0, N), CPG_SETTINGS), 1.0)
    expect = np.rint(2048 + desc.servo_direction * tr.q * 4096 / (2 * math.pi) + desc.servo_zero_offset)
    np.testing.assert_array_equal(res.servo.positions, expect.astype(int))
    assert np.max(np.abs(from_ticks(res.servo.positions, desc) - tr.q)) <= math.pi / 4096 + 1e-12


def _gaits(schedule: CPGSchedule):
    from cobra_cli.robot.gaits import Gait

    return {"x": Gait(name="x", description="test gait", params=schedule.params_at(0, N))}


def test_preset_equals_run_schedule():
    sched = _schedule()
    res = export_gait(gait="x", duration_s=2.0, fmt="csv", gaits=_gaits(sched), desc=load_description(), cpg_settings=load_cpg_settings(), settings=load_export_settings())
    tr, _ = run_schedule(CPG(N, CPG_SETTINGS), CPGSchedule.ramped_start(sched.params_at(0, N), CPG_SETTINGS), 2.0)
    np.testing.assert_array_equal(res.servo.positions, tr.q)
    assert res.servo.metadata["source"] == {
        "kind": "preset",
        "gait": "x",
        "description": "test gait",
        "duration_s": 2.0,
    }
    assert len(res.servo.t) == 401


def test_preset_cli_with_real_presets(tmp_path):
    from cobra_cli.robot.gaits import load_gaits

    name = next(iter(load_gaits(desc=load_description())))
    out = tmp_path / "p.json"
    res = _ok(_run("--gait", name, "--duration", "3", "-o", out, "--clamp"))
    g = json.loads(out.read_text())
    assert g["source"]["gait"] == name and len(g["t"]) == 601
    # clamped or not, every exported sample is within the limits
    tr = JointTrajectory(np.array(g["t"]), np.array(g["positions"]), np.array(g["velocities"]))
    assert not find_violations(tr, DESC)
    assert g["clamped"] == bool(g["clamping"]) and (("warning: clamped" in res.stderr) == g["clamped"])


def test_resample_passes_through_cpg_samples_and_is_accurate(plan, tmp_path):
    p, data = plan
    q_plan = np.array(data["joints"]["q"])
    _ok(_run(p, "-o", tmp_path / "r50.csv", "--rate", "50"))
    r50 = np.loadtxt(tmp_path / "r50.csv", delimiter=",", skiprows=1)
    assert len(r50) == 201
    np.testing.assert_allclose(r50[:, 1:], q_plan[::4], atol=1e-12)  # 50 Hz instants are CPG instants
    # 1 kHz: compare with the same CPG discretised exactly at 1 kHz (same ZOH inputs, switching at the
    # same instants, so it is the continuous solution at the 1 kHz instants)
    res = export_gait(plan=p, rate_hz=1000.0, fmt="json", desc=load_description(), cpg_settings=load_cpg_settings(), settings=load_export_settings())
    fine, _ = run_schedule(CPG(N, CPG_SETTINGS, dt=1e-3), _schedule(), 4.0)
    assert res.servo.positions.shape == fine.q.shape
    err_q = np.max(np.abs(res.servo.positions - fine.q))
    err_qd = np.max(np.abs(res.servo.velocities - fine.qd))
    assert err_q < 1e-6, err_q  # measured 1.3e-7 rad
    assert err_qd < 1e-3, err_qd  # measured 8.4e-5 rad/s
    assert "cubic Hermite" in res.servo.metadata["resampling"]


def test_resample_function_shapes():
    t = np.arange(11) / 10
    q = np.sin(t)[:, None] * np.ones((1, 3))
    tr = JointTrajectory(t, q, np.cos(t)[:, None] * np.ones((1, 3)))
    r = resample(tr, 33.0)
    assert r.t[0] == 0 and r.t[-1] <= 1.0 and len(r.t) == 34
    np.testing.assert_allclose(r.q[:, 0], np.sin(r.t), atol=1e-5)
    np.testing.assert_allclose(r.qd[:, 0], np.cos(r.t), atol=1e-3)


# ---- limits --------------------------------------------------------------------------------------------


@pytest.fixture
def fast_plan(tmp_path):
    """A plan whose gait exceeds the servo velocity limit (large amplitude, 1 Hz)."""
    sched = CPGSchedule(np.array([0.0]), _params(0.9, 1.2, 1.0, 0.6).as_vector()[None, :])
    p = tmp_path / "fast.json"
    make_plan(p, sched, 3.0)
    return p


def test_velocity_limit_is_an_error(fast_plan, tmp_path):
    out = tmp_path / "g.json"
    line = _err_line(_run(fast_plan, "-o", out), 1)
    assert "velocity" in line and "exceeds the velocity limit 3.1000 rad/s" in line
    assert line.startswith("error: J") and " at t = " in line and "--clamp" in line
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [fast_plan]  # no temporary left behind


def test_clamp_clamps_warns_and_records(fast_plan, tmp_path):
    out = tmp_path / "g.json"
    res = _ok(_run(fast_plan, "-o", out, "--clamp"))
    assert "warning: clamped" in res.stderr
    g = json.loads(out.read_text())
    assert g["clamped"] is True
    kinds = {c["kind"] for c in g["clamping"]}
    assert "velocity" in kinds
    assert all(c["value"] and c["limit"] and c["samples"] > 0 for c in g["clamping"])
    q, qd, t = np.array(g["positions"]), np.array(g["velocities"]), np.array(g["t"])
    assert np.all(np.abs(qd) <= DESC.velocity_limit + 1e-9)
    assert np.all(np.abs(np.diff(q, axis=0)) <= DESC.velocity_limit * np.diff(t)[:, None] + 1e-9)
    assert np.all(q <= DESC.q_max) and np.all(q >= DESC.q_min)


def test_position_limit_error_and_clamp():
    desc = dataclasses.replace(DESC, q_max=np.full(N, 0.15), q_min=np.full(N, -0.2))
    sched = _schedule()
    with pytest.raises(
        LimitViolation,
        match=r"^J\d+ at t = [\d.]+ s: position [\d.]+ rad exceeds the upper limit 0\.1500 rad",
    ) as ei:
        export_gait(gait="x", duration_s=3.0, desc=desc, gaits=_gaits(sched), cpg_settings=load_cpg_settings(), settings=load_export_settings())
    assert "more joint limit" in str(ei.value)
    res = export_gait(gait="x", duration_s=3.0, desc=desc, gaits=_gaits(sched), clamp_limits=True, fmt="json", cpg_settings=load_cpg_settings(), settings=load_export_settings())
    assert res.servo.positions.max() <= 0.15 and res.servo.positions.min() >= -0.2
    assert res.servo.metadata["clamped"] and {c["kind"] for c in res.servo.metadata["clamping"]} == {
        "position"
    }
    assert res.warnings and "clamped" in res.warnings[0]


def test_clamp_function_rate_limits():
    t = np.arange(5) * 0.1
    q = np.array([[0.0], [1.0], [1.0], [2.0], [-2.0]]) * np.ones((1, N))
    tr = JointTrajectory(t, q, np.zeros_like(q))
    desc = dataclasses.replace(
        DESC, q_max=np.full(N, 1.5), q_min=np.full(N, -1.5), velocity_limit=np.full(N, 3.0)
    )
    out, v = clamp(tr, desc)
    for j in range(N):
        np.testing.assert_allclose(out.q[:, j], [0.0, 0.3, 0.6, 0.9, 0.6])
    assert {x.kind for x in v} == {"position"} and len(v) == N
    assert not find_violations(out, desc)


def test_limits_unchanged_file_on_failure(fast_plan, tmp_path):
    out = tmp_path / "keep.csv"
    out.write_text("previous\n")
    _err_line(_run(fast_plan, "-o", out), 1)
    assert out.read_text() == "previous\n"


# ---- bad plans and options (exit 2) ---------------------------------------------------------------------


def _tamper(data: dict, fn) -> dict:
    d = json.loads(json.dumps(data))
    fn(d)
    return d


BAD = [
    (
        "wrong_format",
        lambda d: d.update(format="cobra-gait/1"),
        r"format: expected one of 'cobra-plan/1', 'cobra-plan/2', got \"cobra-gait/1\"",
    ),
    ("no_format", lambda d: d.pop("format"), r"format: expected one of 'cobra-plan/1', 'cobra-plan/2', got null"),
    (
        "no_cpg",
        lambda d: (d.pop("cpg"), d.update(status="corridor")),
        r"cpg: missing, the plan has no gait \(plan status 'corridor'",
    ),
    ("no_joints", lambda d: d.pop("joints"), r"joints: missing"),
    (
        "amplitude_cols",
        lambda d: d["cpg"].update(amplitude=[[0.1] * 10] * 3),
        r"cpg\.amplitude: expected a non-empty list of rows of 11 numbers",
    ),
    (
        "phase_cols",
        lambda d: d["cpg"].update(phase=[[0.1] * 11] * 3),
        r"cpg\.phase: expected a non-empty list of rows of 10 numbers",
    ),
    (
        "rows_mismatch",
        lambda d: d["cpg"].update(t=[0.0, 1.0]),
        r"cpg: t, amplitude, frequency and phase must have the same number of rows",
    ),
    (
        "t_decreasing",
        lambda d: d["cpg"].update(t=[0.0, 2.0, 1.0]),
        r"cpg\.t: must start at 0 and never decrease",
    ),
    (
        "nan",
        lambda d: d["cpg"]["frequency"][1].__setitem__(3, float("nan")),
        r"cpg\.frequency: values must be finite",
    ),
    (
        "string",
        lambda d: d["cpg"]["amplitude"][0].__setitem__(0, "x"),
        r"cpg\.amplitude: expected a list of 11-number rows",
    ),
    ("bool", lambda d: d["cpg"]["amplitude"][0].__setitem__(0, True), r"cpg\.amplitude: expected numbers"),
    (
        "names",
        lambda d: d["joints"].update(names=[f"q{i}" for i in range(11)]),
        r"joints\.names: expected \['J1'",
    ),
    (
        "rate",
        lambda d: d["joints"].update(rate_hz=100.0),
        r"joints\.rate_hz: the plan was made at 100 Hz, the CPG runs at 200 Hz",
    ),
    ("q_len", lambda d: d["joints"]["q"].pop(), r"joints: t has \d+ samples but q has \d+"),
    (
        "tampered_q",
        lambda d: d["joints"]["q"][300].__setitem__(4, 0.5),
        r"joints\.q: the plan's CPG schedule regenerates J5 = .* at t = 1\.500 s but the plan recorded 0\.500000 rad",
    ),
    (
        "too_long",
        lambda d: d["joints"].update(t=[0.0, 5000.0], q=[[0.0] * 11] * 2),
        r"joints\.t: 5000 s is longer than the 3600 s accepted",
    ),
    (
        "off_grid",
        lambda d: d["joints"].update(t=[0.0, 0.0123], q=[[0.0] * 11] * 2),
        r"joints\.t: samples are not on the 200 Hz CPG grid",
    ),
    ("top_list", None, r"expected a JSON object"),
]


@pytest.mark.parametrize("case,fn,pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_plan_exit_2(plan, tmp_path, case, fn, pattern):
    p, data = plan
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([1, 2]) if fn is None else json.dumps(_tamper(data, fn)))
    out = tmp_path / "g.csv"
    line = _err_line(_run(bad, "-o", out), 2)
    import re

    assert re.match(r"error: " + re.escape(str(bad)) + ": " + pattern, line), line
    assert not out.exists()


@pytest.mark.parametrize(
    "content,needle",
    [
        (None, "plan file not found"),
        ('{"format": ', ":1: not valid JSON"),
        ("", "not valid JSON"),
        (b"\xff\x00\x12", "not UTF-8 text"),
        ("format: cobra-plan/1\n", "not valid JSON"),
    ],
    ids=["missing", "truncated", "empty", "binary", "yaml"],
)
def test_missing_or_corrupt_plan_exit_2(tmp_path, content, needle):
    p = tmp_path / "plan.json"
    if isinstance(content, bytes):
        p.write_bytes(content)
    elif content is not None:
        p.write_text(content)
    out = tmp_path / "g.csv"
    line = _err_line(_run(p, "-o", out), 2)
    assert line.startswith(f"error: {p}") and needle in line
    assert not out.exists()


def test_plan_directory_exit_2(tmp_path):
    assert "is a directory" in _err_line(_run(tmp_path, "-o", tmp_path / "g.csv"), 2)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["-o", "g.csv"], "give either a PLAN.json or --gait"),
        (["--gait", "forward", "-o", "g.csv"], "--duration: required with --gait"),
        (["--gait", "forward", "--duration", "0", "-o", "g.csv"], "--duration: must be > 0"),
        (["--gait", "forward", "--duration", "nan", "-o", "g.csv"], "--duration: must be > 0"),
        (["--gait", "no-such-gait", "--duration", "1", "-o", "g.csv"], "--gait: unknown gait 'no-such-gait'"),
        (["--gait", "forward", "--duration", "1", "--rate", "0", "-o", "g.csv"], "--rate: must be between"),
        (
            ["--gait", "forward", "--duration", "1", "-o", "g.txt"],
            "--format: not given and cannot be inferred",
        ),
    ],
    ids=["neither", "no_duration", "zero_duration", "nan_duration", "unknown_gait", "rate", "suffix"],
)
def test_option_errors_exit_2(tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    line = _err_line(_run(*args), 2)
    assert needle in line, line
    assert not any(tmp_path.iterdir())


def test_plan_and_gait_together_refused(plan, tmp_path):
    p, _ = plan
    line = _err_line(_run(p, "--gait", "forward", "--duration", "1", "-o", tmp_path / "g.csv"), 2)
    assert "not both" in line


def test_failed_status_warns(tmp_path):
    p = tmp_path / "plan.json"
    make_plan(p, _schedule(), 2.0, status="failed")
    res = _ok(_run(p, "-o", tmp_path / "g.csv"))
    assert "warning: plan status is 'failed'" in res.stderr


def test_api_refuses_bad_units():
    with pytest.raises(InvalidInput, match="--units"):
        export_gait(gait="x", duration_s=1.0, units="furlongs", gaits=_gaits(_schedule()), desc=load_description(),
                    cpg_settings=load_cpg_settings(), settings=load_export_settings())


@pytest.mark.parametrize("fast", [False, True], ids=["corrupt_plan", "limit"])
def test_real_entry_point(tmp_path, fast_plan, fast):
    """The installed ``cobra`` script: one line on stderr, exit 2 / 1, no traceback, no file."""
    import subprocess
    import sys

    cobra = Path(sys.executable).with_name("cobra")
    p = fast_plan
    if not fast:
        p = tmp_path / "broken.json"
        p.write_text('{"format": "cobra-plan/1", "cpg": [}')
    out = tmp_path / "g.json"
    proc = subprocess.run(
        [str(cobra), "export-gait", str(p), "-o", str(out)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == (1 if fast else 2)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr
    assert not out.exists()


def test_plan_without_joints_but_duration_exports_with_warning(plan, tmp_path):
    p, data = plan
    d = _tamper(data, lambda d: (d.pop("joints"), d["cpg"].update(duration_s=4.0)))
    p2 = tmp_path / "nojoints.json"
    p2.write_text(json.dumps(d))
    out = tmp_path / "g.csv"
    res = _ok(_run(p2, "-o", out))
    assert "without checking it against the simulation" in res.stderr
    arr = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(arr[:, 1:], data["joints"]["q"], atol=1e-12)


def test_config_sections_are_used(plan, tmp_path):
    p, _ = plan
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("cpg: {rate_hz: 200.0, mu: 5.0, gamma: 20.0}\n")
    line = _err_line(_run(p, "-o", tmp_path / "g.csv", "--config", cfg), 2)
    assert "CPG settings differ from the planner's" in line
    cfg.write_text("export: {max_duration_s: 2.0}\n")
    line = _err_line(_run(p, "-o", tmp_path / "g.csv", "--config", cfg), 2)
    assert "joints.t: 4 s is longer than the 2 s accepted" in line
    cfg.write_text("max_duration_s: 10.0\nmatch_tolerance_rad: 1.0e-3\n")  # no sections: export settings
    _ok(_run(p, "-o", tmp_path / "g.csv", "--config", cfg))
