"""The safety check (control/safety.py) on the model plant: a command predicted to take the box out is
re-solved, the better re-solve is taken, and without one the schedule in force is kept."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from cobra_cli.control.command import shape_command
from cobra_cli.control.nmpc import load_nmpc_settings
from cobra_cli.control.plant import make_plant, observed_corners
from cobra_cli.control.safety import SafetyCounts, predicted_excess, safety_check
from cobra_cli.planning.corridor_queries import as_polygons
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description

DESC, CS, S = load_description(), load_cpg_settings(), load_nmpc_settings()
CORRIDOR = as_polygons([np.array([[-1.5, -0.15], [2.0, -0.15], [2.0, 0.15], [-1.5, 0.15]])])


def _setup():
    model = BodyModel(DESC, S.model)
    pl = make_plant("model", DESC, CS, model, (0.0, 0.0, 0.0))
    u0 = np.zeros(3 * DESC.n_joints - 1)
    hold = np.asarray(S.hold, float)

    def shape(g, sched=None):
        return shape_command(g, pl, sched, u0, CS, DESC, S)

    return model, pl, hold, shape


def test_a_leaving_command_is_replaced_by_a_resolve_that_stays():
    """Sidewinding in the 0.3 m corridor leaves it; a re-solve that holds still is predicted inside and taken."""
    model, pl, hold, shape = _setup()
    side = np.asarray(S.presets["sidewind-left"], float)
    cmd = shape(side)
    assert predicted_excess(pl, model, cmd.schedule, cmd.x0, pl.psi, S.safety_check_s, CORRIDOR) > 0.05
    extras = []

    def resolve(extra, g_first):
        extras.append(extra)
        assert np.array_equal(g_first, cmd.g)
        return SimpleNamespace(ok=True, g=hold)

    counts = SafetyCounts()
    out = safety_check(cmd, pl, model, None, hold, pl.psi, CORRIDOR, observed_corners(pl), S, resolve, shape,
                       counts, 2)
    assert np.array_equal(out.g, hold) and counts.as_dict() == {"flagged": 1, "resolved": 1, "kept": 0}
    assert len(extras) == 1 and extras[0] > S.corridor_margin_m


def test_without_a_better_resolve_the_schedule_in_force_is_kept():
    model, pl, hold, shape = _setup()
    in_force = shape(hold)
    cmd = shape(np.asarray(S.presets["sidewind-left"], float), in_force.schedule)
    counts = SafetyCounts()
    failed = SimpleNamespace(ok=False, g=None)
    out = safety_check(cmd, pl, model, in_force.schedule, hold, pl.psi, CORRIDOR, observed_corners(pl), S,
                       lambda extra, g: failed, shape, counts, 2)
    assert out.schedule is in_force.schedule and out.reductions == 0
    assert counts.as_dict() == {"flagged": 1, "resolved": 0, "kept": 1}
    # a command that stays inside is sent as it is
    counts = SafetyCounts()
    assert safety_check(in_force, pl, model, None, hold, pl.psi, CORRIDOR, observed_corners(pl), S,
                        lambda extra, g: failed, shape, counts, 2) is in_force
    assert counts.as_dict() == {"flagged": 0, "resolved": 0, "kept": 0}
