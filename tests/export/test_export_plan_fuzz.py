"""Property test: a plan.json with any field replaced by random JSON is exported or refused with
InvalidInput / LimitViolation (one line), never another exception."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cobra_cli.errors import InvalidInput, LimitViolation
from cobra_cli.export.gait_export import export_gait
from cobra_cli.export.trajectory import load_export_settings
from cobra_cli.robot.cpg import CPG, CPGParams, CPGSchedule, load_cpg_settings, run_schedule
from cobra_cli.robot.description import load_description

DESC = load_description()
N = DESC.n_joints


def _base_plan() -> dict:
    p = CPGParams(np.full(N, 0.2), np.full(N, math.pi), np.full(N - 1, 0.5))
    sched = CPGSchedule(np.array([0.0]), p.as_vector()[None, :])
    tr, _ = run_schedule(CPG(N, load_cpg_settings()), sched, 0.5)
    return {
        "format": "cobra-plan/1",
        "status": "reached",
        "map": {"name": "m"},
        "cpg": {
            "t": [0.0],
            "amplitude": [p.amplitude.tolist()],
            "frequency": [p.frequency.tolist()],
            "phase": [p.phase.tolist()],
        },
        "joints": {"rate_hz": 200.0, "names": DESC.joint_names, "t": tr.t.tolist(), "q": tr.q.tolist()},
    }


BASE = _base_plan()
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-5, 5)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=5), c, max_size=3),
    max_leaves=12,
)
paths = st.sampled_from(
    [
        ("format",),
        ("status",),
        ("map",),
        ("cpg",),
        ("cpg", "t"),
        ("cpg", "amplitude"),
        ("cpg", "frequency"),
        ("cpg", "phase"),
        ("joints",),
        ("joints", "rate_hz"),
        ("joints", "names"),
        ("joints", "t"),
        ("joints", "q"),
        ("cpg", "duration_s"),
    ]
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(paths, json_values), min_size=1, max_size=3), st.booleans())
def test_mutated_plans_export_or_refuse(tmp_path_factory, mutations, drop_joints):
    plan = json.loads(json.dumps(BASE))
    for path, value in mutations:
        d = plan
        for key in path[:-1]:
            if not isinstance(d.get(key), dict):
                d[key] = {}
            d = d[key]
        d[path[-1]] = value
    if drop_joints:
        plan.pop("joints", None)
    f = tmp_path_factory.mktemp("fz") / "plan.json"
    f.write_text(json.dumps(plan))
    try:
        res = export_gait(plan=f, fmt="json", desc=load_description(), cpg_settings=load_cpg_settings(), settings=load_export_settings())
    except (InvalidInput, LimitViolation) as exc:
        assert "\n" not in str(exc)
        return
    g = json.loads(res.text)
    assert g["format"] == "cobra-gait/1" and len(g["positions"]) == len(g["t"]) >= 1
    assert np.all(np.isfinite(np.array(g["positions"], float)))
