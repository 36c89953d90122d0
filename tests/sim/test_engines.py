"""The engine registry (the plants' names), SimResult / sim.json, and the `gaits` and `simulate` commands."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cobra_cli.planning.replay import joints_from_plan
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.sim.engines import ENGINES, joints_for_gait, simulate
from cobra_cli.sim.result import read_sim_json, write_sim_json
from cobra_cli.world.mapfile import load_world_settings

COBRA = [sys.executable, "-m", "cobra_cli"]


def _run(*args, cwd=None):
    return subprocess.run([*COBRA, *args], capture_output=True, text=True, cwd=cwd, env={"MPLBACKEND": "Agg", "PATH": ""})


@pytest.fixture(scope="module")
def desc():
    return load_description()


def test_engine_registry_and_result(desc, tmp_path):
    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.control.plant import PLANTS

    assert set(ENGINES) == set(PLANTS) == {"model", "mujoco"}  # a plan replays on the engine of its plant's name
    j = joints_for_gait(desc, "sidewind-left", 2.0, load_cpg_settings(), load_gaits(desc=desc))
    res = simulate("model", desc, j, (1.0, -2.0, 0.5), settings=load_nmpc_settings())
    T = len(j.t)
    assert res.engine == "model" and res.com.shape == (T, 3) and res.contacts.shape == (T, 12)
    assert np.allclose(res.com[0, :2], [1.0, -2.0]) and res.heading[0] == pytest.approx(0.5)
    assert res.realtime_factor > 0
    write_sim_json(tmp_path / "sim.json", res)
    back = read_sim_json(tmp_path / "sim.json")
    assert np.allclose(back.com, res.com) and np.array_equal(back.contacts, res.contacts)
    d = json.loads((tmp_path / "sim.json").read_text())
    for key in ("engine", "t", "com", "heading", "box_half_extents", "contacts", "realtime_factor"):
        assert key in d
    assert isinstance(d["contacts"][0][0], bool) and len(d["com"][0]) == 3


def test_unknown_engine_is_invalid_input(desc):
    from cobra_cli.errors import InvalidInput

    with pytest.raises(InvalidInput, match="unknown engine"):
        simulate("nope", desc, joints_for_gait(desc, "forward", 0.1, load_cpg_settings(), load_gaits(desc=desc)), (0, 0, 0))
    with pytest.raises(InvalidInput, match="'kinematic' is now 'model'"):
        simulate("kinematic", desc, joints_for_gait(desc, "forward", 0.1, load_cpg_settings(), load_gaits(desc=desc)), (0, 0, 0))


def test_plan_replay_matches_gait_run(desc, tmp_path):
    from cobra_cli.robot.gaits import load_gaits

    p = load_gaits(desc=desc)["forward"].params
    plan = {
        "format": "cobra-plan/1",
        "status": "reached",
        "map": {"start": [0.5, 0.5, 1.0]},
        "cpg": {"t": [0.0, 1.0], "amplitude": [p.amplitude.tolist()] * 2, "frequency": [p.frequency.tolist()] * 2,
                "phase": [p.phase.tolist(), (-p.phase).tolist()], "duration_s": 2.0},
    }
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    replay = joints_from_plan(tmp_path / "plan.json", desc, cpg_settings=load_cpg_settings(), world_settings=load_world_settings())
    joints, start, world = replay.joints, replay.start, replay.world
    assert start == (0.5, 0.5, 1.0) and world is None
    assert len(joints.t) == 401
    del plan["cpg"]
    (tmp_path / "bad.json").write_text(json.dumps(plan))
    r = _run("simulate", str(tmp_path / "bad.json"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "cpg" in r.stderr and "Traceback" not in r.stderr


def test_cli_gaits_json():
    r = _run("gaits", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [x["name"] for x in rows][:2] == ["forward", "backward"]
    assert set(rows[0]) >= {"name", "description", "cpg", "per_cycle", "box_half_extents_m"}
    t = _run("gaits")
    assert t.returncode == 0 and "sidewind-left" in t.stdout


def test_cli_simulate_writes_outputs(tmp_path):
    r = _run("simulate", "--gait", "turn-left", "--duration", "3", "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "run" / "sim.json").read_text())
    assert d["engine"] == "model" and len(d["t"]) == 601
    assert (tmp_path / "run" / "sim.png").stat().st_size > 10000
    bad = _run("simulate", "--gait", "sidewind", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "unknown gait" in bad.stderr
    assert not (tmp_path / "x" / "sim.json").exists()
    neither = _run("simulate", "--out", str(tmp_path / "y"))
    assert neither.returncode == 2


@pytest.mark.parametrize("cmd", ["simulate", "validate-rom"])
@pytest.mark.parametrize("duration", ["1e9", "nan", "-1"])
def test_cli_duration_out_of_range_is_one_line_and_exit_2(tmp_path, cmd, duration):
    """A duration beyond configs/sim.yaml max_duration_s (or not positive) is refused before any work:
    before, 1e9 s tried to allocate 1.46 TiB of CPG steps and ended in a traceback."""
    args = ["--gait", "sidewind-left"] if cmd == "simulate" else []
    r = _run(cmd, *args, "--duration", duration, "--out", str(tmp_path / "o"))
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "--duration: must be > 0 and at most 3600 s" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()
