"""Gait library: presets (``configs/gaits.yaml``), each a full CPG parameter set (a, omega, phi) built
from a few gait numbers by one map, :func:`gait_vectors`, that works on numbers (numpy) and on CasADi
symbols alike (the NMPC optimises the gait numbers through it).

Gait numbers, after the CMU gait equation theta_n = A sin(Omega n + omega t + delta [n yaw]) with two
travelling waves, one on the pitch joints and one on the yaw joints (NOTES "Gait references"):

  pitch_amplitude A_p, yaw_amplitude A_y (rad): a_j = A_p or A_y by the joint's axis, scaled by
      (1 + amplitude_taper s_j), s_j in [-1, 1] from head (J1) to tail (J11);
  spatial_phase Omega (rad per joint index): relative phase of consecutive joints; positive = the
      waves travel toward the head, which in the no-slip model drives the body toward the head;
  offset delta (rad): phase of the yaw wave ahead of the pitch wave (sidewinding: +-pi/2, its sign
      sets the direction); offset_gradient: delta changes by this much from head to tail (so that
      the two halves sidewind in opposite directions: rotation in place);
  frequency_hz f: omega_j = 2 pi f for all joints.

The CPG's phases phi_j = varphi_{j+1} - varphi_j follow from varphi_j = j Omega + delta_j [j yaw].
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import casadi as ca
import numpy as np

from cobra_cli.config import config_path, from_mapping, read_yaml
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.cpg import CPGParams
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import is_casadi


@dataclass(frozen=True)
class GaitNumbers:
    """The few numbers a gait is built from (module docstring)."""

    pitch_amplitude: float = 0.0
    yaw_amplitude: float = 0.0
    spatial_phase: float = 0.0
    offset: float = 0.0
    frequency_hz: float = 0.5
    amplitude_taper: float = 0.0
    offset_gradient: float = 0.0

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))


GAIT_NUMBER_NAMES = tuple(f.name for f in fields(GaitNumbers))


def gait_vectors(
    desc: RobotDescription,
    pitch_amplitude,
    yaw_amplitude,
    spatial_phase,
    offset,
    frequency_hz,
    amplitude_taper=0.0,
    offset_gradient=0.0,
):
    """Gait numbers -> CPG vectors (a (n), omega (n), phi (n-1)), n = desc.n_joints.

    Generic: numbers give numpy arrays; any CasADi SX/MX argument gives CasADi column vectors."""
    n = desc.n_joints
    pm = np.array([ax == "pitch" for ax in desc.axes], dtype=float)
    ym = 1.0 - pm
    s = np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1)
    j = np.arange(n, dtype=float)
    args = (pitch_amplitude, yaw_amplitude, spatial_phase, offset, frequency_hz, amplitude_taper, offset_gradient)
    if any(is_casadi(v) for v in args):
        pm_, ym_, s_, j_ = ca.DM(pm), ca.DM(ym), ca.DM(s), ca.DM(j)
        ones = ca.DM.ones(n)
    else:
        pm_, ym_, s_, j_, ones = pm, ym, s, j, np.ones(n)
    a = (pitch_amplitude * pm_ + yaw_amplitude * ym_) * (1 + amplitude_taper * s_)
    omega = 2 * np.pi * frequency_hz * ones
    delta = offset + offset_gradient * 0.5 * (s_ + 1)  # delta at the head .. delta + gradient at the tail
    varphi = spatial_phase * j_ + delta * ym_
    phi = varphi[1:] - varphi[:-1]
    return a, omega, phi


def gait_params(desc: RobotDescription, numbers: GaitNumbers) -> CPGParams:
    """Gait numbers -> CPGParams (numpy)."""
    a, omega, phi = gait_vectors(desc, *numbers.as_tuple())
    return CPGParams(np.asarray(a, float), np.asarray(omega, float), np.asarray(phi, float))


@dataclass(frozen=True)
class Gait:
    """A preset: name, one-line description, full CPG parameter set; ``numbers`` if built from numbers."""

    name: str
    description: str
    params: CPGParams
    numbers: GaitNumbers | None = None


@dataclass(frozen=True)
class _PresetSpec:
    description: str = ""
    numbers: GaitNumbers = field(default_factory=GaitNumbers)


@dataclass(frozen=True)
class _GaitsFile:
    presets: dict[str, _PresetSpec] = field(default_factory=dict)


def load_gaits(path=None, *, desc: RobotDescription) -> dict[str, Gait]:
    """Presets of ``configs/gaits.yaml`` (or ``path``) as {name: Gait}, in file order, for the robot ``desc``."""
    p = path if path is not None else config_path("gaits")
    raw = from_mapping(_GaitsFile, read_yaml(p, what="gaits file"), str(p))
    if not raw.presets:
        raise InvalidInput(f"{p}: presets: no gait presets defined")
    out: dict[str, Gait] = {}
    for name, spec in raw.presets.items():
        nums = spec.numbers
        if nums.frequency_hz <= 0:
            raise InvalidInput(f"{p}: presets.{name}.numbers.frequency_hz: must be > 0")
        if nums.pitch_amplitude < 0 or nums.yaw_amplitude < 0:
            raise InvalidInput(f"{p}: presets.{name}.numbers: amplitudes must be >= 0")
        params = gait_params(desc, nums)
        if np.any(np.abs(params.amplitude) > np.minimum(-desc.q_min, desc.q_max)):
            raise InvalidInput(f"{p}: presets.{name}: amplitude exceeds the joint limits")
        out[name] = Gait(name=name, description=spec.description, params=params, numbers=nums)
    return out


def get_gait(name: str, gaits: dict[str, Gait]) -> Gait:
    if name not in gaits:
        from cobra_cli.config import suggest

        raise InvalidInput(f"--gait: unknown gait '{name}'{suggest(name, gaits)}; presets: {', '.join(gaits)}")
    return gaits[name]


@dataclass(frozen=True)
class CycleMetrics:
    """Motion of one steady gait cycle predicted by the kinematic motion model: displacement of the
    CoM in the body frame at the cycle's start (forward_m along x^, lateral_m along y^), turn_rad
    (heading change), box_half_extents_m (3,) the largest Delta over the cycle, period_s."""

    forward_m: float
    lateral_m: float
    turn_rad: float
    box_half_extents_m: np.ndarray
    period_s: float


def measure_gait(model, gait: Gait, warmup_cycles: int = 3) -> CycleMetrics:
    """Run ``gait`` with the motion model (robot/motion.py MotionModel) from a settled CPG state for
    warmup_cycles + 1 cycles and measure the last cycle."""
    f = float(np.mean(gait.params.frequency)) / (2 * np.pi)
    period = 1.0 / f
    run = model.run_params(gait.params, (warmup_cycles + 1) * period, settled=True)
    k0 = int(round(warmup_cycles * period / model.cpg.dt))
    c, h = run.rom.P_com, run.rom.heading
    d = c[-1, :2] - c[k0, :2]
    h0 = float(h[k0])
    fwd = float(d[0] * np.cos(h0) + d[1] * np.sin(h0))
    lat = float(-d[0] * np.sin(h0) + d[1] * np.cos(h0))
    return CycleMetrics(fwd, lat, float(h[-1] - h0), np.max(run.rom.Delta[k0:], axis=0), period)


def gait_table(gaits: dict[str, Gait], model, warmup_cycles: int = 3) -> list[dict]:
    """The `cobra gaits --json` records: {name, description, cpg: {amplitude, frequency, phase},
    per_cycle: {forward_m, lateral_m, turn_rad}, box_half_extents_m: [dx, dy, dz]} (plus period_s)."""
    out = []
    for g in gaits.values():
        m = measure_gait(model, g, warmup_cycles)
        out.append(
            {
                "name": g.name,
                "description": g.description,
                "cpg": {
                    "amplitude": g.params.amplitude.tolist(),
                    "frequency": g.params.frequency.tolist(),
                    "phase": g.params.phase.tolist(),
                },
                "per_cycle": {"forward_m": m.forward_m, "lateral_m": m.lateral_m, "turn_rad": m.turn_rad},
                "box_half_extents_m": m.box_half_extents_m.tolist(),
                "period_s": m.period_s,
            }
        )
    return out
