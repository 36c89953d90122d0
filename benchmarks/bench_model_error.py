"""Prediction error of the NMPC's smooth motion model over the NMPC's own horizon (benchmarks/run.py),
per ground rule (configs/nmpc.yaml ``model.ground_rule``: rows ``plane: ...`` and ``hull: ...``).

The smooth model (robot/body_model.py :func:`body_expr` at configs/nmpc.yaml ``model``) is integrated as
the NMPC's stage integrates it: the twist at each step's midpoint joint state (q, qd), the links' motion
over the step taken from the step's two ends where the model has ``step_velocity``, ``horizon_steps``
steps of ``step_s``, midpoint heading. It starts from steady gait states (the CPG settled, then every
``START_EVERY_S`` after ``WARMUP_S``) of the gait presets (configs/gaits.yaml) and of random NMPC-like
gait numbers (within gait_lower / gait_upper), and is compared at the end of the horizon with
(a) the rule's exact form (the model plant and engine: BodyModel.hard_map; for hull robot/motion.py) and
(b) MuJoCo (sim/mujoco_engine.py) on the same commanded joints, from the simulated CoM and heading;
also the exact form against MuJoCo from the simulated states.
Errors: the CoM position (m) and the heading of the box axis (rad, modulo pi) at the horizon's end;
median and p95 over all starts. Timed: nothing (accuracy only).
"""

from __future__ import annotations

import os

import numpy as np

TITLE = "NMPC model prediction error over its horizon"
NOTES = __doc__.split("\n\n", 1)[1].strip()

WARMUP_S = 2.0
START_EVERY_S = 1.0
N_RANDOM = 6


def _gaits(desc, s, n_random: int, seed: int = 0):
    from cobra_cli.control.nmpc import gait_params
    from cobra_cli.robot.gaits import load_gaits

    out = [(name, g.params) for name, g in load_gaits(desc=desc).items()]
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(s.gait_lower, float), np.asarray(s.gait_upper, float)
    for i in range(n_random):
        g = lb + (ub - lb) * rng.random(len(lb))
        g[0] = min(g[0], 0.45)  # the NMPC's steady gaits keep the body low (max_com_height_m)
        out.append((f"random-{i}", gait_params(g, desc)))
    return out


def _wrap_pi(a):
    """Angle difference modulo pi (the box axis has no sense), in [-pi/2, pi/2)."""
    return (np.asarray(a) + 0.5 * np.pi) % np.pi - 0.5 * np.pi


def smooth_predictions(model, q, qd, starts, step_n: int, n_steps: int, com0, psi0):
    """The smooth model's CoM (S, 2) and box heading (S,) after n_steps NMPC steps of step_n samples from
    each start (com0 (S, 2), level heading psi0 (S,)). q, qd (T, nj) at the CPG rate."""
    from cobra_cli.robot.body_model import integrate_planar

    k0 = np.asarray(starts)[:, None] + step_n * np.arange(n_steps)[None, :]  # (S, K) step starts
    mid, k1 = k0 + step_n // 2, k0 + step_n
    S, K = mid.shape
    tw = np.asarray(_twist_fun(model, step_n * model_dt(model)).map(S * K)(
        q[mid.ravel()].T, qd[mid.ravel()].T, q[k0.ravel()].T, q[k1.ravel()].T)).T.reshape(S, K, 3)
    ends = np.asarray(starts) + step_n * n_steps
    th_end = np.asarray(model.smooth_fun.map(S)(q[ends].T, qd[ends].T)[1]).ravel()
    h = step_n * model_dt(model)
    com, hd = np.empty((S, 2)), np.empty(S)
    for i in range(S):
        _, c, p = integrate_planar(tw[i], com0[i], psi0[i], 0.0, h)
        com[i], hd[i] = c[-1], p[-1] + th_end[i]
    return com, hd


def _twist_fun(model, h: float):
    """(q, qd, q0, q1) -> twist as the NMPC's stage evaluates it (the step form where the model has it)."""
    import casadi as ca

    from cobra_cli.robot.body_model import body_expr

    nj = model.desc.n_joints
    q, qd, q0, q1 = (ca.SX.sym(n, nj) for n in ("q", "qd", "q0", "q1"))
    if model.settings.uses_step():
        tw = body_expr(q, qd, model.desc, model.settings, True, (q0, q1, h))[0]
    else:
        tw = body_expr(q, qd, model.desc, model.settings, True)[0]
    return ca.Function("twist", [q, qd, q0, q1], [tw])


def model_dt(model) -> float:
    return float(getattr(model, "dt", 0.005))


def _exact_run(model, q, qd, dt):
    """The rule's exact form along q, qd (T, nj) from the origin: CoM (T, 2), box heading (T,), level heading (T,)."""
    from cobra_cli.robot.body_model import integrate_planar

    T = len(q)
    tw, th = (np.asarray(a) for a in model.hard_map(T)(q.T, qd.T)[:2])
    th = th.ravel()
    _, c, p = integrate_planar(tw.T[: T - 1], np.zeros(2), -th[0], 0.0, dt)
    com = np.vstack([np.zeros(2), c])
    psi = np.concatenate([[-th[0]], p])
    return com, psi + th, psi, tw.T, th


