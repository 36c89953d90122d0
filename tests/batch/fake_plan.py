"""A stand-in for `cobra plan MAP --out DIR` used by the batch tests to make a job sleep, crash or
report gait metrics on demand (chosen by the map's name); it writes plan.json like cobra plan does."""

import json
import os
import sys
import time
from pathlib import Path

import yaml

map_path, _, out = sys.argv[1], sys.argv[2], sys.argv[3]
data = yaml.safe_load(Path(map_path).read_text())
name = data.get("name", Path(map_path).stem) if isinstance(data, dict) else Path(map_path).stem
if "sleep" in name:
    time.sleep(60)
if "abort" in name:
    os.abort()
if "refuse" in name:
    print(f"error: {map_path}:1: bounds: degenerate", file=sys.stderr)
    sys.exit(2)
plan = {
    "format": "cobra-plan/1",
    "status": "corridor",
    "map": {"name": name},
    "timings": {"path_s": 0.5, "corridor_s": 0.25},
}
if "gait" in name:
    plan["status"] = "reached" if "ok" in name else "failed"
    plan["metrics"] = {
        "reached": "ok" in name,
        "final_distance_m": 0.1,
        "corridor_violation_max_m": 0.0,
        "nmpc_solve_ms": {"median": 12.5, "p95": 20.0, "max": 30.0},
        "solver_failures": 0,
        "plan_wall_s": 3.0,
        "traverse_time_s": 8.0,
    }
if "cpg" in name:  # a gait plan `cobra simulate` can replay: 4 s of a constant sidewinding-like CPG input
    plan["map"].update(
        start=[0.0, 0.0, 0.0], goal=[0.05, 0.0] if "near" in name else [0.0, 5.0], goal_tolerance=0.15
    )
    h = 0.3 if "tight" in name else 1.5
    plan["corridor"] = [{"vertices": [[-h, -h], [h, -h], [h, h], [-h, h]]}]
    plan["cpg"] = {
        "t": [0.0],
        "amplitude": [[0.35, 0.7] * 5 + [0.35]],
        "frequency": [[3.1416] * 11],
        "phase": [[0.7] * 10],
        "duration_s": 4.0,
    }
Path(out).mkdir(parents=True, exist_ok=True)
(Path(out) / "plan.json").write_text(json.dumps(plan))
if plan["status"] == "failed":
    print("error: gait: goal not reached", file=sys.stderr)
    sys.exit(1)
