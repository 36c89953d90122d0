"""The plant registry (control/plant.py): the names shared with the engines, renamed names refused with
their new name, and the goal stop inside a chunk."""

from __future__ import annotations

import numpy as np
import pytest

from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import (
    PLANTS,
    ModelPlant,
    check_plant,
    make_plant,
    observed_corners,
    stop_at_goal,
)
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description


def test_plant_names_and_renamed_ones():
    assert set(PLANTS) == {"model", "mujoco"}
    assert check_plant("model") == "model"
    for old in ("kinematic", "motion"):
        with pytest.raises(InvalidInput, match=f"--plant: '{old}' is now 'model'"):
            check_plant(old)
    with pytest.raises(InvalidInput, match="unknown plant 'nope'"):
        make_plant("nope", None, None, None, (0, 0, 0))


def test_stop_at_goal_keeps_the_samples_up_to_the_goal_disc():
    """The chunk is cut at its first sample inside the goal disc, and the plant's CoM and time are that
    sample's; a chunk that never gets there is kept whole."""
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    pl = make_plant("model", desc, cs, BodyModel(desc, s.model), (0.0, 0.0, 0.0))
    assert isinstance(pl, ModelPlant)
    corners = observed_corners(pl)
    assert corners.shape == (4, 2) and np.allclose(corners.mean(axis=0), pl.com + pl.bc[:2], atol=1e-9)
    U = np.tile(gait_vectors(np.asarray(s.presets["sidewind-left"], float), desc), (100, 1))
    samples = pl.advance(U)
    com, t = samples[1][:, :2], samples[0]
    k = 60
    goal = com[k] + np.array([0.0, 1e-3])
    d = np.linalg.norm(com - goal, axis=1)
    tol = float(d[k]) + 1e-6
    first = int(np.nonzero(d <= tol)[0][0])
    keep = stop_at_goal(pl, samples, goal, tol)
    assert keep == first + 1 and np.allclose(pl.com, com[first]) and pl.t == pytest.approx(t[first])
    assert stop_at_goal(pl, samples, np.array([50.0, 50.0]), 0.1) == len(t)
