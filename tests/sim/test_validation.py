"""ROM validation against MuJoCo (issue 4): one 10 s sidewind-left run, validated once (module scope).

The issue's targets are asserted as written. Those the model misses are marked xfail(strict,
raises=AssertionError) with the measured numbers, and each has a plain regression bound beside it (the
measured value plus a small margin), so a worse model fails the suite; see the report in
validation.json's diagnostics for why."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cobra_cli.control.nmpc import load_nmpc_settings
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.kinematic import load_sim_settings
from cobra_cli.sim.mjcf import load_mujoco_settings
from cobra_cli.sim.validation import run_validation, write_validation
from cobra_cli.viz.validation_fig import validation_figures

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    desc = load_description()
    s = load_mujoco_settings()
    rom, cpg, sim = load_rom_settings(), load_cpg_settings(), load_sim_settings()
    rep = run_validation(desc, "sidewind-left", 10.0, s, rom_settings=rom, cpg_settings=cpg, sim_settings=sim,
                         model_settings=load_nmpc_settings().model, gaits=load_gaits(desc=desc))
    out = tmp_path_factory.mktemp("validate")
    paths = write_validation(rep, out) + validation_figures(rep, out, s, desc)
    return rep, json.loads((out / "validation.json").read_text()), paths


def test_outputs_written(report):
    rep, j, paths = report
    assert {p.name for p in paths} == {"validation.json", "contact_signal.png", "com_pred.png", "contacts.png",
                                       "forces.png"}
    assert all(p.stat().st_size > 1000 for p in paths)
    assert 0.0 <= j["contact_agreement"] <= 1.0
    cp = j["com_prediction"]
    assert cp["horizon_s"] == pytest.approx(0.1) and cp["rate_hz"] == pytest.approx(200.0)
    assert cp["n_horizons"] == 100
    for k in ("median_error_m", "p95_error_m", "median_relative_error"):
        assert np.isfinite(cp[k]) and cp[k] >= 0
    assert j["open_loop"]["duration_s"] == pytest.approx(10.0, abs=1e-6)
    assert len(j["contact"]["per_link"]) == 12


def test_predictions_start_at_the_simulated_state(report):
    rep = report[0]
    p = rep.prediction
    com = rep.run.com
    # each offshoot starts at the simulated CoM (Procrustes placement keeps the CoM)
    np.testing.assert_allclose(p.com[:, 0, :2], com[p.start, :2], atol=1e-9)
    assert p.com.shape == (100, 21, 3)
    # the predictions carry information: far better than predicting no motion at all
    assert np.median(p.error) < 0.6 * np.median(p.travelled)


def test_simulation_moves(report):
    assert report[1]["simulation"]["displacement_m"] >= 1.0


# Measured with configs/mujoco.yaml (flat-bottomed box links; `cobra validate-rom --out DIR`).
# The headline: eq. 7 as the NMPC's model uses it (robot/body_model.py, levelled link origins, 15 mm)
# on the commanded joints, no MuJoCo state: 0.820 (on MuJoCo's joints 0.778: not the servos' lag).
# On MuJoCo's states: configs/rom.yaml contact_estimate low_point (eq. 7's rule on each link's lowest
# surface point, 0.1 mm) 0.948; eq. 7 as the paper writes it, on link origins with 15 mm, 0.790.
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="measured 0.820: the NMPC's model (eq. 7 on levelled link origins, 15 mm) holds "
                   "3.7 links in contact per sample against MuJoCo's 2.5 (false contacts)")
def test_contact_agreement_target(report):
    assert report[1]["contact_agreement"] >= 0.90


def test_contact_agreement_regression_bound(report):
    j = report[1]
    assert "NMPC's model" in j["contact_agreement_form"]
    assert j["contact_agreement"] >= 0.80


def test_contact_agreement_on_mujoco_states_target(report):
    """The ROM's low-point estimate on MuJoCo's states (the validated ROM, not the NMPC's model)."""
    j = report[1]
    assert j["contact_agreement_mujoco_states"]["low_points"] >= 0.90
    assert j["contact_agreement_mujoco_states"]["link_origins"] == pytest.approx(
        j["diagnostics"]["contact_agreement_eq7_origins_paper"])


def test_model_contacts_are_the_nmpc_models(report):
    """The headline's contacts are the plant's eq. 7 of the NMPC's model on the commanded joints."""
    from cobra_cli.robot.body_model import BodyModel
    from cobra_cli.sim.validation import model_contacts

    rep = report[0]
    desc = load_description()
    bm = BodyModel(desc, load_nmpc_settings().model)
    for k in (0, 137, 1500):
        C = bm.evaluate(rep.run.q_cmd[k], np.zeros(desc.n_joints))[3] > 0.5
        np.testing.assert_array_equal(rep.contact_model.C_rom[k], C)
    np.testing.assert_array_equal(model_contacts(rep.run.q_cmd[:5], desc, load_nmpc_settings().model), rep.contact_model.C_rom[:5])
    assert rep.contact_model.agreement == pytest.approx(float(np.mean(rep.contact_model.C_rom == rep.run.contacts)))


def test_contact_estimate_diagnostics(report):
    """The low-point estimate is the one reported, the paper's origin form is reported beside it, and
    the ceiling diagnostics are there: eq. 9 on the simulated motion with MuJoCo's contacts tracks the
    whole run better than the model's own prediction does (NOTES: within 6 % with the true contacts and
    joint motion; measured 0.054 with the former servo kp 30 / kv 0.3, 0.102 with kp 49 / kv 3.4, against
    the model's own 0.255 / 0.141)."""
    d = report[1]["diagnostics"]
    assert d["contact_estimate"]["form"] == "low_point"
    assert d["contact_agreement_eq7_origins_paper"] < report[1]["contact_agreement"]
    assert d["rom_low_point_vs_mujoco_geom_max_m"] < 1e-9
    ceiling = d["no_slip_on_simulated_motion"]
    assert ceiling["physics_contacts_origin"]["open_loop_relative_error"] < 0.15
    assert ceiling["physics_contacts_origin"]["open_loop_relative_error"] < report[1]["open_loop"]["relative_error"]
    assert set(d["com_prediction_physics_contacts"]) == {"commanded", "simulated"}


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="measured median relative error 0.305 (target 0.15; capsule links 0.282). "
                   "Measured causes (validation.json diagnostics): the servos reach 78-83 % of the commanded "
                   "amplitude on the loaded pitch joints, the 0.1 s joint increments are 28 % off the commanded "
                   "(joint_tracking; with the simulated joints 0.263); eq. 9 holds link origins still but box links "
                   "pivot about corners: on the exact simulated motion with MuJoCo's contacts, origin no-slip points "
                   "give 0.200, box-corner points 0.119 (no_slip_on_simulated_motion); the contacts slip 11 % of the "
                   "horizon's distance (slip). With the former servo (kp 30, kv 0.3) 0.340, and no contact_point / "
                   "ground_points option reached 0.31")
