"""Speed of the robot model (issue 3): discovered by benchmarks/run.py, which calls run() -> dict.

Targets (issue 3): a 0.1 s prediction horizon at 200 Hz (20 steps) <= 2 ms; a 10 s open-loop run
>= 50 x real time. One ROM evaluation and one motion-model step are reported in microseconds.
"""

from __future__ import annotations

import time

import numpy as np


def _best(fn, n: int, repeat: int = 5, clock=time.perf_counter) -> float:
    """Best of ``repeat`` means over ``n`` calls, seconds per call (wall clock by default)."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = clock()
        for _ in range(n):
            fn()
        best = min(best, (clock() - t0) / n)
    return best


def run() -> dict:
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.kinematics import straight_base_state
    from cobra_cli.robot.motion import MotionModel, planar_twist
    from cobra_cli.robot.rom import ReducedOrderModel, load_rom_settings

    desc = load_description()
    model = MotionModel(desc, load_rom_settings())
    rom = ReducedOrderModel(desc, model.settings, model.kin)
    p = load_gaits(desc=desc)["sidewind-left"].params
    x = model.cpg.initial_state(p, settled=True)
    u = p.as_vector()
    X_b = straight_base_state(desc, (0.0, 0.0), 0.0)
    X_b[6:] = x[desc.n_joints : 2 * desc.n_joints] * np.sin(x[: desc.n_joints])
    P = model.kin.fk(X_b)
    V = np.random.default_rng(0).normal(size=P.shape)
    w = np.ones(desc.n_links)

    eye = np.eye(3)
    t_ref = _best(lambda: eye @ eye, 2000)  # machine-speed reference: one tiny numpy call
    t_rom = _best(lambda: rom.evaluate(X_b), 200)
    t_twist = _best(lambda: planar_twist(P, V, w), 500)
    t_step = _best(lambda: model.step(X_b, x, u), 100)
    t_h20 = _best(lambda: model.predict(X_b, x, u, 20), 100)
    t_10s = _best(lambda: model.run_params(p, 10.0), 1, repeat=3)
    # CPU time of this process: less sensitive to other jobs on a shared machine
    c_h20 = _best(lambda: model.predict(X_b, x, u, 20), 100, clock=time.process_time)
    c_10s = _best(lambda: model.run_params(p, 10.0), 1, repeat=3, clock=time.process_time)
    return {
        "reference_numpy_3x3_matmul_us": t_ref * 1e6,
        "rom_evaluation_us": t_rom * 1e6,
        "motion_core_twist_us": t_twist * 1e6,
        "motion_step_us": t_step * 1e6,
        "horizon_20_steps_ms": t_h20 * 1e3,
        "horizon_20_steps_target_ms": 2.0,
        "horizon_20_steps_ok": t_h20 * 1e3 <= 2.0,
        "open_loop_10s_realtime_factor": 10.0 / t_10s,
        "open_loop_10s_target_factor": 50.0,
        "open_loop_10s_ok": 10.0 / t_10s >= 50.0,
        "horizon_20_steps_cpu_ms": c_h20 * 1e3,
        "open_loop_10s_cpu_realtime_factor": 10.0 / c_10s,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
