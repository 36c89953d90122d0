"""The forward/backward presets (configs/gaits.yaml) in the MuJoCo engine: they must move along the body
axis, in the direction the kinematic model predicts, and stay upright with a narrow footprint (the
0.3 m corridor of issue 5 needs box half-width <= 0.15 m).

Measured (gait-tuning sweep, 10 s from a straight start, `cobra simulate --gait forward --duration 10
--engine mujoco`): kinematic model +0.30 / -0.30 m; MuJoCo with flat-bottomed box link geoms (the
default, configs/mujoco.yaml links.shape) +0.97 / -0.77 m, upright, half-width 0.000 m; MuJoCo with
capsule link geoms: the body topples onto its side within ~4 s (forward +0.21 m, lateral +0.24 m,
half-width 0.25 m), whatever pitch/yaw gait numbers.
"""

import numpy as np
import pytest

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description
from cobra_cli.robot.gaits import load_gaits
from cobra_cli.robot.rom import load_rom_settings
from cobra_cli.sim.engines import joints_for_gait, simulate
from cobra_cli.sim.mjcf import load_mujoco_settings

pytestmark = pytest.mark.slow

_DESC = load_description()
# Needs roll-stable link contact geometry: a chain of capsules bent only in pitch rests on a line of
# contacts and, a capsule rolling freely about its own axis, topples like an inverted pendulum in roll
# (measured with links.shape: capsule: forward +0.21 m, lateral +0.24 m, half-width 0.25 m in 10 s).
# configs/mujoco.yaml uses flat-bottomed box links (links.shape: box).


def test_forward_and_backward_presets_move_upright_in_mujoco():
    out = {}
    for name in ("forward", "backward"):
        j = joints_for_gait(_DESC, name, 10.0, load_cpg_settings(), load_gaits(desc=_DESC))
        res = simulate("mujoco", _DESC, j, (0.0, 0.0, 0.0), settings=load_mujoco_settings(), rom_settings=load_rom_settings())
        out[name] = (res.summary(), float(np.max(res.box_half_extents[:, 1])))
    (fw, fw_dy), (bw, bw_dy) = out["forward"], out["backward"]
    # upright and narrow: the pitch-only body keeps its yaw-straight footprint
    assert fw_dy <= 0.15 and bw_dy <= 0.15, (fw_dy, bw_dy)
    # along the axis, in the kinematic model's direction, >= ~40 % of the 0.97 / 0.77 m measured upright
    assert fw["forward_m"] >= 0.4, fw
    assert bw["forward_m"] <= -0.3, bw
    assert abs(fw["lateral_m"]) <= 0.1 and abs(bw["lateral_m"]) <= 0.1, (fw, bw)
