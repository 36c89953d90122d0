"""cobra export-gait --format rosbag: the bag read back with rosbags and, independently, with the mcap
library's reader and its ROS 2 decoder (counts, types, times, joint samples against the CSV export to
1e-9 rad); the plan's scene; --gait, --rate, --clamp, --start-stamp, --storage; refusals (exit 2, one
line, nothing left behind); atomic writes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.export import rosbag as rb
from cobra_cli.robot.cpg import CPG, CPGParams, CPGSchedule, load_cpg_settings, run_schedule
from cobra_cli.robot.description import load_description
from cobra_cli.sim.mjcf import load_mujoco_settings
from cobra_cli.sim.urdf import urdf_xml
from cobra_cli.world.mapfile import load_world_settings
from tests.export.export_cli import err_line as _err_line
from tests.export.export_cli import ok as _ok
from tests.export.export_cli import run_export as _run

DESC = load_description()
N = DESC.n_joints
TRAJ_TOPIC = "/joint_trajectory_controller/joint_trajectory"
PLAN_TOPICS = {rb.TF, rb.NOMINAL_PATH, rb.CORRIDOR, rb.OBSTACLES, rb.GOAL}
JOINT_TOPICS = {TRAJ_TOPIC, rb.JOINT_STATES, rb.ROBOT_DESCRIPTION}


# ---- plans -----------------------------------------------------------------------------------------------


def _params(a_pitch: float, a_yaw: float, f_hz: float, dphi: float) -> CPGParams:
    a = np.array([a_pitch if ax == "pitch" else a_yaw for ax in DESC.axes])
    return CPGParams(a, np.full(N, 2 * math.pi * f_hz), np.full(N - 1, dphi))


@pytest.fixture(scope="module")
def corridor_record():
    """A real path and corridor of a bundled map with circles, boxes and polygons (the fast stages)."""
    from cobra_cli.planning.pipeline import plan_corridor, plan_path
    from cobra_cli.planning.settings import load_planning_settings
    from cobra_cli.world.mapfile import load_map

    s = load_planning_settings()
    world = load_map("maps/scattered.yaml", clearance=s.clearance_m, settings=load_world_settings())
    rec = plan_corridor(world, plan_path(world, s, "astar"), s)
    assert rec.status == "corridor"
    return world, rec


def write_gait_plan(path: Path, record, schedule: CPGSchedule, duration: float) -> dict:
    """``record`` (path + corridor) with a gait: the CPG schedule, the joints its replay gives (the code
    path the planner records), and a CoM trajectory along the nominal path at 20 Hz."""
    from cobra_cli.planning.planfile import write_plan

    traj, _ = run_schedule(CPG(N, load_cpg_settings()), schedule, duration)
    tt = np.arange(0.0, duration + 1e-9, 0.05)
    P = np.asarray(record.nominal_path)
    s = np.linspace(0.0, 1.0, len(tt))
    com = np.column_stack([np.interp(s, [0, 1], P[[0, -1], 0]), np.interp(s, [0, 1], P[[0, -1], 1]),
                           np.full(len(tt), DESC.radius)])
    U = schedule.U
    rec = (record.with_status("reached")
           .with_section("trajectory", {"t": tt, "com": com, "heading": 0.3 * s})
           .with_section("cpg", {"t": schedule.t, "amplitude": U[:, :N], "frequency": U[:, N:2 * N],
                                 "phase": U[:, 2 * N:]})
           .with_section("joints", {"rate_hz": 200.0, "names": DESC.joint_names, "t": traj.t, "q": traj.q}))
    write_plan(path, rec)
    return json.loads(path.read_text())


@pytest.fixture
def plan(tmp_path, corridor_record):
    _, rec = corridor_record
    sched = CPGSchedule(np.array([0.0, 1.0]), np.vstack([_params(0.2, 0.25, 0.5, 0.6).as_vector(),
                                                         _params(0.15, 0.3, 0.45, -0.5).as_vector()]))
    p = tmp_path / "plan.json"
    return p, write_gait_plan(p, rec, sched, 2.5)


@pytest.fixture
def fast_plan(tmp_path, corridor_record):
    """A gait beyond the servo velocity limit (large amplitude, 1 Hz)."""
    _, rec = corridor_record
    p = tmp_path / "fast.json"
    write_gait_plan(p, rec, CPGSchedule(np.array([0.0]), _params(0.9, 1.2, 1.0, 0.6).as_vector()[None, :]), 2.0)
    return p


def _csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return arr[:, 0], arr[:, 1:]


# ---- readers ---------------------------------------------------------------------------------------------


def read_rosbags(bag: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, object]]]]:
    """{topic: msgtype}, {topic: [(log time ns, message)]} read with rosbags' own reader and typestore."""
    from rosbags.rosbag2 import Reader

    ts = rb.typestore("humble")
    types, msgs = {}, {}
    with Reader(bag) as r:
        for c in r.connections:
            types[c.topic] = c.msgtype
        for c, t, raw in r.messages():
            msgs.setdefault(c.topic, []).append((t, ts.deserialize_cdr(raw, c.msgtype)))
    return types, msgs


