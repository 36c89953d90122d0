"""Validation of the reduced-order model against the MuJoCo simulation (the paper's evaluation).

(1) Contact against MuJoCo's link-ground contacts (normal force with hysteresis), per link and
    overall (paper Fig. "contact-signal"). The headline (``contact_agreement``): eq. 7 as the NMPC's
    model uses it (robot/body_model.py, exact threshold, configs/nmpc.yaml ``model.contact_epsilon_m``
    on the levelled link origins) on the model's own states: the commanded joints, no MuJoCo state
    (that model's contacts are a function of the joint angles alone, so the commanded joints through
    the motion model fix them). Beside it, on MuJoCo's states: the ROM's estimate
    (configs/rom.yaml ``contact_estimate``: "low_point", the default here, applies eq. 7's threshold
    rule to each link's lowest surface point, box corner or capsule end, from the link orientations,
    FK of the simulated X_b, and the simulated link geometry, configs/mujoco.yaml ``links``, which is
    not the paper's form; "origin" is eq. 7 as the paper writes it, link origins, epsilon_m), and the
    origin form always.
(2) Prediction: every ``reset_period_s`` the motion model (eq. 9, cobra_cli.robot.motion) starts from
    the simulated base state X_b and predicts ``horizon_s`` at the joint rate (200 Hz) along the
    simulated (or commanded) joints; the horizon-end CoM error, absolute and relative to the distance
    the simulated CoM travelled in that horizon (paper Fig. "com-pred").
(3) Open loop: one prediction over the whole run from the first simulated state.

Diagnostics for where the model falls short: the contact agreement against epsilon (both forms), the
slip of the contact points in the simulation (material velocity of the link geom at each contact point
against the velocity of the link origin, which the no-slip model holds still), the servo tracking
(commanded against simulated joints), the motion model given MuJoCo's contacts, eq. 9 applied to the
simulated motion itself (:func:`no_slip_on_simulated_motion`, the ceiling of a no-slip model), and
the heading error.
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


#: what the headline contact agreement measures (validation.json ``contact_agreement_form``)
MODEL_CONTACT_FORM = "eq. 7 as the NMPC's model uses it (levelled link origins), commanded joints, no MuJoCo state"


@dataclass(frozen=True, eq=False)
class ValidationReport:
    """contact_model: the headline (eq. 7 of the NMPC's model on the model's states); contact: the ROM's
    estimate on MuJoCo's states (configs/rom.yaml contact_estimate); contact_origin: eq. 7 on MuJoCo's
    link origins (the paper's form)."""

    run: MujocoRun
    sim_heading: np.ndarray
    contact: ContactValidation
    prediction: ComPrediction
    open_loop: OpenLoop
    contact_model: ContactValidation
    contact_origin: ContactValidation
    diagnostics: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        r = self.run
        disp = r.com[-1, :2] - r.com[0, :2]
        est = self.diagnostics.get("contact_estimate", {})
        return {
            "contact_agreement": self.contact_model.agreement,
            "contact_agreement_form": MODEL_CONTACT_FORM,
            "contact_agreement_mujoco_states": {
                "low_points" if est.get("form") == "low_point" else "rom_estimate": self.contact.agreement,
                "link_origins": self.contact_origin.agreement,
            },
            "contact": self.contact_model.summary(),
            "contact_mujoco_states": self.contact.summary(),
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


def contact_agreement(C: np.ndarray, Cp: np.ndarray) -> ContactValidation:
    """Agreement statistics of a contact estimate C (T, N) bool against the physics contacts Cp."""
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


def contact_validation(run: MujocoRun, epsilon: float, heading0: float | None = None) -> ContactValidation:
    """(1), the paper's form: eq. (7) on the simulated link origins against the physics contacts."""
    from cobra_cli.robot.rom import rom_batch

    return contact_agreement(rom_batch(run.P_links, run.mass, epsilon, heading0).C, run.contacts)


def rom_low_points(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings) -> np.ndarray:
    """(T, N) height of each link's lowest surface point computed by the ROM side
    (:func:`cobra_cli.robot.rom.link_low_points`): forward kinematics (eq. 1) of the simulated base
    states for the link orientations, and the link geometry of the simulated model (``links.shape``,
    box clearance). Equals :func:`geom_low_points` (MuJoCo's own geoms) to round-off (tests)."""
    from cobra_cli.robot.kinematics import Kinematics
    from cobra_cli.robot.rom import link_geom_offsets, link_half_sizes, link_low_points

    P, R = Kinematics(desc).fk_frames_batch(run.X_b)
    shape = settings.links.shape
    return link_low_points(P, R, link_half_sizes(desc, shape, settings.links.box_clearance_m), shape,
                           link_geom_offsets(desc))


def contact_validation_low_points(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings,
                                  epsilon: float, low: np.ndarray | None = None) -> ContactValidation:
    """(1), on the links' lowest surface points: eq. (7)'s threshold rule applied to
    :func:`rom_low_points` (``low``, if already computed) against the physics contacts."""
    from cobra_cli.robot.rom import contact_signal_low_points

    z = rom_low_points(run, desc, settings) if low is None else low
    return contact_agreement(contact_signal_low_points(z, epsilon), run.contacts)


def model_contacts(q: np.ndarray, desc: RobotDescription, model_settings) -> np.ndarray:
    """(T, N) bool: eq. (7) as the NMPC's model evaluates it in the plant (robot/body_model.py,
    ``BodyModel.hard_fun``: levelled link origins within ``contact_epsilon_m`` of the lowest) for joint
    samples q (T, n_joints). model_settings: BodyModelSettings (configs/nmpc.yaml ``model``)."""
    from cobra_cli.robot.body_model import BodyModel

    q = np.asarray(q, float)
    # the contacts do not depend on the joint rates: zero rates
    C = BodyModel(desc, model_settings).hard_map(len(q))(q.T, np.zeros_like(q.T))[3]
    return np.asarray(C).T > 0.5


def contact_validation_model(run: MujocoRun, desc: RobotDescription, model_settings,
                             joints: str = "commanded") -> ContactValidation:
    """(1), the headline: :func:`model_contacts` on the commanded joints (``joints="simulated"``: on
    MuJoCo's joints, a diagnostic) against the physics contacts."""
    q = run.q_cmd if joints == "commanded" else run.X_b[:, 6:]
    return contact_agreement(model_contacts(q, desc, model_settings), run.contacts)


def _horizon_joints(run: MujocoRun, k: int, n: int, source: str) -> np.ndarray:
    """Joint samples (n + 1, n_joints) from sample k: the simulated joints, or the commanded joint
    increments added to the simulated joints at k (so the shape at k is the simulated one)."""
    q_sim = run.X_b[:, 6:]
    if source == "simulated":
        return q_sim[k : k + n + 1]
    return q_sim[k] + (run.q_cmd[k : k + n + 1] - run.q_cmd[k])


def com_prediction(run: MujocoRun, model, horizon_s: float, period_s: float, source: str,
                   physics_contacts: bool = False) -> ComPrediction:
    """(2): predictions of ``horizon_s`` every ``period_s`` from the simulated states. With
    ``physics_contacts`` the motion model is given MuJoCo's contact links instead of its own eq. 7
    estimate (a diagnostic)."""
    dt = float(run.t[1] - run.t[0])
    n = int(round(horizon_s / dt))
    every = max(1, int(round(period_s / dt)))
    if n < 1 or len(run.t) <= n:
        raise InvalidInput(f"validation: horizon {horizon_s} s does not fit a run of {run.duration_s:.2f} s")
    starts = np.arange(0, len(run.t) - n, every)
    com_sim = run.com
    preds, err, trav = [], [], []
    for k in starts:
        Ck = run.contacts[k : k + n + 1] if physics_contacts else None
        kr = model.predict_from_joints(run.X_b[k], _horizon_joints(run, k, n, source), dt, contacts=Ck)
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


def open_loop(run: MujocoRun, model, source: str, sim_heading: np.ndarray, physics_contacts: bool = False) -> OpenLoop:
    """(3): one prediction over the whole run from the first simulated state (``physics_contacts``:
    as for :func:`com_prediction`)."""
    dt = float(run.t[1] - run.t[0])
    q = _horizon_joints(run, 0, len(run.t) - 1, source)
    kr = model.predict_from_joints(run.X_b[0], q, dt, contacts=run.contacts if physics_contacts else None)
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


def no_slip_on_simulated_motion(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings,
                                contacts: np.ndarray, points: str = "origin", horizon_s: float = 0.1,
                                corner_tolerance_m: float = 0.005) -> dict:
    """The ceiling of the no-slip assumption itself: eq. (9) (planar least squares,
    :func:`cobra_cli.robot.motion.planar_twist_about`) applied to the *simulated* link motion, so that
    the shapes, tilts and joint motion are exact and only the no-slip rows are modelled.

    Each step's planar increment of the head's yaw frame is solved from the motion of the no-slip
    points of the links in ``contacts`` (T, N) bool, in that frame; the increments are composed from
    the simulated pose every ``horizon_s`` (as :func:`com_prediction`) and once over the whole run.
    ``points``: "origin" (the link origins, eq. 9 as written) or "corners" (box links only: the box
    corners within ``corner_tolerance_m`` of each contact link's lowest corner, material points).
    Returns {median_relative_error, open_loop_relative_error}."""
    from cobra_cli.robot.kinematics import Kinematics
    from cobra_cli.robot.motion import MotionModel, planar_twist_about
    from cobra_cli.robot.rom import link_geom_offsets, link_half_sizes

    X = run.X_b
    T = X.shape[0]
    P, RL = Kinematics(desc).fk_frames_batch(X)
    c, s = np.cos(X[:, 5]), np.sin(X[:, 5])
    RzT = np.zeros((T, 3, 3))
    RzT[:, 0, 0], RzT[:, 0, 1], RzT[:, 1, 0], RzT[:, 1, 1], RzT[:, 2, 2] = c, s, -s, c, 1.0
    Q = RzT @ (P - P[:, :, :1])  # (T, 3, N) shapes in the head's yaw frame
    C = np.asarray(contacts, bool)
    if points == "corners":
        signs = np.array([[a, b, d] for a in (1, -1) for b in (1, -1) for d in (1, -1)], float)
        off = signs[None] * link_half_sizes(desc, "box", settings.links.box_clearance_m)[:, None, :]  # (N, 8, 3)
        off[:, :, 0] += link_geom_offsets(desc)[:, None]
        K = Q.transpose(0, 2, 1)[:, :, None, :] + np.einsum("tij,tnjk,nmk->tnmi", RzT, RL, off)  # (T, N, 8, 3)
        z = K[..., 2]
        w = (z <= z.min(-1, keepdims=True) + corner_tolerance_m) & C[:, :, None]
        A, w = K.reshape(T, -1, 3).transpose(0, 2, 1), w.reshape(T, -1).astype(float)
    else:
        A, w = Q, C.astype(float)
    v, wz, o = planar_twist_about(0.5 * (A[:-1] + A[1:]), A[1:] - A[:-1], w[:-1])
    cz, sz = np.cos(wz), np.sin(wz)
    tau = np.stack([o[:, 0] - (cz * o[:, 0] - sz * o[:, 1]) + v[:, 0], o[:, 1] - (sz * o[:, 0] + cz * o[:, 1]) + v[:, 1]], -1)
    m = run.mass / run.mass.sum()
    com = run.com

    def com_end(k0: int, k1: int) -> np.ndarray:
        pose = MotionModel.compose(np.array([X[k0, 0], X[k0, 1], X[k0, 5]]), wz[k0:k1], tau[k0:k1])[-1]
        cq = Q[k1] @ m
        cp, sp = np.cos(pose[2]), np.sin(pose[2])
        return pose[:2] + np.array([cp * cq[0] - sp * cq[1], sp * cq[0] + cp * cq[1]])

    dt = float(run.t[1] - run.t[0])
    n = max(1, int(round(horizon_s / dt)))
    ks = np.arange(0, T - n, n)
    err = np.array([np.linalg.norm(com_end(k, k + n) - com[k + n, :2]) for k in ks])
    trav = np.linalg.norm(com[ks + n, :2] - com[ks, :2], axis=1)
    ol = np.linalg.norm(com_end(0, T - 1) - com[-1, :2]) / max(np.linalg.norm(com[-1, :2] - com[0, :2]), 1e-9)
    return {"median_relative_error": float(np.median(err / np.maximum(trav, 1e-9))), "open_loop_relative_error": float(ol)}


def joint_tracking(run: MujocoRun, horizon_s: float = 0.1) -> dict:
    """How far the servos' joints (simulated) are from the commanded ones: RMS error (rad), per-joint
    ratio of the simulated to the commanded standard deviation (amplitude), and the RMS error of the
    joint increments over ``horizon_s`` relative to the commanded increments' RMS (what a prediction
    along the commanded joints gets wrong about the shape change)."""
    q, qc = run.X_b[:, 6:], run.q_cmd
    dt = float(run.t[1] - run.t[0])
    n = max(1, int(round(horizon_s / dt)))
    dq, dqc = q[n:] - q[:-n], qc[n:] - qc[:-n]
    return {
        "rms_error_rad": float(np.sqrt(np.mean((q - qc) ** 2))),
        "amplitude_ratio": q.std(axis=0) / np.maximum(qc.std(axis=0), 1e-12),
        "horizon_increment_error_relative": float(np.sqrt(np.mean((dq - dqc) ** 2)) /
                                                  max(float(np.sqrt(np.mean(dqc**2))), 1e-12)),
    }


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


def slip_statistics(run: MujocoRun, desc: RobotDescription, settings: MujocoSettings, world=None,
                    horizon_s: float = 0.1) -> dict:
    """Horizontal speed of the link geom material at each ground contact point (true slip) and of the
    origin of the touching link (what eq. 9 holds still), force weighted, against the CoM speed.

    ``slip_over_horizon_relative_median``: the force-weighted mean slip velocity of the contact points
    at each sample, integrated over windows of ``horizon_s``, divided by the CoM displacement in the
    window (median over windows). A no-slip model that knew the contacts and shapes exactly would
    still be off by about this fraction of the distance travelled."""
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
    vp_xy = np.zeros((len(gc.k), 2))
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
        vp_xy[j] = vp[:2]
        v_org[j] = np.hypot(v[0], v[1])
    f = np.maximum(gc.force, 0.0)
    dt = float(run.t[1] - run.t[0])
    v_com = np.linalg.norm(np.diff(run.com[:, :2], axis=0), axis=1) / dt
    T = len(run.t)
    fw = np.bincount(gc.k, weights=f, minlength=T)
    slip = np.column_stack([np.bincount(gc.k, weights=f * vp_xy[:, a], minlength=T) for a in (0, 1)])
    slip = slip / np.maximum(fw, 1e-12)[:, None]  # (T, 2) force-weighted mean slip velocity, m/s
    n = max(1, int(round(horizon_s / dt)))
    cs = np.vstack([[0.0, 0.0], np.cumsum(slip[:-1] * dt, axis=0)])  # integral up to each sample
    ks = np.arange(0, T - n, n)
    slip_d = np.linalg.norm(cs[ks + n] - cs[ks], axis=1)
    trav = np.linalg.norm(run.com[ks + n, :2] - run.com[ks, :2], axis=1)
    return {
        "slip_over_horizon_s": n * dt,
        "slip_over_horizon_relative_median": float(np.median(slip_d / np.maximum(trav, 1e-9))),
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
    *,
    model_settings,
    diagnostics: bool = True,
) -> ValidationReport:
    """The three evaluations (module docstring) of one simulated run. model_settings: the NMPC's model
    (BodyModelSettings, configs/nmpc.yaml ``model``)."""
    from cobra_cli.robot.motion import MotionModel
    from cobra_cli.robot.rom import rom_batch

    if rom_settings is None:
        raise ValueError("validate_run: needs the ROM settings (configs/rom.yaml), loaded by the caller")
    v: ValidationSettings = settings.validation
    rs = rom_settings
    model = MotionModel(desc, rs)
    sim_rom = rom_batch(run.P_links, run.mass, rs.epsilon_m, float(run.X_b[0, 5]), rs.heading_hold_ratio)
    contact_origin = contact_validation(run, rs.epsilon_m, float(run.X_b[0, 5]))
    contact_model = contact_validation_model(run, desc, model_settings)
    low = rom_low_points(run, desc, settings)
    if rs.contact_estimate == "low_point":
        contact = contact_validation_low_points(run, desc, settings, rs.low_point_epsilon_m, low)
        contact_eps = rs.low_point_epsilon_m
    else:
        contact, contact_eps = contact_origin, rs.epsilon_m
    pred = com_prediction(run, model, v.horizon_s, v.reset_period_s, v.joints_source)
    ol = open_loop(run, model, v.open_loop_joints, sim_rom.heading)
    diag: dict = {
        "contact_estimate": {"form": rs.contact_estimate, "epsilon_m": contact_eps,
                             "link_shape": settings.links.shape},
        "contact_agreement_eq7_origins_paper": contact_origin.agreement,  # eq. 7 as written, epsilon_m
    }
    if diagnostics:
        # the NMPC's model on MuJoCo's joints: how much of the headline's shortfall is the servos'
        diag["contact_agreement_model_simulated_joints"] = contact_validation_model(
            run, desc, model_settings, "simulated").agreement
        diag["contact_agreement_vs_epsilon"] = {
            f"{eps:g}": contact_validation(run, eps).agreement for eps in (0.001, 0.002, 0.005, 0.01, 0.015, 0.02)
        }
        diag["contact_agreement_low_points_vs_epsilon"] = {
            f"{eps:g}": contact_validation_low_points(run, desc, settings, eps, low).agreement
            for eps in (5e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 2e-3, 5e-3, 0.015)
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
        diag["slip"] = slip_statistics(run, desc, settings, horizon_s=v.horizon_s)
        diag["joint_tracking"] = joint_tracking(run, v.horizon_s)
        # Where the prediction falls short: the motion model given MuJoCo's contact links (its own
        # levelled shapes and joints otherwise), and eq. 9 on the simulated motion itself (exact
        # shapes and tilts: only the no-slip rows are modelled), the ceiling of a no-slip model.
        diag["com_prediction_physics_contacts"] = {
            src: {"median_relative_error": com_prediction(run, model, v.horizon_s, v.reset_period_s, src,
                                                          physics_contacts=True).summary()["median_relative_error"],
                  "open_loop_relative_error": open_loop(run, model, src, sim_rom.heading,
                                                        physics_contacts=True).summary()["relative_error"]}
            for src in ("commanded", "simulated")
        }
        C_eq7 = contact_origin.C_rom
        ceiling = {}
        for cname, Cx in (("physics", run.contacts), (f"eq7_origins_{rs.epsilon_m:g}", C_eq7)):
            for pts in ("origin", "corners") if settings.links.shape == "box" else ("origin",):
                ceiling[f"{cname}_contacts_{pts}"] = no_slip_on_simulated_motion(
                    run, desc, settings, Cx, pts, v.horizon_s, rs.box_corner_tolerance_m)
        diag["no_slip_on_simulated_motion"] = ceiling
        diag["com_prediction_longer_horizons"] = {
            f"{h:g}": com_prediction(run, model, h, v.reset_period_s, v.joints_source).summary()[
                "median_relative_error"]
            for h in (0.5, 2.0) if len(run.t) > int(round(h / float(run.t[1] - run.t[0]))) + 1
        }
        Cp = run.contacts
        # The ROM's low points against MuJoCo's own geoms (a check of the geometry), the physics
        # contacts' low-point heights (the contact's penetration scale, what epsilon must absorb), and
        # a purely geometric contact (geom lowest point below a height above z = 0): the ceiling of
        # any kinematic estimate against the force-based physics contact with hysteresis.
        diag["rom_low_point_vs_mujoco_geom_max_m"] = float(np.max(np.abs(low - geom_low_points(run, desc, settings))))
        if Cp.any():
            diag["physics_contact_low_point_height_m"] = {
                q: float(np.percentile(low[Cp], p)) for q, p in (("p5", 5), ("median", 50), ("p95", 95))}
            diag["no_contact_low_point_height_m"] = {
                q: float(np.percentile(low[~Cp], p)) for q, p in (("p5", 5), ("p10", 10), ("median", 50))}
        diag["contact_agreement_geometric"] = {
            f"{h:g}": float(np.mean(np.equal(low < h, Cp))) for h in (0.0, 5e-5, 1e-4, 5e-4, 1e-3)
        }
        C = contact_origin.C_rom
        zrel = run.P_links[:, 2, :] - run.P_links[:, 2, :].min(axis=1, keepdims=True)
        if (~C & Cp).any() and (C & ~Cp).any():
            diag["eq7_origins_missed_contacts"] = {
                "origin_above_lowest_origin_median_m": float(np.median(zrel[~C & Cp])),
                "geom_low_point_median_m": float(np.median(low[~C & Cp])),
            }
            diag["eq7_origins_false_contacts"] = {
                "origin_above_lowest_origin_median_m": float(np.median(zrel[C & ~Cp])),
                "geom_low_point_median_m": float(np.median(low[C & ~Cp])),
            }
        raw = hysteresis(run.grf, settings.ground_contact.force_on_n, settings.ground_contact.force_off_n, 1)
        diag["contact_agreement_without_debounce"] = float(np.mean(np.equal(contact.C_rom, raw)))
    return ValidationReport(run=run, sim_heading=sim_rom.heading, contact=contact, prediction=pred,
                            open_loop=ol, contact_model=contact_model, contact_origin=contact_origin,
                            diagnostics=diag)


#: the --config sections validate-rom reads (nmpc: the reduced-order model's settings, its ``model``)
VALIDATION_SECTIONS = ("mujoco", "rom", "cpg", "sim", "nmpc")


def gait_trajectory(desc: RobotDescription, gait: str, duration: float, cpg_settings, gaits):
    """JointTrajectory of a gait preset (of ``gaits``) run open loop from the straight body at rest (the
    same reference the ``simulate`` command uses)."""
    from cobra_cli.sim.engines import joints_for_gait

    return joints_for_gait(desc, gait, duration, cpg_settings, gaits)


def run_validation(desc: RobotDescription, gait: str, duration: float, settings: MujocoSettings,
                   progress: bool = False, *, rom_settings, cpg_settings, sim_settings,
                   model_settings, gaits) -> ValidationReport:
    """Simulate ``gait`` for ``duration`` s in MuJoCo from the straight body at the origin and
    validate the ROM on that run (rom, cpg, sim settings: their settings objects, loaded by the caller;
    model_settings: the NMPC's model, :func:`validate_run`; gaits: the presets, robot/gaits.py load_gaits)."""
    from cobra_cli.errors import check_duration
    from cobra_cli.sim.mujoco_engine import simulate_run

    check_duration(duration, sim_settings.max_duration_s)
    joints = gait_trajectory(desc, gait, duration, cpg_settings, gaits)
    run = simulate_run(desc, joints, (0.0, 0.0, 0.0), settings=settings, progress=progress)
    return validate_run(run, desc, settings, rom_settings, model_settings=model_settings)


def write_validation(report: ValidationReport, out_dir) -> list:
    """Write DIR/validation.json (atomic, via cobra_cli.io); the figures: viz/validation_fig.py
    ``validation_figures``. Returns the paths."""
    from pathlib import Path

    from cobra_cli.io import write_json

    return [write_json(Path(out_dir) / "validation.json", report.to_json())]
