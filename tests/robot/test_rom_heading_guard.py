"""Eq. 4 heading guard (rom.py, heading_hold_ratio): a nearly round link cloud keeps the previous heading;
elongated bodies are unaffected."""

import numpy as np
import pytest

from cobra_cli.robot.description import load_description
from cobra_cli.robot.kinematics import straight_base_state
from cobra_cli.robot.rom import (
    ReducedOrderModel,
    load_rom_settings,
    planar_eigen_ratio,
    relative_positions,
    rom_batch,
    rom_from_points,
)

_M = np.ones(12)


def _ellipse(a: float, b: float, yaw: float, n: int = 12) -> np.ndarray:
    """(3, n) points on an ellipse with semi-axes a (along yaw) and b, at z = 0."""
    s = np.linspace(0, 2 * np.pi, n, endpoint=False)
    u, v = a * np.cos(s), b * np.sin(s)
    c, si = np.cos(yaw), np.sin(yaw)
    return np.stack([c * u - si * v, si * u + c * v, np.zeros(n)])


def test_eigen_ratio():
    Pt, _ = relative_positions(_ellipse(0.4, 0.2, 0.3), _M)
    assert float(planar_eigen_ratio(Pt)) == pytest.approx(0.25, rel=1e-9)
    Pt, _ = relative_positions(_ellipse(0.4, 0.0, 1.0), _M)
    assert float(planar_eigen_ratio(Pt)) == pytest.approx(0.0, abs=1e-12)


def test_elongated_series_unchanged():
    # a rotating, breathing ellipse with ratio <= 0.36: the guard never engages
    t = np.linspace(0, 4, 400)
    P = np.stack([_ellipse(0.5, 0.2 + 0.1 * np.sin(3 * ti), 0.8 * ti) for ti in t])
    with_guard = rom_batch(P, _M, 0.015, 0.0, hold_ratio=0.5)
    without = rom_batch(P, _M, 0.015, 0.0, hold_ratio=1.0)
    np.testing.assert_array_equal(with_guard.heading, without.heading)
    np.testing.assert_allclose(with_guard.heading, 0.8 * t, atol=1e-9)  # follows the major axis


def test_round_phase_holds_heading():
    # elongated along 0.2 rad, then nearly round (ratio 0.9) with its slight major axis spinning, then
    # elongated again along 0.3 rad
    P = [_ellipse(0.5, 0.2, 0.2)] * 5
    P += [_ellipse(0.3, 0.3 * np.sqrt(0.9), 0.6 * k) for k in range(1, 11)]
    P += [_ellipse(0.5, 0.2, 0.3)] * 5
    P = np.stack(P)
    h = rom_batch(P, _M, 0.015, 0.0, hold_ratio=0.5).heading
    np.testing.assert_allclose(h[:15], 0.2, atol=1e-12)  # held through the round phase
    np.testing.assert_allclose(h[15:], 0.3, atol=1e-12)  # the axis again, nearest sense
    spin = rom_batch(P, _M, 0.015, 0.0, hold_ratio=1.0).heading
    assert np.max(np.abs(np.diff(spin[4:16]))) > 0.5  # without the guard the axis spins
    # a round first sample: the reference heading
    assert rom_batch(P[5:], _M, 0.015, -1.0, hold_ratio=0.5).heading[0] == pytest.approx(-1.0)
    # single sample with a previous heading: kept; elongated: the axis
    assert rom_from_points(P[7], _M, 0.015, prev=0.2, hold_ratio=0.5).heading == pytest.approx(0.2)
    assert rom_from_points(P[0], _M, 0.015, prev=0.25, hold_ratio=0.5).heading == pytest.approx(0.2)


def test_setting_is_configured_and_used():
    s = load_rom_settings()
    assert 0.0 < s.heading_hold_ratio <= 1.0
    desc = load_description()
    rom = ReducedOrderModel(desc, s)
    X = straight_base_state(desc, (0.0, 0.0), 0.4)
    assert rom.evaluate(X, prev=0.3).heading == pytest.approx(0.4, abs=1e-9)
