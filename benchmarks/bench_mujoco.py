"""MuJoCo benchmark (issue 4): 10 s of sidewind-left at a 1 ms physics step with full logging.

Targets: CoM displacement >= 1.0 m; real-time factor >= 30 (simulated time / wall time of the run
including logging and post-processing; model compile excluded). Also reported: the same run with
the other friction cone (configs/mujoco.yaml uses pyramidal; elliptic costs more per step).

Each configuration runs COBRA_BENCH_MUJOCO_REPEATS times (default 5; BENCH_QUICK=1: 1), one cone after
the other in turn, and the median run counts (real-time factor and its wall time; the distance is the
same in every run, the physics is deterministic); the slowest and fastest run are reported beside it.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

from cobra_cli.robot.cpg import load_cpg_settings
from cobra_cli.robot.gaits import load_gaits

TARGET_DISTANCE_M = 1.0
TARGET_RTF = 30.0


TITLE = "MuJoCo (issue 4)"
NOTES = (
    "10 s of sidewind-left from the straight body at a 1 ms step, logging and post-processing included, "
    "model compile excluded. realtime_factor = simulated / wall time, the median of the repeats (runs "
    "of the two friction cones alternate, so load changes hit both alike); _min / _max: the slowest and "
    "fastest run."
)


def _runs(desc, joints, settings_list, repeats: int) -> list[list]:
    """Per settings, the runs (repeats of each, the settings taken in turn)."""
    from cobra_cli.sim.mujoco_engine import simulate_run

    out: list[list] = [[] for _ in settings_list]
    for _ in range(repeats):
        for i, s in enumerate(settings_list):
            out[i].append(simulate_run(desc, joints, (0.0, 0.0, 0.0), settings=s))
    return out


def _median_run(runs: list):
    """The run of median real-time factor (the lower middle one for an even count)."""
    return sorted(runs, key=lambda r: r.realtime_factor)[(len(runs) - 1) // 2]


def run() -> dict[str, Any]:
    import numpy as np

    from cobra_cli.robot.description import load_description
    from cobra_cli.sim.engines import joints_for_gait
    from cobra_cli.sim.mjcf import load_mujoco_settings

    default = "1" if os.environ.get("BENCH_QUICK") == "1" else "5"
    repeats = max(1, int(os.environ.get("COBRA_BENCH_MUJOCO_REPEATS", default)))
    desc = load_description()
    joints = joints_for_gait(desc, "sidewind-left", 10.0, load_cpg_settings(), load_gaits(desc=desc))
    s = load_mujoco_settings()
    other = "elliptic" if s.physics.cone == "pyramidal" else "pyramidal"
    s_other = dataclasses.replace(s, physics=dataclasses.replace(s.physics, cone=other))
    runs, runs_other = _runs(desc, joints, [s, s_other], repeats)
    r, rp = _median_run(runs), _median_run(runs_other)
    rtf = [x.realtime_factor for x in runs]
    dist = float(np.linalg.norm(r.com[-1, :2] - r.com[0, :2]))
    return {
        "timestep_s": s.physics.timestep_s,
        "cone": s.physics.cone,
        "distance_m": dist,
        "repeats": repeats,
        "realtime_factor": r.realtime_factor,
        "realtime_factor_min": min(rtf),
        "realtime_factor_max": max(rtf),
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
