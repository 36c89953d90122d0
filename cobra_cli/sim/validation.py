"""Validation of the reduced-order model against the MuJoCo simulation (the paper's evaluation).

(1) Contact: the ROM's contact estimate (eq. 7, epsilon from configs/rom.yaml) computed from the
    simulated link positions against MuJoCo's link-ground contacts (normal force with hysteresis),
    per link and overall (paper Fig. "contact-signal").
(2) Prediction: every ``reset_period_s`` the motion model (eq. 9, cobra_cli.robot.motion) starts from
    the simulated base state X_b and predicts ``horizon_s`` at the joint rate (200 Hz) along the
    simulated (or commanded) joints; the horizon-end CoM error, absolute and relative to the distance
    the simulated CoM travelled in that horizon (paper Fig. "com-pred").
(3) Open loop: one prediction over the whole run from the first simulated state.

Diagnostics for where the model falls short: the contact agreement against epsilon, the slip of the
contact points in the simulation (material velocity of the link geom at each contact point against the
velocity of the link origin, which the no-slip model holds still), and the heading error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.description import RobotDescription
from cobra_cli.sim.mjcf import MujocoSettings, ValidationSettings
from cobra_cli.sim.mujoco_engine import MujocoRun, hysteresis


@dataclass(frozen=True, eq=False)
class ContactValidation:
    """C_rom, C_phys (T, N) bool; agreement: fraction of (sample, link) pairs that agree;
    per_link (N,) agreement; false_contact / missed_contact: fractions of all pairs where the ROM says
    contact and the physics not / the reverse; rom_links, phys_links: mean contact links per sample."""

    C_rom: np.ndarray
    C_phys: np.ndarray
    agreement: float
    per_link: np.ndarray
    false_contact: float
    missed_contact: float
    rom_links: float
    phys_links: float

    def summary(self) -> dict:
        return {
            "agreement": self.agreement,
            "per_link": self.per_link,
            "false_contact_rate": self.false_contact,
            "missed_contact_rate": self.missed_contact,
            "rom_contact_links_mean": self.rom_links,
            "physics_contact_links_mean": self.phys_links,
        }


@dataclass(frozen=True, eq=False)
class ComPrediction:
    """Short-horizon predictions: start (H,) sample indices, com (H, S, 3) predicted CoM over each
    horizon (S = horizon samples + 1), error (H,) horizon-end CoM error in the ground plane, m,
    travelled (H,) distance of the simulated CoM over the horizon, m, relative = error / travelled."""

    horizon_s: float
    rate_hz: float
    joints: str
    start: np.ndarray
    com: np.ndarray
    error: np.ndarray
    travelled: np.ndarray

    @property
    def relative(self) -> np.ndarray:
        return self.error / np.maximum(self.travelled, 1e-9)

    def summary(self) -> dict:
        return {
            "horizon_s": self.horizon_s,
            "rate_hz": self.rate_hz,
            "joints": self.joints,
            "n_horizons": int(len(self.start)),
            "median_error_m": float(np.median(self.error)),
            "p95_error_m": float(np.percentile(self.error, 95)),
            "median_travelled_m": float(np.median(self.travelled)),
            "median_relative_error": float(np.median(self.relative)),
        }


@dataclass(frozen=True, eq=False)
class OpenLoop:
    """Whole-run prediction: t (T,), com (T, 3) predicted, heading (T,) predicted ROM heading."""

    joints: str
    t: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    final_error_m: float
    travelled_m: float
    heading_error_rad: float

    def summary(self) -> dict:
        return {
            "joints": self.joints,
            "duration_s": float(self.t[-1] - self.t[0]),
            "final_error_m": self.final_error_m,
            "simulated_displacement_m": self.travelled_m,
            "relative_error": self.final_error_m / max(self.travelled_m, 1e-9),
            "final_heading_error_deg": float(np.degrees(self.heading_error_rad)),
        }


@dataclass(frozen=True, eq=False)
class ValidationReport:
    run: MujocoRun
    sim_heading: np.ndarray
    contact: ContactValidation
    prediction: ComPrediction
    open_loop: OpenLoop
    diagnostics: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        r = self.run
        disp = r.com[-1, :2] - r.com[0, :2]
        return {
            "contact_agreement": self.contact.agreement,
            "contact": self.contact.summary(),
            "com_prediction": self.prediction.summary(),
            "open_loop": self.open_loop.summary(),
            "simulation": {
                "duration_s": r.duration_s,
                "displacement_m": float(np.linalg.norm(disp)),
                "displacement_xy_m": disp,
                "heading_change_deg": float(np.degrees(self.sim_heading[-1] - self.sim_heading[0])),
                "realtime_factor": r.realtime_factor,
                "timestep_s": r.timestep_s,
            },
            "diagnostics": self.diagnostics,
        }


def contact_validation(run: MujocoRun, epsilon: float, heading0: float | None = None) -> ContactValidation:
    """(1): eq. (7) on the simulated links against the physics contacts."""
    from cobra_cli.robot.rom import rom_batch

    C = rom_batch(run.P_links, run.mass, epsilon, heading0).C
    Cp = run.contacts
    agree = np.equal(C, Cp)
    return ContactValidation(
        C_rom=C,
        C_phys=Cp,
        agreement=float(agree.mean()),
        per_link=agree.mean(axis=0),
        false_contact=float((C & ~Cp).mean()),
        missed_contact=float((~C & Cp).mean()),
        rom_links=float(C.sum(axis=1).mean()),
        phys_links=float(Cp.sum(axis=1).mean()),
    )


def _horizon_joints(run: MujocoRun, k: int, n: int, source: str) -> np.ndarray:
    """Joint samples (n + 1, n_joints) from sample k: the simulated joints, or the commanded joint
    increments added to the simulated joints at k (so the shape at k is the simulated one)."""
    q_sim = run.X_b[:, 6:]
    if source == "simulated":
        return q_sim[k : k + n + 1]
    return q_sim[k] + (run.q_cmd[k : k + n + 1] - run.q_cmd[k])


def com_prediction(run: MujocoRun, model, horizon_s: float, period_s: float, source: str) -> ComPrediction:
    """(2): predictions of ``horizon_s`` every ``period_s`` from the simulated states."""
    dt = float(run.t[1] - run.t[0])
    n = int(round(horizon_s / dt))
    every = max(1, int(round(period_s / dt)))
    if n < 1 or len(run.t) <= n:
        raise InvalidInput(f"validation: horizon {horizon_s} s does not fit a run of {run.duration_s:.2f} s")
    starts = np.arange(0, len(run.t) - n, every)
    com_sim = run.com
    preds, err, trav = [], [], []
    for k in starts:
        kr = model.predict_from_joints(run.X_b[k], _horizon_joints(run, k, n, source), dt)
        c = kr.com
        preds.append(c)
        err.append(np.linalg.norm(c[-1, :2] - com_sim[k + n, :2]))
        trav.append(np.linalg.norm(com_sim[k + n, :2] - com_sim[k, :2]))
    return ComPrediction(
        horizon_s=n * dt,
        rate_hz=1.0 / dt,
        joints=source,
        start=starts,
        com=np.asarray(preds),
        error=np.asarray(err),
        travelled=np.asarray(trav),
    )


def open_loop(run: MujocoRun, model, source: str, sim_heading: np.ndarray) -> OpenLoop:
    """(3): one prediction over the whole run from the first simulated state."""
    dt = float(run.t[1] - run.t[0])
    q = _horizon_joints(run, 0, len(run.t) - 1, source)
    kr = model.predict_from_joints(run.X_b[0], q, dt)
    from cobra_cli.robot.rom import rom_batch

    h = rom_batch(kr.P, run.mass, 0.015, float(sim_heading[0])).heading
    com_sim = run.com
    return OpenLoop(
        joints=source,
        t=run.t.copy(),
        com=kr.com,
        heading=h,
        final_error_m=float(np.linalg.norm(kr.com[-1, :2] - com_sim[-1, :2])),
        travelled_m=float(np.linalg.norm(com_sim[-1, :2] - com_sim[0, :2])),
        heading_error_rad=float(h[-1] - sim_heading[-1]),
    )


def geom_low_points(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings) -> np.ndarray:
    """(T, N) height above the ground of the lowest surface point of each link's collision geom (box
    corner or capsule end, :func:`cobra_cli.sim.mjcf.link_low_points`), from the simulated states."""
    import mujoco

    from cobra_cli.sim.mjcf import build_model, link_low_points, model_index

    model = build_model(desc, settings)
    data = mujoco.MjData(model)
    idx = model_index(model, desc)
    low = np.empty((len(run.t), desc.n_links))
    for k in range(len(run.t)):
        data.qpos[:] = run.qpos[k]
        mujoco.mj_kinematics(model, data)
        low[k] = link_low_points(model, data, idx)
    return low


def slip_statistics(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings, world=None) -> dict:
    """Horizontal speed of the link geom material at each ground contact point (true slip) and of the
    origin of the touching link (what eq. 9 holds still), force weighted, against the CoM speed."""
    import mujoco

    from cobra_cli.sim.mjcf import build_model, model_index

    gc = run.ground_contacts
    if len(gc.k) == 0:
        return {}
    model = build_model(desc, settings, world)
    data = mujoco.MjData(model)
    idx = model_index(model, desc)
    v6 = np.zeros(6)
    v_pt = np.zeros(len(gc.k))
    v_org = np.zeros(len(gc.k))
    order = np.argsort(gc.k, kind="stable")
    last = -1
    vel = np.zeros((desc.n_links, 6))
    for j in order:
        k = int(gc.k[j])
        if k != last:
            data.qpos[:] = run.qpos[k]
            data.qvel[:] = run.qvel[k]
            mujoco.mj_forward(model, data)
            for i, b in enumerate(idx.body):
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, int(b), v6, 0)
                vel[i] = v6
            xpos = data.xpos[idx.body].copy()
            last = k
        i = int(gc.link[j])
        w, v = vel[i, :3], vel[i, 3:]
        vp = v + np.cross(w, gc.pos[j] - xpos[i])
        v_pt[j] = np.hypot(vp[0], vp[1])
        v_org[j] = np.hypot(v[0], v[1])
    f = np.maximum(gc.force, 0.0)
    dt = float(run.t[1] - run.t[0])
    v_com = np.linalg.norm(np.diff(run.com[:, :2], axis=0), axis=1) / dt
    return {
        "contact_point_speed_median_m_s": float(np.median(v_pt)),
        "contact_point_speed_force_weighted_m_s": float(np.sum(f * v_pt) / max(f.sum(), 1e-12)),
        "contact_link_origin_speed_median_m_s": float(np.median(v_org)),
        "contact_link_origin_speed_force_weighted_m_s": float(np.sum(f * v_org) / max(f.sum(), 1e-12)),
        "com_speed_median_m_s": float(np.median(v_com)),
        "force_fraction_sliding_over_5mm_s": float(f[v_pt > 0.005].sum() / max(f.sum(), 1e-12)),
    }


def validate_run(
    run: MujocoRun,
    desc: RobotDescription,
    settings: MujocoSettings,
    rom_settings=None,
    diagnostics: bool = True,
) -> ValidationReport:
    """The three evaluations (module docstring) of one simulated run."""
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import load_rom_settings, rom_batch

    v: ValidationSettings = settings.validation
    rs = rom_settings or load_rom_settings()
    model = MotionModel(desc, rs)
    sim_rom = rom_batch(run.P_links, run.mass, rs.epsilon_m, float(run.X_b[0, 5]), rs.heading_hold_ratio)
    contact = contact_validation(run, rs.epsilon_m, float(run.X_b[0, 5]))
    pred = com_prediction(run, model, v.horizon_s, v.reset_period_s, v.joints_source)
    ol = open_loop(run, model, v.open_loop_joints, sim_rom.heading)
    diag: dict = {}
    if diagnostics:
        diag["contact_agreement_vs_epsilon"] = {
            f"{eps:g}": contact_validation(run, eps).agreement for eps in (0.002, 0.005, 0.01, 0.015, 0.02)
        }
        z = run.P_links[:, 2, :]
        Cp = run.contacts
        if Cp.any():
            diag["physics_contact_link_origin_height_m"] = {
                "median": float(np.median(z[Cp])),
                "p95": float(np.percentile(z[Cp], 95)),
                "link_radius": desc.radius,
                "link_shape": settings.links.shape,
            }
        other = "commanded" if v.joints_source == "simulated" else "simulated"
        diag[f"com_prediction_{other}_joints"] = com_prediction(
            run, model, v.horizon_s, v.reset_period_s, other
        ).summary()
        other_ol = "commanded" if v.open_loop_joints == "simulated" else "simulated"
        diag[f"open_loop_{other_ol}_joints"] = open_loop(run, model, other_ol, sim_rom.heading).summary()
        diag["slip"] = slip_statistics(run, desc, settings)
        diag["com_prediction_longer_horizons"] = {
            f"{h:g}": com_prediction(run, model, h, v.reset_period_s, v.joints_source).summary()[
                "median_relative_error"]
            for h in (0.5, 2.0) if len(run.t) > int(round(h / float(run.t[1] - run.t[0]))) + 1
        }
        low = geom_low_points(run, desc, settings)
        Cp = run.contacts
        # Where eq. 7 on link origins falls short: the same test on each link geom's lowest point, and
        # a purely geometric contact (geom within 0.5 mm of the ground), the ceiling of any
        # kinematic estimate against the force-based physics contact.
        diag["contact_agreement_eq7_on_geom_low_points"] = {
            f"{eps:g}": float(np.mean(np.equal(low <= low.min(axis=1, keepdims=True) + eps, Cp)))
            for eps in (0.001, 0.002, 0.005, 0.015)
        }
        diag["contact_agreement_geometric_0.5mm"] = float(np.mean(np.equal(low < 0.0005, Cp)))
        C = contact.C_rom
        zrel = run.P_links[:, 2, :] - run.P_links[:, 2, :].min(axis=1, keepdims=True)
        if (~C & Cp).any() and (C & ~Cp).any():
            diag["missed_contacts"] = {
                "origin_above_lowest_origin_median_m": float(np.median(zrel[~C & Cp])),
                "geom_low_point_median_m": float(np.median(low[~C & Cp])),
            }
            diag["false_contacts"] = {
                "origin_above_lowest_origin_median_m": float(np.median(zrel[C & ~Cp])),
                "geom_low_point_median_m": float(np.median(low[C & ~Cp])),
            }
        raw = hysteresis(run.grf, settings.ground_contact.force_on_n, settings.ground_contact.force_off_n, 1)
        diag["contact_agreement_without_debounce"] = float(np.mean(np.equal(C, raw)))
    return ValidationReport(run=run, sim_heading=sim_rom.heading, contact=contact, prediction=pred,
                            open_loop=ol, diagnostics=diag)


def load_validation_settings(path=None):
    """(MujocoSettings, ROMSettings) for validate-rom. ``path`` (--config) may hold a ``mujoco:`` and/or
    a ``rom:`` section (configs/rom.yaml keys); a file with neither is the mujoco section itself."""
    from cobra_cli.config import read_yaml
    from cobra_cli.robot.rom import load_rom_settings
    from cobra_cli.sim.mjcf import load_mujoco_settings

    if path is None:
        return load_mujoco_settings(), load_rom_settings()
    data = read_yaml(path, what="config file")
    sections = set(data) if isinstance(data, dict) else set()
    mujoco = load_mujoco_settings(path) if ("mujoco" in sections or "rom" not in sections) else load_mujoco_settings()
    rom = load_rom_settings(path) if "rom" in sections else load_rom_settings()
    return mujoco, rom


def gait_trajectory(desc: RobotDescription, gait: str, duration: float):
    """JointTrajectory of a gait preset run open loop from the straight body at rest (the same
    reference the ``simulate`` command uses)."""
    from cobra_cli.sim.engines import joints_for_gait

    return joints_for_gait(desc, gait, duration)


def run_validation(desc: RobotDescription, gait: str, duration: float, settings: MujocoSettings,
                   progress: bool = False, rom_settings=None) -> ValidationReport:
    """Simulate ``gait`` for ``duration`` s in MuJoCo from the straight body at the origin and
    validate the ROM on that run."""
    from cobra_cli.sim.mujoco_engine import simulate_run

    if not (0 < duration < float("inf")):
        raise InvalidInput(f"--duration: must be a positive number of seconds, got {duration}")
    joints = gait_trajectory(desc, gait, duration)
    run = simulate_run(desc, joints, (0.0, 0.0, 0.0), settings=settings, progress=progress)
    return validate_run(run, desc, settings, rom_settings)


def write_validation(report: ValidationReport, out_dir, settings: MujocoSettings, desc: RobotDescription) -> list:
    """Write DIR/validation.json and the figures (atomic, via cobra_cli.io). Returns the paths."""
    from pathlib import Path

    from cobra_cli.io import save_figure, write_json
    from cobra_cli.viz import validation_fig as vf

    out = Path(out_dir)
    r = report.run
    links = [k for k in settings.validation.contact_links if 1 <= k <= desc.n_links] or [1, desc.n_links]
    paths = [write_json(out / "validation.json", report.to_json())]
    paths.append(save_figure(vf.contact_signal_figure(r.t, report.contact.C_rom, report.contact.C_phys, links),
                             out / "contact_signal.png"))
    p = report.prediction
    paths.append(save_figure(vf.com_prediction_figure(r.t, r.com, p.start, p.com, report.open_loop.com,
                                                      p.summary()), out / "com_pred.png"))
    gc = r.ground_contacts
    paths.append(save_figure(vf.contact_raster_figure(r.t, r.contacts, gc.pos[:, :2], gc.link,
                                                      report.contact.C_rom), out / "contacts.png"))
    paths.append(save_figure(vf.ground_force_figure(r.t, r.grf, float(r.mass.sum() * 9.81)),
                             out / "forces.png"))
    return paths
