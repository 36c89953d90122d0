"""MuJoCo as the NMPC's plant (cobra_cli.control.mujoco_plant): the plant steps the same generated
model as the replay engine, observes the ROM of the simulated links, and counts wall contacts."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.control.mujoco_plant import MujocoPlant
from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSchedule, JointTrajectory, load_cpg_settings, start_state
from cobra_cli.robot.description import load_description
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.mjcf import load_mujoco_settings
from cobra_cli.sim.mujoco_engine import simulate_run
from cobra_cli.world.mapfile import load_world_settings


def _sidewind_inputs(desc, cs, plant, seconds: float):
    """CPG inputs (rows per tick) of the NMPC's sidewind-left preset, ramped in from the hold gait."""
    s = load_nmpc_settings()
    g, hold = np.asarray(s.presets["sidewind-left"], float), np.asarray(s.hold, float)
    sched = CPGSchedule(np.array([0.0]), gait_vectors(hold, desc)[None]).then(0.0, gait_vectors(g, desc), cs)
    plant.x = start_state(plant.cpg, sched)
    return sched.step_inputs(int(round(seconds / plant.dt)), plant.dt)


@pytest.mark.slow
def test_plant_matches_the_replay_engine_and_moves():
    desc, cs = load_description(), load_cpg_settings()
    pl = MujocoPlant(desc, cs, BodyModel(desc, load_nmpc_settings().model), (0.0, 0.0, 0.0),
                     settings=load_mujoco_settings(), rom_settings=load_rom_settings())
    U = _sidewind_inputs(desc, cs, pl, 4.0)
    q0 = pl.q.copy()
    t, com, heading, Delta, bc, q = pl.advance(U[:200])
    t2, com2, *_ , q2 = pl.advance(U[200:])
    # two chunks = one run: time and joints continue
    assert t[-1] == pytest.approx(1.0) and t2[-1] == pytest.approx(4.0)
    # the same joints through the replay engine (same model, same stepping) give the same CoM (to round-off
    # amplified by the contacts: the replay resamples the joints onto its ticks)
    qs = np.vstack([q0, q, q2])
    ts = np.arange(len(qs)) * pl.dt
    run = simulate_run(desc, JointTrajectory(ts, qs, np.zeros_like(qs)), (0.0, 0.0, 0.0), settings=load_mujoco_settings())
    np.testing.assert_allclose(run.com[-1, :2], com2[-1, :2], atol=1e-3)
    # sidewinding to the body's left: +y from heading 0
    assert com2[-1, 1] > 0.3, f"moved only {com2[-1, 1]:.3f} m sideways in 4 s"
    assert pl.metrics() == {"collision_samples": 0, "collision_contacts_max": 0}
    assert np.all(Delta >= 0) and np.all(np.isfinite(heading)) and bc.shape == (200, 3)


@pytest.mark.slow
def test_plant_counts_wall_contacts(tmp_path):
    """A wall 0.15 m beside the body, sidewinding into it: the plant counts the contacts."""
    from cobra_cli.world.mapfile import load_map

    desc, cs = load_description(), load_cpg_settings()
    f = tmp_path / "wall.yaml"
    f.write_text("bounds: [-2, -1, 2, 1]\nstart: [0, 0, 0]\ngoal: [0, -0.5]\n"
                 "obstacles:\n  - box: {center: [0.0, 0.35], size: [3.0, 0.2]}\n")
    world = load_map(f, settings=load_world_settings())
    pl = MujocoPlant(desc, cs, BodyModel(desc, load_nmpc_settings().model), world.start, world=world,
                     settings=load_mujoco_settings(), rom_settings=load_rom_settings())
    pl.advance(_sidewind_inputs(desc, cs, pl, 6.0))
    m = pl.metrics()
    assert m["collision_samples"] > 0 and m["collision_contacts_max"] >= 1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["open_field", "narrow_corridor"])
def test_closed_loop_in_mujoco_reaches_the_goal_without_wall_contact(tmp_path, name):
    """`cobra plan MAP --plant mujoco` on open_field and narrow_corridor reaches the goal with
    the box inside the corridor and no robot-obstacle contact (measured 18.7 s and 6.8 s of traverse)."""
    import json
    from pathlib import Path

    from typer.testing import CliRunner

    from cobra_cli.cli import app

    root = Path(__file__).resolve().parents[2]
    res = CliRunner().invoke(app, ["plan", str(root / "maps" / f"{name}.yaml"), "--plant", "mujoco",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    plan = json.loads((tmp_path / "plan.json").read_text())
    m = plan["metrics"]
    assert plan["status"] == "reached" and m["reached"]
    assert m["corridor_violation_max_m"] <= 0.01
    assert m["collision_samples"] == 0
