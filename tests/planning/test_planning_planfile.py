"""plan.json "cobra-plan/1" (cobra_cli/planning/planfile.py): writing, extra sections, validation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.errors import InvalidInput
from cobra_cli.planning.pipeline import plan_corridor, plan_path
from cobra_cli.planning.planfile import FORMAT, PlanRecord, read_plan, write_plan
from cobra_cli.planning.settings import PlanningSettings
from cobra_cli.world.mapfile import load_map, load_world_settings

ROOT = Path(__file__).resolve().parents[2]
ST = PlanningSettings()


def _record() -> PlanRecord:
    w = load_map(ROOT / "maps" / "corridor_room_turn.yaml", settings=load_world_settings())
    return plan_corridor(w, plan_path(w, ST), ST)


def test_roundtrip_with_issue_fields(tmp_path: Path) -> None:
    rec = _record()
    write_plan(tmp_path / "plan.json", rec)
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["format"] == FORMAT and d["status"] == "corridor"
    assert set(d["map"]) >= {"name", "file", "bounds", "start", "goal", "goal_tolerance"}
    assert d["nominal_path"][0] == [0.1, 0.0] and d["nominal_path"][-1] == [1.8, 1.45]
    assert set(d["timings"]) >= {"path_s", "corridor_s"}
    for c in d["corridor"]:
        assert len(c["A"]) == len(c["b"]) and len(c["vertices"]) >= 3
    back = read_plan(tmp_path / "plan.json")
    assert back.status == "corridor"
    assert np.allclose(back.nominal_path, rec.nominal_path)
    assert len(back.corridor) == len(rec.corridor)
    for p, q in zip(back.corridor, rec.corridor, strict=True):
        assert np.allclose(p.A, q.A) and np.allclose(p.b, q.b) and np.allclose(p.vertices, q.vertices)
    cor = back.corridor_object()
    start = np.array(rec.nominal_path[0])
    inside = cor.containing(start)
    assert inside[0] == 0
    j = 0
    while j + 1 in inside:
        j += 1
    assert cor.active_index(start) == j  # the furthest of the chain 0, 1, ... that holds the start
    assert read_plan(tmp_path).status == "corridor"  # a folder means its plan.json


def test_extra_sections_survive(tmp_path: Path) -> None:
    rec = _record().with_section("trajectory", {"t": [0.0, 0.1], "com": [[0, 0], [0.01, 0]]})
    rec = rec.with_section("metrics", {"reached": True}).with_status("reached", gait_s=1.5)
    write_plan(tmp_path / "plan.json", rec)
    back = read_plan(tmp_path / "plan.json")
    assert back.status == "reached"
    assert back.sections["trajectory"]["t"] == [0.0, 0.1]
    assert back.sections["metrics"] == {"reached": True}
    assert back.timings["gait_s"] == 1.5
    with pytest.raises(ValueError):
        rec.with_section("corridor", [])


def test_no_path_record(tmp_path: Path) -> None:
    rec = _record()
    bad = PlanRecord("no_path", rec.map, None, None, {"path_s": 0.1}, message="no collision-free path exists")
    write_plan(tmp_path / "plan.json", bad)
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["status"] == "no_path" and d["nominal_path"] is None and d["corridor"] is None
    assert read_plan(tmp_path / "plan.json").status == "no_path"


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "not found"),
        ("{not json", "not valid JSON"),
        ("[1, 2]", "not a plan file"),
        ('{"format": "cobra-plan/9", "status": "path"}', "format"),
        ('{"format": "cobra-plan/1", "status": "flying"}', "status"),
        ('{"format": "cobra-plan/1", "status": "path"}', "map"),
    ],
)
def test_read_plan_refuses_bad_files(tmp_path: Path, content: str | None, match: str) -> None:
    p = tmp_path / "plan.json"
    if content is not None:
        p.write_text(content)
    with pytest.raises(InvalidInput, match=match):
        read_plan(p)


def test_read_plan_refuses_bad_fields(tmp_path: Path) -> None:
    rec = _record()
    d = rec.to_dict()
    cases = [
        ("map", {**d["map"], "bounds": [0, 0, 1]}, "map.bounds"),
        ("nominal_path", [[0, 0], [1]], "nominal_path"),
        ("corridor", [{"A": [[1, 0]], "b": [1, 2], "vertices": [[0, 0], [1, 0], [0, 1]]}], r"corridor\[0\].b"),
        ("corridor", None, "corridor: missing"),
    ]
    for key, value, match in cases:
        p = tmp_path / f"{key}.json"
        p.write_text(json.dumps({**d, key: value}))
        with pytest.raises(InvalidInput, match=match):
            read_plan(p)
    p = tmp_path / "binary.json"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidInput):
        read_plan(p)


def test_plan_format_2_heading_and_gait_round_trip_and_version_1_still_read(tmp_path: Path) -> None:
    """Format 2 carries a heading and a gait per waypoint; a version 1 file (without them) still reads."""
    import json

    rec = _record()
    n = len(rec.nominal_path)
    heading = np.linspace(0.0, 1.0, n)
    gaits = tuple(["forward"] * (n - 1) + [None])
    rec2 = PlanRecord(rec.status, rec.map, rec.nominal_path, rec.corridor, rec.timings, planner="lattice",
                      nominal_heading=heading, nominal_gait=gaits)
    write_plan(tmp_path / "plan.json", rec2)
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["format"] == "cobra-plan/2" and d["nominal_gait"][-1] is None
    back = read_plan(tmp_path / "plan.json")
    np.testing.assert_allclose(back.nominal_heading, heading)
    assert back.nominal_gait == gaits
    d["format"] = "cobra-plan/1"
    for k in ("nominal_heading", "nominal_gait"):
        d.pop(k)
    (tmp_path / "v1.json").write_text(json.dumps(d))
    old = read_plan(tmp_path / "v1.json")
    assert old.nominal_heading is None and old.nominal_gait is None
    np.testing.assert_allclose(old.nominal_path, rec.nominal_path)
    d["nominal_gait"] = ["forward"]  # one per waypoint, or refused
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(InvalidInput, match="nominal_gait"):
        read_plan(tmp_path / "bad.json")