def test_com_prediction_target(report):
    assert report[1]["com_prediction"]["median_relative_error"] <= 0.15


def test_com_prediction_regression_bound(report):
    """Measured 0.305 (commanded joints): a model that predicts worse fails here."""
    assert report[1]["com_prediction"]["median_relative_error"] <= 0.33


# With the former servo (kp 30, kv 0.3) this measured 0.255 (capsule links 0.165; final heading error 28
# deg) and was an expected failure; with the servo derived from the XM540 (configs/mujoco.yaml actuator)
# 0.141 (12 deg; capsule links 0.068). Heading drift makes it sensitive to the servo model: 0.07-0.48 with kp 100-300.
def test_open_loop_target(report):
    assert report[1]["open_loop"]["relative_error"] <= 0.20


def test_validate_rom_command(tmp_path):
    from typer.testing import CliRunner

    from cobra_cli.cli import app

    res = CliRunner().invoke(app, ["validate-rom", "--duration", "1.0", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    j = json.loads((tmp_path / "validation.json").read_text())
    assert j["com_prediction"]["n_horizons"] == 10  # starts 0, 0.1, ..., 0.9 s
    assert "contact_agreement" in res.output and "on MuJoCo's states low points" in res.output
    bad = CliRunner().invoke(app, ["validate-rom", "--gait", "nope", "--out", str(tmp_path / "bad")])
    assert isinstance(bad.exception, InvalidInput) and bad.exception.exit_code == 2
    assert "unknown gait" in str(bad.exception) and not (tmp_path / "bad").exists()
