"""The model plant's chunked advance (one mapped body-model call per chunk) against the definition
stepped one CPG step at a time (eq. 8 for the joints, eq. 9 for the twist of each step: at (q_k, qd_k) for
the plane rule, of the exact increment q_k -> q_{k+1} for the hull rule; midpoint heading)."""

from __future__ import annotations

import numpy as np

from cobra_cli.control.nmpc import gait_vectors, load_nmpc_settings
from cobra_cli.control.plant import ModelPlant
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.description import load_description


def _reference_advance(pl: ModelPlant, U: np.ndarray):
    """Step by step: the twist of the step from q_k to q_{k+1} (column 0 of the exact model along
    the two samples), the box at q_{k+1} after it."""
    out = []
    n = pl.desc.n_joints
    for u in U:
        _, qd, _ = pl.cpg.joints(pl.x, u)
        x1 = pl.cpg.step(pl.x, u)
        q1 = x1[n : 2 * n] * np.sin(x1[:n])
        tw = pl.model.hard_map(2)(np.column_stack([pl.q, q1]), np.column_stack([qd, qd]))[0][:, 0]
        pm = pl.psi + 0.5 * pl.dt * tw[2]
        c, s = np.cos(pm), np.sin(pm)
        pl.com = pl.com + pl.dt * np.array([c * tw[0] - s * tw[1], s * tw[0] + c * tw[1]])
        pl.psi += pl.dt * tw[2]
        pl.x = pl.cpg.step(pl.x, u)
        pl.t += pl.dt
        pl.q = pl.x[n : 2 * n] * np.sin(pl.x[:n])
        _, th, half, _, z, bc = pl.model.evaluate(pl.q, qd)
        out.append((pl.t, pl.com[0], pl.com[1], z, pl.psi + th, *(half - pl.desc.radius), bc[0], bc[1], *pl.q))
    return np.asarray(out)


def test_chunked_advance_equals_the_stepwise_definition():
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    model = BodyModel(desc, s.model)
    fast = ModelPlant(desc, cs, model, (0.3, -0.2, 0.7))
    ref = ModelPlant(desc, cs, model, (0.3, -0.2, 0.7))
    rows = []
    for g, n in zip(s.presets.values(), (37, 100, 1, 64), strict=False):  # gait changes between chunks
        U = np.tile(gait_vectors(np.asarray(g, float), desc), (n, 1))
        t, com, hd, De, bc, q = fast.advance(U)
        got = np.column_stack([t, com, hd, De, bc[:, :2], q])
        want = _reference_advance(ref, U)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        rows.append(len(t))
    assert len(rows) >= 2  # at least one gait change between chunks
    # the observed state after the chunks is the reference's
    np.testing.assert_allclose(fast.com, ref.com, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-12)
    assert fast.t == ref.t and abs(fast.psi - ref.psi) < 1e-12
    np.testing.assert_allclose([fast.heading, *fast.Delta], [want[-1, 4], *want[-1, 5:8]], rtol=0, atol=1e-12)


def _ramped(desc, cs, s, pl, g):
    from cobra_cli.robot.cpg import CPGSchedule, start_state

    sched = CPGSchedule(np.array([0.0]), gait_vectors(np.asarray(s.hold, float), desc)[None]).then(
        0.0, gait_vectors(np.asarray(g, float), desc), cs)
    return sched, start_state(pl.cpg, sched)


def test_corridor_excess_is_the_distance_outside_the_union():
    from cobra_cli.planning.corridor_queries import as_polygons, corridor_excess

    polys = as_polygons([np.array([[0, 0], [2, 0], [2, 1], [0, 1]]), np.array([[1.5, 0], [3, 0], [3, 1], [1.5, 1]])])
    inside = np.array([[[0.5, 0.5], [1.8, 0.2], [2.9, 0.9], [1.0, 0.99]]])  # corners spread over both squares
    assert corridor_excess(polys, inside) <= 0
    out = inside.copy()
    out[0, 2] = (2.9, 1.25)  # 0.25 m above the second square only
    assert abs(corridor_excess(polys, out) - 0.25) < 1e-12


def test_safety_check_predicts_the_model_plant_exactly():
    """predicted_excess on the model plant is the plant's own motion: a sidewinding body in the 0.3 m
    corridor leaves it (the prediction says so, and by how much the plant then does), a resting one does not."""
    from cobra_cli.control.safety import predicted_excess
    from cobra_cli.planning.corridor_queries import as_polygons, corridor_excess
    from cobra_cli.robot.rom import box_corners

    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    model = BodyModel(desc, s.model)
    polys = as_polygons([np.array([[-1.5, -0.15], [2.0, -0.15], [2.0, 0.15], [-1.5, 0.15]])])
    res = {}
    for name, g in (("sidewind", s.presets["sidewind-left"]), ("hold", s.hold)):
        pl = ModelPlant(desc, cs, model, (0.0, 0.0, 0.0))
        sched, x0 = _ramped(desc, cs, s, pl, g)
        pred = predicted_excess(pl, model, sched, x0, pl.psi, 2.0, polys)
        pl.x = x0
        _, com, hd, De, bc, _ = pl.advance(sched.step_inputs(int(round(2.0 / pl.dt)), pl.dt))
        actual = corridor_excess(polys, box_corners(com[:, :2], hd, De[:, :2] + desc.radius, bc[:, :2]))
        assert abs(pred - actual) < 1e-12
        res[name] = pred
    assert res["sidewind"] > 0.1 and res["hold"] < 0
