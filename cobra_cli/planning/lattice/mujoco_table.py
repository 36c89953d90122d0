"""The primitive table measured in MuJoCo (table.py ``load_primitive_table(..., engine="mujoco")``).

Each gait runs on flat ground from the straight body at rest: its ramped start (CPGSchedule.ramped_start,
the "start" primitive, measured from t = 0 to the end of the ramp plus switch_settle_s), then
``warmup_cycles`` cycles, and the next cycle is measured as the kinematic table measures it (cycle, mean
half cycle, swept footprint of the simulated links: sim/mujoco_engine.py simulate_run). The CoM and
heading are the ROM's (eqs. 2-4) on the simulated link origins; the link frames come from the simulated
base state through the kinematic chain. Gait changes are modelled as in the kinematic table
(primitives.switch_primitives).
"""

from __future__ import annotations

import numpy as np

from cobra_cli.planning.lattice.footprint import swept_footprint
from cobra_cli.planning.lattice.primitives import (
    REST,
    Primitive,
    _com_path,
    _rel,
    _sweep,
    multi_cycle_primitives,
    ramp_duration,
    switch_primitives,
)
from cobra_cli.robot.cpg import CPG, CPGSchedule, run_schedule


def measure_mujoco_table(desc, params, cpg_settings, rom_settings, settings, mujoco_settings) -> list[Primitive]:
    from cobra_cli.robot.kinematics import Kinematics
    from cobra_cli.robot.rom import rom_batch
    from cobra_cli.sim.mujoco_engine import simulate_run

    kin = Kinematics(desc)
    cpg = CPG(desc.n_joints, cpg_settings)
    r, S, simp, W = float(desc.radius), settings.footprint_sample_step_m, settings.footprint_simplify_m, \
        settings.warmup_cycles
    prims: list[Primitive] = []
    for name, p in params.items():
        sched = CPGSchedule.ramped_start(p, cpg_settings)
        t_ramp = ramp_duration(np.asarray(sched.U)[0], p.as_vector(), cpg_settings) + settings.switch_settle_s
        period = 1.0 / (float(np.mean(p.frequency)) / (2 * np.pi))
        joints, _ = run_schedule(cpg, sched, t_ramp + (W + 1) * period)
        run = simulate_run(desc, joints, (0.0, 0.0, 0.0), world=None, settings=mujoco_settings)
        rom = rom_batch(run.P_links, run.mass, rom_settings.epsilon_m, 0.0, rom_settings.heading_hold_ratio)
        c, h, t = rom.P_com, rom.heading, run.t

        ks, k0, kh, k1 = (int(np.argmin(np.abs(t - tt))) for tt in
                          (t_ramp, t_ramp + W * period, t_ramp + (W + 0.5) * period, t_ramp + (W + 1) * period))
        full = _rel(c, h, k0, k1)
        half = 0.5 * (_rel(c, h, k0, kh) + _rel(c, h, kh, k1))
        fp_full = swept_footprint(_sweep(desc, kin, run.X_b, c, h, k0, k1, S), r, simp)
        halves = [_sweep(desc, kin, run.X_b, c, h, a, b, S) for a, b in ((k0, kh), (kh, k1))]
        fp_half = swept_footprint(np.concatenate(halves), r, simp)
        prims.append(Primitive(name, "cycle", name, name, full, float(t[k1] - t[k0]), fp_full, _com_path(c, h, k0, k1)))
        prims.append(Primitive(f"{name}/2", "half", name, name, half, 0.5 * float(t[k1] - t[k0]), fp_half,
                               np.vstack([_com_path(c, h, k0, kh), _com_path(c, h, kh, k1)])))
        fp_start = swept_footprint(_sweep(desc, kin, run.X_b, c, h, 0, ks, S), r, simp)
        prims.append(Primitive(f"rest->{name}", "start", name, REST, _rel(c, h, 0, ks), float(t[ks]), fp_start,
                               _com_path(c, h, 0, ks)))
    # same order as the kinematic table: cycles and halves, then starts, then switches
    order = [q for q in prims if q.kind != "start"] + [q for q in prims if q.kind == "start"]
    order += multi_cycle_primitives(order, settings.multi_cycle_min_m, extra=settings.multi_cycle_extra)
    return order + switch_primitives(order, params, cpg_settings, settings)
