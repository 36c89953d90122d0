"""MuJoCo benchmark (issue 4): 10 s of sidewind-left at a 1 ms physics step with full logging.

Targets: CoM displacement >= 1.0 m; real-time factor >= 30 (simulated time / wall time of the run
including logging and post-processing; model compile excluded). Also reported: the same run with
the other friction cone (configs/mujoco.yaml uses pyramidal; elliptic costs more per step).

Environment knob: COBRA_BENCH_MUJOCO_REPEATS (default 3; the best run counts, the machine is shared).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

TARGET_DISTANCE_M = 1.0
TARGET_RTF = 30.0


def _best(desc, joints, settings, repeats: int):
    from cobra_cli.sim.mujoco_engine import simulate_run

    best = None
    for _ in range(repeats):
        run = simulate_run(desc, joints, (0.0, 0.0, 0.0), settings=settings)
        if best is None or run.realtime_factor > best.realtime_factor:
            best = run
    return best


def run() -> dict[str, Any]:
    import numpy as np

    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.engines import joints_for_gait
    from cobra_cli.sim.mjcf import load_mujoco_settings

    repeats = int(os.environ.get("COBRA_BENCH_MUJOCO_REPEATS", "3"))
    desc = load_description()
    joints = joints_for_gait(desc, "sidewind-left", 10.0)
    s = load_mujoco_settings()
    r = _best(desc, joints, s, repeats)
    dist = float(np.linalg.norm(r.com[-1, :2] - r.com[0, :2]))
    other = "elliptic" if s.physics.cone == "pyramidal" else "pyramidal"
    rp = _best(desc, joints, dataclasses.replace(s, physics=dataclasses.replace(s.physics, cone=other)), repeats)
    return {
        "timestep_s": s.physics.timestep_s,
        "cone": s.physics.cone,
        "distance_m": dist,
        "realtime_factor": r.realtime_factor,
        "wall_time_s": r.wall_time_s,
        "other_cone": other,
        "other_cone_realtime_factor": rp.realtime_factor,
        "other_cone_distance_m": float(np.linalg.norm(rp.com[-1, :2] - rp.com[0, :2])),
        "load_average_1min": os.getloadavg()[0],
        "target_distance_m": TARGET_DISTANCE_M,
        "target_realtime_factor": TARGET_RTF,
        "distance_ok": dist >= TARGET_DISTANCE_M,
        "realtime_ok": r.realtime_factor >= TARGET_RTF,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
