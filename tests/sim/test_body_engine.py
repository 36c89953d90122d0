"""Engine ``model`` (cobra_cli.sim.body_engine): the NMPC's own plant model, so a plan made on the default
plant replays as planned on the default engine."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.sim.result import read_sim_json
from cobra_cli.world.mapfile import load_world_settings

ROOT = Path(__file__).resolve().parents[2]


def _cobra(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    r = _cobra("plan", str(ROOT / "maps" / "open_field.yaml"), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def test_a_plan_replayed_on_the_default_engine_is_the_plan(planned):
    """`cobra plan` (default plant) then `cobra simulate` (default engine): the replay regenerates the joints
    from the plan's CPG schedule and integrates the plant's model, so the CoM, heading and box at the
    plan's recorded samples and the scored outcome are the plan's."""
    r = _cobra("simulate", str(planned / "plan.json"), "--out", str(planned / "sim"))
    assert r.returncode == 0, r.stderr
    plan = json.loads((planned / "plan.json").read_text())
    sim = read_sim_json(planned / "sim" / "sim.json")
    tr = plan["trajectory"]
    k = np.searchsorted(sim.t, np.asarray(tr["t"]) - 1e-9)
    assert np.allclose(sim.t[k], tr["t"], atol=1e-9)
    assert np.allclose(sim.com[k], tr["com"], atol=1e-9)
    assert np.allclose(sim.heading[k], tr["heading"], atol=1e-9)
    assert np.allclose(sim.box_half_extents[k], tr["box_half_extents"], atol=1e-9)
    m, o = plan["metrics"], sim.outcome
    assert o["reached"] is m["reached"] is True
    assert o["final_distance_m"] == pytest.approx(m["final_distance_m"], abs=1e-9)
    assert o["corridor_violation_max_m"] == pytest.approx(m["corridor_violation_max_m"], abs=1e-9)
    assert o["traverse_time_s"] == pytest.approx(m["traverse_time_s"], abs=1e-9)
    assert "model: reached" in r.stdout


def test_old_plant_and_engine_names_say_their_new_name(planned):
    """--plant kinematic / --engine body: one line naming the replacement, exit 2."""
    r = _cobra("plan", str(ROOT / "maps" / "open_field.yaml"), "--plant", "kinematic", "--out", str(planned / "x"))
    assert r.returncode == 2 and "--plant: 'kinematic' is now 'model'" in r.stderr + r.stdout
    r = _cobra("simulate", str(planned / "plan.json"), "--engine", "body", "--out", str(planned / "y"))
    assert r.returncode == 2 and "--engine: 'body' is now 'model'" in r.stderr + r.stdout


def test_the_body_engine_links_are_the_body_about_its_com(planned):
    """The links the figure draws and the collision count uses: their mass-weighted mean is the CoM, and
    the lowest link rests on the ground (its centre one link radius up)."""
    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.planning.replay import joints_from_plan
    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.body_engine import simulate_body

    desc = load_description()
    rp = joints_from_plan(planned / "plan.json", desc, duration=1.0, cpg_settings=load_cpg_settings(), world_settings=load_world_settings())
    sim = simulate_body(desc, rp.joints, rp.start, settings=load_nmpc_settings())
    w = np.asarray(desc.mass, float) / float(desc.total_mass)
    assert sim.links.shape == (len(sim.t), 3, desc.n_links)
    assert np.allclose((sim.links * w).sum(axis=2), sim.com, atol=1e-9)
    assert np.allclose(sim.links[:, 2].min(axis=1), desc.radius, atol=1e-9)