def read_mcap(bag: Path) -> tuple[dict[str, str], dict[str, int], dict[str, list[tuple[int, object]]]]:
    """The same with the mcap library: schema names, the summary's message counts, decoded messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (f,) = bag.glob("*.mcap")
    with open(f, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
        msgs: dict[str, list] = {}
        for _, ch, m, dec in reader.iter_decoded_messages():
            msgs.setdefault(ch.topic, []).append((m.log_time, dec))
    return types, counts, msgs


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def check_joint_topics(msgs: dict, t: np.ndarray, q: np.ndarray, start_ns: int = 0,
                       qd: np.ndarray | None = None) -> None:
    """/joint_states and the trajectory of one reader against the CSV export (t, q) to 1e-9 rad."""
    states = msgs[rb.JOINT_STATES]
    assert len(states) == len(t)
    log = np.array([lt for lt, _ in states])
    np.testing.assert_allclose((log - start_ns) / 1e9, t, atol=1e-6)  # the CSV prints t to 1 us
    assert all(_stamp_ns(m.header) == lt for lt, m in states)
    assert list(states[0][1].name) == DESC.joint_names
    pos = np.array([m.position for _, m in states])
    np.testing.assert_allclose(pos[[0, -1]], q[[0, -1]], rtol=0, atol=1e-9)  # first and last sample
    np.testing.assert_allclose(pos, q, rtol=0, atol=1e-9)
    ((lt, jt),) = msgs[TRAJ_TOPIC]
    assert lt == start_ns and list(jt.joint_names) == DESC.joint_names and _stamp_ns(jt.header) == 0
    assert len(jt.points) == len(t)
    np.testing.assert_allclose(np.array([p.positions for p in jt.points]), q, rtol=0, atol=1e-9)
    tfs = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in jt.points])
    np.testing.assert_allclose(tfs, t, atol=1e-6)
    if qd is not None:
        np.testing.assert_allclose(np.array([p.velocities for p in jt.points]), qd, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array([m.velocity for _, m in states]), qd, rtol=0, atol=1e-9)


def check_scene(msgs: dict, plan: dict, start_ns: int = 0) -> None:
    """/tf, path, corridor, obstacles and goal against the plan file (and its map)."""
    tr = plan["trajectory"]
    tf = msgs[rb.TF]
    assert len(tf) == len(tr["t"])
    np.testing.assert_allclose([(lt - start_ns) / 1e9 for lt, _ in tf], tr["t"], atol=1e-9)
    tra = [m.transforms[0] for _, m in tf]
    assert {(x.header.frame_id, x.child_frame_id) for x in tra} == {("map", "com")}
    xyz = np.array([[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z] for x in tra])
    np.testing.assert_allclose(xyz, tr["com"], atol=1e-12)
    yaw = np.array([2 * math.atan2(x.transform.rotation.z, x.transform.rotation.w) for x in tra])
    np.testing.assert_allclose(yaw, tr["heading"], atol=1e-12)
    ((_, path),) = msgs[rb.NOMINAL_PATH]
    np.testing.assert_allclose([[p.pose.position.x, p.pose.position.y] for p in path.poses], plan["nominal_path"],
                               atol=1e-12)
    ((_, cor),) = msgs[rb.CORRIDOR]
    assert len(cor.markers) == len(plan["corridor"])
    for mk, c in zip(cor.markers, plan["corridor"], strict=True):
        V = np.asarray(c["vertices"])
        np.testing.assert_allclose([[p.x, p.y] for p in mk.points], np.vstack([V, V[:1]]), atol=1e-12)
        assert mk.header.frame_id == "map"
    ((_, obs),) = msgs[rb.OBSTACLES]
    from cobra_cli.world.mapfile import load_map

    world = load_map(plan["map"]["file"], settings=load_world_settings())
    assert len(obs.markers) == len(world.obstacles)
    kinds = {"circle": 3, "box": 1, "polygon": 11}  # CYLINDER, CUBE, TRIANGLE_LIST
    assert [m.type for m in obs.markers] == [kinds[o.kind] for o in world.obstacles]
    for m, o in zip(obs.markers, world.obstacles, strict=True):
        if o.kind == "polygon":  # the prism's triangles lie on the obstacle
            from shapely.geometry import Point

            assert len(m.points) % 3 == 0 and all(o.geometry.buffer(1e-9).covers(Point(p.x, p.y)) for p in m.points)
        else:
            np.testing.assert_allclose([m.pose.position.x, m.pose.position.y], o.params["center"], atol=1e-12)
            size = [2 * o.params["radius"]] * 2 if o.kind == "circle" else list(o.params["size"])
            np.testing.assert_allclose([m.scale.x, m.scale.y], size, atol=1e-12)
            if o.kind == "box":
                yaw = 2 * math.atan2(m.pose.orientation.z, m.pose.orientation.w)
                assert math.cos(yaw - o.params["yaw"]) == pytest.approx(1.0, abs=1e-12)
    ((_, goal),) = msgs[rb.GOAL]
    np.testing.assert_allclose([goal.pose.position.x, goal.pose.position.y], plan["map"]["goal"], atol=1e-12)


def check_bag(bag: Path, csv_path: Path, plan: dict | None, start_ns: int = 0, storage: str = "mcap",
              qd: np.ndarray | None = None) -> dict[str, int]:
    """Both readers (rosbags; mcap for MCAP storage) against the CSV export and the plan; the message
    counts per topic (the metadata.yaml agrees)."""
    t, q = _csv(csv_path)
    topics = JOINT_TOPICS | (PLAN_TOPICS if plan is not None else set())
    types, msgs = read_rosbags(bag)
    assert set(types) == topics
    check_joint_topics(msgs, t, q, start_ns, qd)
    ((_, desc_msg),) = msgs[rb.ROBOT_DESCRIPTION]
    assert desc_msg.data == urdf_xml(DESC, load_mujoco_settings())
    if plan is not None:
        check_scene(msgs, plan, start_ns)
    counts = {k: len(v) for k, v in msgs.items()}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == storage and meta["version"] == 8
    assert {x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]} == counts
    assert {x["topic_metadata"]["name"]: x["topic_metadata"]["type"] for x in meta["topics_with_message_count"]} == types
    assert meta["message_count"] == sum(counts.values())
    assert meta["starting_time"]["nanoseconds_since_epoch"] == start_ns
    assert meta["duration"]["nanoseconds"] == max(lt for v in msgs.values() for lt, _ in v) - start_ns
    assert all((bag / f).is_file() for f in meta["relative_file_paths"])
    if storage == "mcap":
        mtypes, mcounts, mmsgs = read_mcap(bag)
        assert mtypes == types and mcounts == counts
        assert {k: [lt for lt, _ in v] for k, v in mmsgs.items()} == {k: [lt for lt, _ in v] for k, v in msgs.items()}
        check_joint_topics(mmsgs, t, q, start_ns, qd)
        if plan is not None:
            check_scene(mmsgs, plan, start_ns)
    return counts


# ---- what the bag holds ----------------------------------------------------------------------------------


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_plan_bag_reads_back_with_both_readers(plan, tmp_path, storage, monkeypatch):
    p, data = plan
    monkeypatch.chdir(Path(__file__).parents[2])  # the plan's map file is relative to the project
    bag, csv_out, js = tmp_path / "bag", tmp_path / "g.csv", tmp_path / "g.json"
    res = _ok(_run(p, "--format", "rosbag", "-o", bag, "--storage", storage))
    assert "rosbag2" in res.stdout and res.stderr == ""
    _ok(_run(p, "-o", csv_out))
    _ok(_run(p, "-o", js))
    qd = np.array(json.loads(js.read_text())["velocities"])
    counts = check_bag(bag, csv_out, data, storage=storage, qd=qd)
    assert counts[rb.JOINT_STATES] == len(data["joints"]["t"]) and counts[rb.TF] == len(data["trajectory"]["t"])
    _, msgs = read_rosbags(bag)
    assert {m.type for m in msgs[rb.OBSTACLES][0][1].markers} == {1, 3, 11}  # the map has all three kinds
    assert sorted(x.name for x in bag.iterdir()) == sorted(["metadata.yaml", f"bag.{'mcap' if storage == 'mcap' else 'db3'}"])
    assert [x.name for x in tmp_path.iterdir() if x.name.startswith(".")] == []  # no temporary folder left


def test_gait_bag_has_only_the_joint_topics(tmp_path):
    bag, csv_out = tmp_path / "g", tmp_path / "g.csv"
    _ok(_run("--gait", "sidewind-left", "--duration", "1.5", "--format", "rosbag", "-o", bag))
    _ok(_run("--gait", "sidewind-left", "--duration", "1.5", "-o", csv_out))
    counts = check_bag(bag, csv_out, None)
    assert set(counts) == JOINT_TOPICS and counts[rb.JOINT_STATES] == 301


def test_start_stamp_and_rate(plan, tmp_path, monkeypatch):
    p, data = plan
    monkeypatch.chdir(Path(__file__).parents[2])
    bag, csv_out = tmp_path / "b", tmp_path / "g.csv"
    _ok(_run(p, "--format", "rosbag", "-o", bag, "--rate", "50", "--start-stamp", "1700000000.25"))
    _ok(_run(p, "-o", csv_out, "--rate", "50"))
    counts = check_bag(bag, csv_out, data, start_ns=1_700_000_000_250_000_000)
    assert counts[rb.JOINT_STATES] == int(data["joints"]["t"][-1] * 50 + 1e-9) + 1


def test_trajectory_topic_from_the_config(plan, tmp_path, monkeypatch):
    p, _ = plan
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("export:\n  rosbag:\n    trajectory_topic: /arm_controller/joint_trajectory\n    com_frame: body\n")
    bag = tmp_path / "b"
    res = _ok(_run(p, "--format", "rosbag", "-o", bag, "--config", cfg))
    assert "not found" in res.stderr  # the map file is looked up from the working folder or beside the plan
    types, msgs = read_rosbags(bag)
    assert "/arm_controller/joint_trajectory" in types and TRAJ_TOPIC not in types and rb.OBSTACLES not in types
    assert msgs[rb.TF][0][1].transforms[0].child_frame_id == "body"


def test_clamp_as_the_other_formats(fast_plan, tmp_path):
    bag = tmp_path / "b"
    line = _err_line(_run(fast_plan, "--format", "rosbag", "-o", bag), 1)
    assert "velocity" in line and "--clamp" in line
    assert list(tmp_path.iterdir()) == [fast_plan]
    csv_out = tmp_path / "c.csv"
    res = _ok(_run(fast_plan, "--format", "rosbag", "-o", bag, "--clamp"))
    assert "clamped" in res.stderr
    _ok(_run(fast_plan, "-o", csv_out, "--clamp"))
    t, q = _csv(csv_out)
    _, msgs = read_rosbags(bag)
    pos = np.array([m.position for _, m in msgs[rb.JOINT_STATES]])
    vel = np.array([m.velocity for _, m in msgs[rb.JOINT_STATES]])
    np.testing.assert_allclose(pos, q, rtol=0, atol=1e-9)
    assert np.all(np.abs(vel) <= DESC.velocity_limit + 1e-12)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert json.loads(meta["custom_data"]["cobra"])["clamped"] is True


# ---- refusals: exit 2, one line, nothing left ------------------------------------------------------------


def _tree(root: Path) -> list[str]:
    return sorted(str(x.relative_to(root)) for x in root.rglob("*"))


def test_existing_non_empty_folder_is_refused(plan, tmp_path):
    p, _ = plan
    out = tmp_path / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    before = _tree(tmp_path)
    line = _err_line(_run(p, "--format", "rosbag", "-o", out), 2)
    assert "not empty" in line
    assert _tree(tmp_path) == before and (out / "keep.txt").read_text() == "mine"


def test_existing_empty_folder_is_filled(plan, tmp_path):
    p, _ = plan
    out = tmp_path / "bag"
    out.mkdir()
    _ok(_run(p, "--format", "rosbag", "-o", out))
    assert (out / "metadata.yaml").is_file() and (out / "bag.mcap").is_file()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_unwritable_folders_are_refused(plan, tmp_path):
    p, _ = plan
    line = _err_line(_run(p, "--format", "rosbag", "-o", "/proc/cobra-test-bag"), 2)
    assert "cannot write" in line
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for out in (blocker, blocker / "bag"):  # a file where the folder goes; a file as the parent
        assert "cannot write" in _err_line(_run(p, "--format", "rosbag", "-o", out), 2)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a_file", "plan.json"]


def _tampered(p: Path, data: dict, fn) -> Path:
    d = json.loads(json.dumps(data))
    fn(d)
    out = p.with_name("bad.json")
    out.write_text(json.dumps(d))
    return out


@pytest.mark.parametrize(
    "case",
    ["broken_json", "not_a_plan", "com_nan", "trajectory_lengths", "corridor_b", "goal_heading", "joints_q"],
)
def test_corrupt_plan_is_refused(plan, tmp_path, case):
    p, data = plan
    fns = {
        "com_nan": lambda d: d["trajectory"]["com"][3].__setitem__(0, None),
        "trajectory_lengths": lambda d: d["trajectory"]["heading"].pop(),
        "corridor_b": lambda d: d["corridor"][0].__setitem__("b", "x"),
        "goal_heading": lambda d: d["map"].__setitem__("goal_heading", "north"),
        "joints_q": lambda d: d["joints"]["q"][5].pop(),
    }
    if case == "broken_json":
        bad = tmp_path / "bad.json"
        bad.write_text('{"format": "cobra-plan/1", "cpg": [}')
    elif case == "not_a_plan":
        bad = tmp_path / "bad.json"
        bad.write_text("[1, 2, 3]")
    else:
        bad = _tampered(p, data, fns[case])
    out = tmp_path / "bag"
    line = _err_line(_run(bad, "--format", "rosbag", "-o", out), 2)
    assert str(bad) in line
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == sorted(["plan.json", "bad.json"])


@pytest.mark.parametrize(
    "args, needle",
    [(["--units", "ticks"], "--units"), (["--storage", "zip"], "--storage"), (["--start-stamp", "-1"], "--start-stamp")],
)
def test_option_errors(plan, tmp_path, args, needle):
    p, _ = plan
    res = _run(p, "--format", "rosbag", "-o", tmp_path / "bag", *args)
    assert res.exit_code == 2 and needle in res.stderr, res.stderr
    assert not (tmp_path / "bag").exists()


def test_real_entry_point_one_line(plan, tmp_path):
    """`python -m cobra_cli` (main()'s handler): a corrupt plan is one line on stderr, exit 2, no folder."""
    import subprocess
    import sys

    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "cobra-plan/1", "cpg": [}')
    out = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-m", "cobra_cli", "export-gait", str(bad), "--format", "rosbag",
                           "-o", str(out)], capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {bad}:1: not valid JSON")
    assert proc.stdout == "" and not out.exists()


