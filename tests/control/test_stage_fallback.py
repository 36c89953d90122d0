"""The gait stage's fallback paths (control/stage.py gait_stage_with_fallback): which attempts run, which
one is kept. The closed loop itself is replaced by a stand-in whose outcome depends on the path it gets,
so that the selection logic is tested without minutes of simulation (the closed loops are in
test_nmpc.py)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from cobra_cli.control import stage
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.mapfile import load_world_settings, parse_map

MAP = """bounds: [-3, -3, 3, 3]
start: [-2, 0, 1.5708]
goal: [2, 0]
obstacles:
  - circle: {center: [0, 0.5], radius: 0.25}
  - circle: {center: [0, -0.5], radius: 0.25}
"""


@dataclass
class _Res:
    metrics: dict


def _fake(outcomes):
    """gait_stage stand-in: outcome by path (the shortest path squeezes through the gap at y = 0, the
    fallback goes around the discs); records the calls."""
    calls = []

    def gait_stage(world, record, config=None, plant="model", progress=True):
        p = np.asarray(record.nominal_path)
        wide = float(np.abs(p[:, 1]).max()) > 0.3
        reached, viol, dist = outcomes["wide" if wide else "short"]
        calls.append("wide" if wide else "short")
        m = {"reached": reached, "final_distance_m": dist, "corridor_violation_max_m": viol,
             "traverse_time_s": 10.0, "plan_wall_s": 2.0}
        rec = record.with_status("reached" if reached else "failed").with_section("metrics", m)
        return rec, _Res(m)

    return gait_stage, calls


@pytest.fixture
def world_record():
    w = parse_map(MAP, "gap2.yaml", settings=load_world_settings())
    st = PlanningSettings(gait_fallback_paths=((0.85, 3.0),))
    return w, plan_corridor(w, plan_path(w, st, "astar"), st), st


@pytest.mark.parametrize(
    ("outcomes", "calls", "kept"),
    [
        ({"short": (True, 0.0, 0.1), "wide": (True, 0.0, 0.1)}, ["short"], "short"),  # no fallback needed
        ({"short": (False, 0.0, 1.2), "wide": (True, 0.0, 0.1)}, ["short", "wide"], "wide"),
        ({"short": (True, 0.05, 0.1), "wide": (True, 0.002, 0.1)}, ["short", "wide"], "wide"),  # violation
        ({"short": (True, 0.05, 0.1), "wide": (False, 0.0, 0.5)}, ["short", "wide"], "short"),  # reached wins
        ({"short": (False, 0.0, 0.4), "wide": (False, 0.0, 0.9)}, ["short", "wide"], "short"),  # nearer wins
    ],
)
def test_fallback_runs_and_keeps(monkeypatch, world_record, outcomes, calls, kept):
    w, rec, st = world_record
    fake, seen = _fake(outcomes)
    monkeypatch.setattr(stage, "gait_stage", fake)
    out, res = stage.gait_stage_with_fallback(w, rec, st, None, progress=False)
    assert seen == calls
    wide = float(np.abs(np.asarray(out.nominal_path)[:, 1]).max()) > 0.3
    assert ("wide" if wide else "short") == kept
    assert res.metrics is not None
    if len(calls) == 1:
        assert "gait_attempts" not in out.sections
    else:
        att = out.sections["gait_attempts"]
        assert [a["path"] for a in att] == ["shortest", [0.85, 3.0]]
        assert [a["kept"] for a in att] == [kept == "short", kept == "wide"]
        assert out.sections["metrics"]["plan_wall_s"] == pytest.approx(4.0)  # both attempts' wall time


def test_no_fallback_without_paths_or_for_a_path_equal_to_one_tried(monkeypatch, world_record):
    w, rec, st = world_record
    fake, seen = _fake({"short": (False, 0.0, 1.0), "wide": (True, 0.0, 0.1)})
    monkeypatch.setattr(stage, "gait_stage", fake)
    stage.gait_stage_with_fallback(w, rec, replace(st, gait_fallback_paths=()), None, progress=False)
    assert seen == ["short"]
    seen.clear()
    # a preference too weak to leave the gap gives the same path: not run again
    stage.gait_stage_with_fallback(w, rec, replace(st, gait_fallback_paths=((0.2, 0.01),)), None, progress=False)
    assert seen == ["short"]


@pytest.mark.slow
def test_cobra_plan_falls_back_to_a_wider_path(tmp_path):
    """`cobra plan` end to end with the real closed loop: a 2 s time limit makes the loop along the
    shortest path (through the 0.5 m gap) fail, so the fallback path (around the discs) is planned and
    run too; plan.json lists both attempts and keeps the one nearer the goal, with its own path and
    corridor, and the total wall time."""
    import json

    from typer.testing import CliRunner

    from cobra_cli.cli import app
    from cobra_cli.planning.geometry import FreeSpace, segment_clearance

    m = tmp_path / "gap2.yaml"
    m.write_text(MAP)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("nmpc:\n  time_limit_s: 2.0\nplanning:\n  gait_fallback_paths: [[0.85, 3.0]]\n")
    r = CliRunner().invoke(app, ["plan", str(m), "--out", str(tmp_path / "o"), "--config", str(cfg)])
    assert r.exit_code == 1, r.output
    p = json.loads((tmp_path / "o" / "plan.json").read_text())
    att = p["gait_attempts"]
    assert [a["path"] for a in att] == ["shortest", [0.85, 3.0]] and sum(a["kept"] for a in att) == 1
    kept = next(a for a in att if a["kept"])
    assert kept["final_distance_m"] == min(a["final_distance_m"] for a in att) == p["metrics"]["final_distance_m"]
    assert p["metrics"]["plan_wall_s"] == pytest.approx(sum(a["plan_wall_s"] for a in att))
    assert att[1]["path_length_m"] > att[0]["path_length_m"]
    path = np.asarray(p["nominal_path"])
    assert kept["path_length_m"] == pytest.approx(float(np.hypot(*np.diff(path, axis=0).T).sum()))
    free = FreeSpace.from_world(parse_map(MAP, "gap2.yaml", settings=load_world_settings()), 0.1)
    if kept["path"] != "shortest":  # the kept plan carries the wider path
        assert min(segment_clearance(free, a, b) for a, b in zip(path[:-1], path[1:], strict=True)) > 0.5