def run() -> dict:
    import dataclasses

    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.robot.body_model import BodyModel, integrate_planar
    from cobra_cli.robot.cpg import CPG, JointTrajectory, load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import load_rom_settings, rom_batch

    quick = os.environ.get("BENCH_QUICK") == "1"
    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    cpg = CPG(desc.n_joints, cs)
    rules = ("plane", "hull")
    models = {r: BodyModel(desc, dataclasses.replace(s.model, ground_rule=r)) for r in rules}
    exact = MotionModel(desc, load_rom_settings(), cs)
    step_n = int(round(s.step_s / cpg.dt))
    n_steps = int(s.horizon_steps)
    hor = step_n * n_steps
    duration = 6.0 if quick else WARMUP_S + 8.0 + hor * cpg.dt
    use_mujoco = os.environ.get("COBRA_BENCH_MODEL_ERROR_MUJOCO", "1") == "1"
    err = {(r, k): ([], []) for r in rules for k in ("exact", "mujoco", "exact_vs_mujoco")}
    per_gait: dict[str, dict] = {}
    for name, p in _gaits(desc, s, 1 if quick else N_RANDOM)[: 3 if quick else None]:
        x0 = cpg.initial_state(p, settled=True)
        T = int(round(duration / cpg.dt))
        _, q, qd = cpg.rollout(x0, np.broadcast_to(p.as_vector(), (T, 3 * desc.n_joints - 1)))
        q, qd = q[:T], qd[:T]
        starts = np.arange(int(WARMUP_S / cpg.dt), T - hor - 1, int(START_EVERY_S / cpg.dt))
        if len(starts) == 0:
            continue
        mj = None
        if use_mujoco:
            from cobra_cli.sim.mjcf import load_mujoco_settings
            from cobra_cli.sim.mujoco_engine import simulate_run

            mj = simulate_run(desc, JointTrajectory(t=cpg.dt * np.arange(T), q=q, qd=qd), (0.0, 0.0, 0.0),
                              settings=load_mujoco_settings())
            k = np.clip(np.round(np.asarray(starts) * cpg.dt / (mj.t[1] - mj.t[0])).astype(int), 0, len(mj.t) - 1)
            kh = np.clip(np.round((np.asarray(starts) + hor) * cpg.dt / (mj.t[1] - mj.t[0])).astype(int), 0,
                         len(mj.t) - 1)
            r = rom_batch(mj.P_links, mj.mass, 0.015)
        row = per_gait.setdefault(name, {})
        for rule, model in models.items():
            # (a) the rule's exact form along the same joints
            com_e, hd_e, psi_e, tw_e, th_e = _exact_run(model, q, qd, cpg.dt)
            c, h = smooth_predictions(model, q, qd, starts, step_n, n_steps, com_e[starts], psi_e[starts])
            e = np.linalg.norm(c - com_e[starts + hor], axis=1)
            err[rule, "exact"][0].extend(e)
            err[rule, "exact"][1].extend(np.abs(_wrap_pi(h - hd_e[starts + hor])))
            row[f"{rule} exact_travel_m"] = float(np.median(np.linalg.norm(com_e[starts + hor] - com_e[starts], axis=1)))
            row[f"{rule} vs_exact_com_median_m"] = float(np.median(e))
            if mj is None:
                continue
            # (b) MuJoCo on the same commanded joints, from its simulated CoM and heading
            th0 = np.asarray(model.smooth_fun.map(len(starts))(q[starts].T, qd[starts].T)[1]).ravel()
            c, h = smooth_predictions(model, q, qd, starts, step_n, n_steps, mj.com[k, :2], r.heading[k] - th0)
            e = np.linalg.norm(c - mj.com[kh, :2], axis=1)
            err[rule, "mujoco"][0].extend(e)
            err[rule, "mujoco"][1].extend(np.abs(_wrap_pi(h - r.heading[kh])))
            row[f"{rule} vs_mujoco_com_median_m"] = float(np.median(e))
            # the exact form from the same simulated states (its own error against the physics)
            for i, k0 in enumerate(k):
                a, b = starts[i], starts[i] + hor
                if rule == "hull":  # robot/motion.py from the simulated 6-DoF base pose
                    kr = exact.predict_from_joints(mj.X_b[k0], q[a : b + 1], cpg.dt)
                    c_end = kr.com[-1, :2]
                    h_end = rom_batch(kr.P[[0, -1]], mj.mass, 0.015, float(r.heading[k0])).heading[-1]
                else:  # the exact twists from the simulated CoM and box heading
                    _, cc, pp = integrate_planar(tw_e[a:b], mj.com[k0, :2], float(r.heading[k0]) - th_e[a], 0.0, cpg.dt)
                    c_end, h_end = cc[-1], pp[-1] + th_e[b]
                err[rule, "exact_vs_mujoco"][0].append(np.linalg.norm(c_end - mj.com[kh[i], :2]))
                err[rule, "exact_vs_mujoco"][1].append(abs(float(_wrap_pi(h_end - r.heading[kh[i]]))))
    out = {"horizon_s": hor * cpg.dt, "configured rule": s.model.ground_rule,
           "hull": f"ground_smoothing_m {s.model.ground_smoothing_m}", "plane": f"ground_weight_m {s.model.ground_weight_m}"}
    for rule in rules:
        for key, label in (("exact", "smooth vs exact"), ("mujoco", "smooth vs MuJoCo"),
                           ("exact_vs_mujoco", "exact vs MuJoCo")):
            e_c, e_h = np.asarray(err[rule, key][0]), np.asarray(err[rule, key][1])
            if len(e_c) == 0:
                continue
            out[f"{rule}: {label}"] = {"starts": len(e_c), "com_median_m": float(np.median(e_c)),
                                       "com_p95_m": float(np.percentile(e_c, 95)),
                                       "heading_median_rad": float(np.median(e_h)),
                                       "heading_p95_rad": float(np.percentile(e_h, 95))}
    for name, row in per_gait.items():
        out[f"gait {name}"] = row
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