def test_a_failure_while_writing_leaves_nothing(plan, tmp_path, monkeypatch):
    """The bag is written into a temporary folder: an error half-way through removes it all."""
    p, _ = plan
    ts_class = type(rb.typestore("humble"))
    real = ts_class.serialize_cdr
    calls = {"n": 0}

    def failing(self, *a, **k):  # the 100th message hits a full disk
        calls["n"] += 1
        if calls["n"] == 100:
            raise OSError(28, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(ts_class, "serialize_cdr", failing)
    out = tmp_path / "bag"
    line = _err_line(_run(p, "--format", "rosbag", "-o", out), 2)
    assert "cannot write" in line and "No space left" in line and calls["n"] == 100
    assert sorted(x.name for x in tmp_path.iterdir()) == ["plan.json"]


def test_config_errors(tmp_path, plan):
    p, _ = plan
    for body, needle in (("storage: zip", "rosbag.storage"), ("version: 5", "rosbag.version"),
                         ("distro: noetic", "rosbag.distro"), ("trajectory_topic: joints", "rosbag.trajectory_topic")):
        cfg = tmp_path / "c.yaml"
        cfg.write_text(f"export:\n  rosbag:\n    {body}\n")
        assert needle in _err_line(_run(p, "--format", "rosbag", "-o", tmp_path / "bag", "--config", cfg), 2)
    assert not (tmp_path / "bag").exists()


# ---- a plan made by `cobra plan` ---------------------------------------------------------------------------


@pytest.mark.slow
def test_bundled_map_plan_end_to_end(tmp_path, monkeypatch):
    """`cobra plan maps/narrow_corridor.yaml --until gait`, then the bag against the CSV export."""
    monkeypatch.chdir(Path(__file__).parents[2])
    res = CliRunner().invoke(app, ["plan", "maps/narrow_corridor.yaml", "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    p = tmp_path / "o" / "plan.json"
    data = json.loads(p.read_text())
    bag, csv_out = tmp_path / "bag", tmp_path / "g.csv"
    _ok(_run(p, "--format", "rosbag", "-o", bag))
    _ok(_run(p, "-o", csv_out))
    counts = check_bag(bag, csv_out, data)
    assert counts[rb.TF] == len(data["trajectory"]["t"]) > 10
