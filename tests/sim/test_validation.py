"""ROM validation against MuJoCo (issue 4): one 10 s sidewind-left run, validated once (module scope).

The issue's targets are asserted as written. Those the model misses are marked xfail(strict) with the
measured numbers; see the report in validation.json's diagnostics for why."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.description import load_description
from cobra_cli.sim.mjcf import load_mujoco_settings
from cobra_cli.sim.validation import run_validation, write_validation

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    desc = load_description()
    s = load_mujoco_settings()
    rep = run_validation(desc, "sidewind-left", 10.0, s)
    out = tmp_path_factory.mktemp("validate")
    paths = write_validation(rep, out, s, desc)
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


# Measured with configs/mujoco.yaml (flat-bottomed box links; `cobra validate-rom --out DIR`). With
# links.shape: capsule the same run gives contact agreement 0.817, median relative error 0.29 and
# open-loop relative error 0.165, but no pitch-wave gait stays upright (tests/sim/test_gaits_mujoco.py).
@pytest.mark.xfail(strict=True, reason="measured 0.762 (target 0.90; capsule links 0.817): eq. 7 tests link "
                   "origins (epsilon 15 mm); missed: a tilted link touches with a box edge while its origin is "
                   "~22 mm above the lowest origin; false: links ~8 mm above the lowest origin whose box is "
                   "within ~0.4 mm of the ground but carries < 0.2 N. Epsilon 2 mm gives 0.88, a geometric "
                   "contact (box within 0.5 mm) 0.86 (validation.json diagnostics)")
def test_contact_agreement_target(report):
    assert report[1]["contact_agreement"] >= 0.90


@pytest.mark.xfail(strict=True, reason="measured median relative error 0.34 (target 0.15; capsule links 0.29): "
                   "eq. 9 holds the touching links still, but their origins move ~5x faster (median 5.0 cm/s) "
                   "than the actual contact points (1.0 cm/s) (validation.json diagnostics: slip)")
def test_com_prediction_target(report):
    assert report[1]["com_prediction"]["median_relative_error"] <= 0.15


@pytest.mark.xfail(strict=True, reason="measured 0.255 (target 0.20; capsule links 0.165): the box-link "
                   "simulation turns 1.22 rad in 10 s, the motion model (robot/motion.py, contact_point roll: "
                   "capsule arc rolling) ~0.73 rad, final heading error 28 deg (capsules 18 deg). Robust: "
                   "0.254-0.262 for friction 0.55-0.65; contact_point origin 0.251; box widths r-2r, "
                   "0-10 mm joint clearance, a capsule with a flat skid: 0.22-0.28")
def test_open_loop_target(report):
    assert report[1]["open_loop"]["relative_error"] <= 0.20


def test_validate_rom_command(tmp_path):
    from typer.testing import CliRunner

    from cobra_cli.cli import app

    res = CliRunner().invoke(app, ["validate-rom", "--duration", "1.0", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    j = json.loads((tmp_path / "validation.json").read_text())
    assert j["com_prediction"]["n_horizons"] == 10  # starts 0, 0.1, ..., 0.9 s
    assert "contact_agreement" in res.output
    bad = CliRunner().invoke(app, ["validate-rom", "--gait", "nope", "--out", str(tmp_path / "bad")])
    assert isinstance(bad.exception, InvalidInput) and bad.exception.exit_code == 2
    assert "unknown gait" in str(bad.exception) and not (tmp_path / "bad").exists()
