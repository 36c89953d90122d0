"""High-fidelity engine: replay a joint trajectory through MuJoCo's position servos.

The model is generated from the robot description (:mod:`cobra_cli.sim.mjcf`). The robot starts
straight (or in the trajectory's first shape) at ``start_pose`` (CoM x, y and heading) resting on the
ground, holds that shape for ``control.settle_s`` and then follows the joint references, sampled at
the control rate (200 Hz, a whole number of physics steps, zero-order hold). Every log sample records
the full MuJoCo state, X_b (head origin, XYZ Euler of the head, joints), the link origins, the
per-link vertical ground force (normal forces of the link-ground contacts; the ground normal is +z),
the physics contact per link (force threshold with hysteresis) and the robot-obstacle contact count.

:func:`simulate_run` returns that raw record (:class:`MujocoRun`); :func:`simulate_mujoco` adds the
reduced-order model quantities (CoM, heading, box, contact estimate, eqs. 2-7) and returns the
project's :class:`~cobra_cli.sim.result.SimResult`. :func:`render_video` replays a run offscreen.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cobra_cli.errors import InvalidInput, PlanningFailed
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import straight_base_state
from cobra_cli.sim.mjcf import (
    MujocoSettings,
    build_model,
    control_steps,
    model_index,
    quat_to_matrix,
    rest_on_ground,
    set_base_state,
)


@dataclass(frozen=True, eq=False)
class GroundContacts:
    """Every link-ground contact point of a run (M records): sample index k (M,), link (M,) 0-based,
    world position pos (M, 3), normal force (M,) N."""

    k: np.ndarray
    link: np.ndarray
    pos: np.ndarray
    force: np.ndarray

    @classmethod
    def empty(cls) -> GroundContacts:
        return cls(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3)), np.zeros(0))


@dataclass(frozen=True, eq=False)
class MujocoRun:
    """Raw log of one MuJoCo run, T samples at ``log_rate_hz`` (t[0] = 0 is the trajectory start).

    t (T,) s; qpos (T, nq), qvel (T, nv): the full MuJoCo state; X_b (T, 6 + n_joints): base state
    (head origin, XYZ Euler of the head, joint angles); P_links (T, 3, N): link origins, m;
    q_cmd (T, n_joints): servo references in force; grf (T, N): vertical ground force per link, N;
    contacts (T, N) bool: physics ground contact per link (hysteresis on grf); collisions (T,) int:
    robot-obstacle contacts; ground_contacts: every link-ground contact point; wall_time_s: time spent stepping; realtime_factor = duration / wall time.
    """

    t: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    X_b: np.ndarray
    P_links: np.ndarray
    q_cmd: np.ndarray
    grf: np.ndarray
    contacts: np.ndarray
    collisions: np.ndarray
    ground_contacts: GroundContacts
    mass: np.ndarray
    timestep_s: float
    wall_time_s: float
    realtime_factor: float
    extra: dict = field(default_factory=dict)

    @property
    def com(self) -> np.ndarray:
        """(T, 3) CoM of the link point masses (paper eq. 2)."""
        return np.einsum("tkn,n->tk", self.P_links, self.mass) / self.mass.sum()

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def initial_base_state(desc: RobotDescription, start_pose, q0: np.ndarray | None = None) -> np.ndarray:
    """X_b (6 + n_joints,) of the body resting on the ground in shape ``q0`` (default straight) with its
    CoM at start_pose[:2] and its CoM-frame heading start_pose[2]. A bent shape is rested on its
    supporting links by the motion model's ground rule (cobra_cli.robot.motion), as the kinematic
    engine does, with its lowest link origin at the link radius (simulate_run then lifts it so that the
    lowest point of the link geoms, box corner or capsule end, is at z = 0)."""
    x, y, yaw = (float(v) for v in start_pose)
    if q0 is None or not np.any(np.asarray(q0) != 0.0):
        X = straight_base_state(desc, (x, y), yaw, z=desc.radius)
        if q0 is not None:
            X[6:] = q0
        return X
    from cobra_cli.robot.motion import MotionModel

    mm = MotionModel(desc)
    q0 = np.asarray(q0, dtype=float)
    L = mm.level(q0[None, :])
    pose = mm.pose_from_com(q0, (x, y), yaw)
    _, X = mm.place(pose[None, :], L)
    return X[0]


def _contact_normal_forces(adr, dim, efc, elliptic: bool) -> np.ndarray:
    """Normal force of each contact from the constraint forces ``efc``: the first row of an elliptic
    contact, the sum of the pyramid edge forces of a pyramidal one (as mj_contactForce decodes them);
    0 for a contact without constraint rows (adr < 0)."""
    active = adr >= 0
    a = np.where(active, adr, 0)
    if elliptic:
        fn = efc[a]
    else:
        rows = np.maximum(1, 2 * (dim - 1))
        cs = np.concatenate([[0.0], np.cumsum(efc)])
        fn = cs[np.minimum(a + rows, len(cs) - 1)] - cs[a]
    return np.where(active, fn, 0.0)


def base_states(qpos: np.ndarray, index) -> np.ndarray:
    """X_b (T, 6 + n_joints) from MuJoCo qpos (T, nq): head origin, XYZ Euler of the head, joints."""
    from cobra_cli.sim.mjcf import euler_xyz_from_matrix

    X = np.empty((qpos.shape[0], 6 + len(index.qpos)))
    X[:, 0:3] = qpos[:, 0:3]
    X[:, 3:6] = euler_xyz_from_matrix(quat_to_matrix(qpos[:, 3:7]))
    X[:, 5] = np.unwrap(X[:, 5])
    X[:, 6:] = qpos[:, index.qpos]
    return X


def hysteresis(force: np.ndarray, on: float, off: float, min_off: int = 1) -> np.ndarray:
    """(T, N) bool contact from (T, N) force: a link switches on when its force exceeds ``on`` and off
    once it has stayed below ``off`` for ``min_off`` consecutive samples (debounce: the stiff contact
    chatters, dropping to zero force for a millisecond or two inside a contact phase).

    Vectorised: the state at k is the kind of the last event up to k (on: force > on; off: the
    ``min_off`` samples ending at k all below ``off``)."""
    f = np.asarray(force, dtype=float)
    T = f.shape[0]
    m = max(1, int(min_off))
    below = np.concatenate([np.zeros((1, f.shape[1])), np.cumsum(f < off, axis=0)])
    k = np.arange(T)
    run = below[k + 1] - below[np.maximum(k + 1 - m, 0)]
    off_evt = (run >= m) & (k >= m - 1)[:, None]
    on_evt = f > on
    idx = np.where(on_evt | off_evt, k[:, None], -1)
    last = np.maximum.accumulate(idx, axis=0)
    return (last >= 0) & np.take_along_axis(on_evt, np.maximum(last, 0), axis=0)


class MujocoStepper:
    """The generated model of the robot (with the map's walls) and its state, advanced one control tick
    (a whole number of physics steps, servo references held) at a time. :func:`simulate_run` replays a
    whole trajectory with it; the NMPC's MuJoCo plant (cobra_cli.control.mujoco_plant) steps it in
    closed loop. geom_link (ngeom,): link index of each geom (-1: not a link); is_obstacle (ngeom,)."""

    def __init__(self, desc: RobotDescription, settings: MujocoSettings, world=None):
        import mujoco

        self.desc = desc
        self.s = settings
        self.n_ctrl, self.n_log = control_steps(self.s)
        self.dt = self.n_ctrl * self.s.physics.timestep_s  # control period, s
        self.model = build_model(desc, self.s, world)
        self.data = mujoco.MjData(self.model)
        self.idx = model_index(self.model, desc)
        self.geom_link = -np.ones(self.model.ngeom, dtype=int)
        self.geom_link[self.idx.geom] = np.arange(desc.n_links)
        self.is_obstacle = np.zeros(self.model.ngeom, dtype=bool)
        self.is_obstacle[self.idx.obstacles] = True

    def place(self, start_pose, q0: np.ndarray) -> None:
        """Rest the body in shape q0 (n_joints,) with its CoM at start_pose[:2] and heading start_pose[2]
        on the ground, servo references q0, and let it settle for ``control.settle_s``; time 0 then."""
        import mujoco

        model, data = self.model, self.data
        set_base_state(model, data, self.desc, initial_base_state(self.desc, start_pose, q0), self.idx)
        rest_on_ground(model, data, self.idx)  # the ground rule places link origins; the geoms' shape decides
        data.ctrl[:] = q0
        mujoco.mj_forward(model, data)
        n_settle = int(round(self.s.control.settle_s / self.s.physics.timestep_s))
        if n_settle:
            mujoco.mj_step(model, data, nstep=n_settle)
        data.time = 0.0

    def step(self, q_ref: np.ndarray) -> None:
        """One control period with the servo references q_ref (n_joints,), clipped to the joint limits."""
        import mujoco

        self.data.ctrl[:] = np.clip(q_ref, self.desc.q_min, self.desc.q_max)
        mujoco.mj_step(self.model, self.data, nstep=self.n_ctrl)
        if not np.isfinite(self.data.qpos).all():
            raise PlanningFailed(f"MuJoCo: simulation diverged at t = {self.data.time:.3f} s")

    def links(self) -> np.ndarray:
        """(3, N) link origins now (world frame, m)."""
        return self.data.xpos[self.idx.body].T.copy()

    def obstacle_contacts(self) -> int:
        """Number of robot-obstacle contacts (penetrating or touching) in the current state."""
        n = self.data.ncon
        if n == 0:
            return 0
        con = self.data.contact
        g = np.asarray(con.geom)[:n]
        dist = np.asarray(con.dist)[:n]
        link0, link1 = self.geom_link[g[:, 0]] >= 0, self.geom_link[g[:, 1]] >= 0
        hit = (link0 & self.is_obstacle[g[:, 1]]) | (link1 & self.is_obstacle[g[:, 0]])
        return int(np.count_nonzero(hit & (dist <= 0.0)))


def simulate_run(
    desc: RobotDescription,
    joints: JointTrajectory,
    start_pose=(0.0, 0.0, 0.0),
    world=None,
    *,
    settings: MujocoSettings,
    progress: bool = False,
) -> MujocoRun:
    """Run ``joints`` (any rate; resampled onto the control ticks) through the servos of the generated
    model with ``settings`` (MujocoSettings). ``start_pose`` = (CoM x, CoM y, heading) of the initial body."""
    import mujoco

    s = settings
    n_ctrl, n_log = control_steps(s)
    if joints.q.ndim != 2 or joints.q.shape[1] != desc.n_joints:
        raise InvalidInput(
            f"joint trajectory: expected {desc.n_joints} joints for {desc.name}, got shape {joints.q.shape}"
        )
    if len(joints.t) < 2:
        raise InvalidInput("joint trajectory: need at least two samples")
    sim = MujocoStepper(desc, s, world)
    model, data, idx = sim.model, sim.data, sim.idx
    geom_link, is_obstacle = sim.geom_link, sim.is_obstacle
    elliptic = s.physics.cone == "elliptic"

    # Servo references on the control ticks (zero-order hold between ticks).
    dt_ctrl = n_ctrl * s.physics.timestep_s
    t_traj = np.asarray(joints.t, dtype=float) - float(joints.t[0])
    n_ticks = int(np.floor(t_traj[-1] / dt_ctrl + 1e-9))
    t_ctrl = np.arange(n_ticks + 1) * dt_ctrl
    q_ref = np.column_stack([np.interp(t_ctrl, t_traj, joints.q[:, j]) for j in range(desc.n_joints)])
    q_ref = np.clip(q_ref, desc.q_min, desc.q_max)

    sim.place(start_pose, q_ref[0])

    if n_ticks % n_log:
        n_ticks -= n_ticks % n_log
    n_samples = n_ticks // n_log + 1
    N = desc.n_links
    qpos = np.empty((n_samples, model.nq))
    qvel = np.empty((n_samples, model.nv))
    xpos = np.empty((n_samples, model.nbody, 3))
    t_log = np.empty(n_samples)
    raw: list[tuple] = []  # raw contact records (k, geom, efc_address, dim, dist, efc_force, pos) per sample

    def log_forward(k: int) -> None:
        """Record sample k's forward quantities (link positions, contacts, constraint forces), which
        ``data`` holds for the state logged at k (a step computes them before it integrates)."""
        xpos[k] = data.xpos
        if data.ncon:
            con = data.contact
            raw.append((k, con.geom.copy(), con.efc_address.copy(), con.dim.copy(), con.dist.copy(),
                        data.efc_force.copy(), con.pos.copy()))

    bar = None
    if progress:
        from cobra_cli.io import stderr_progress

        bar = stderr_progress()
        bar.start()
        task = bar.add_task("mujoco", total=n_ticks)
    step = mujoco.mj_step
    ctrl = data.ctrl
    try:
        t0 = time.perf_counter()
        for tick in range(n_ticks):
            ctrl[:] = q_ref[tick]
            if tick % n_log == 0:
                # One step computes the forward quantities (positions, contacts, constraint forces) of
                # the current state under the references in force: log the state and them.
                k = tick // n_log
                qpos[k], qvel[k], t_log[k] = data.qpos, data.qvel, data.time
                step(model, data)
                log_forward(k)
                if n_ctrl > 1:
                    step(model, data, nstep=n_ctrl - 1)
            else:
                step(model, data, nstep=n_ctrl)
            if tick % 50 == 0:
                if bar is not None:
                    bar.update(task, completed=tick)
                if not np.isfinite(data.qpos).all():
                    raise PlanningFailed(f"MuJoCo: simulation diverged at t = {data.time:.3f} s")
        data.ctrl[:] = q_ref[n_ticks]
        mujoco.mj_forward(model, data)
        k = n_samples - 1
        qpos[k], qvel[k], t_log[k] = data.qpos, data.qvel, data.time
        log_forward(k)
        if not np.isfinite(qpos).all():
            raise PlanningFailed("MuJoCo: simulation diverged")

        # Post-processing (vectorised over the run; counted in the wall time).
        X_b = base_states(qpos, idx)
        P = xpos[:, idx.body, :].transpose(0, 2, 1)
        q_cmd = q_ref[::n_log][:n_samples]
        grf = np.zeros((n_samples, N))
        collisions = np.zeros(n_samples, dtype=int)
        ground_contacts = GroundContacts.empty()
        if raw:
            ks = np.repeat(np.array([r[0] for r in raw]), [len(r[1]) for r in raw])
            geoms = np.concatenate([r[1] for r in raw])
            dist = np.concatenate([r[4] for r in raw])
            # efc addresses into the concatenated efc_force arrays: add each sample's offset
            offsets = np.cumsum([0] + [len(r[5]) for r in raw[:-1]])
            adr0 = np.concatenate([r[2] for r in raw])
            adr = np.where(adr0 >= 0, adr0 + np.repeat(offsets, [len(r[2]) for r in raw]), -1)
            fn = _contact_normal_forces(adr, np.concatenate([r[3] for r in raw]),
                                        np.concatenate([r[5] for r in raw]), elliptic)
            l0, l1 = geom_link[geoms[:, 0]], geom_link[geoms[:, 1]]
            g0, g1 = geoms[:, 0] == idx.ground, geoms[:, 1] == idx.ground
            link = np.where(g0, l1, np.where(g1, l0, -1))
            ground = link >= 0
            np.add.at(grf, (ks[ground], link[ground]), fn[ground])
            pos = np.concatenate([r[6] for r in raw])
            ground &= dist <= 0.0
            ground_contacts = GroundContacts(k=ks[ground], link=link[ground], pos=pos[ground], force=fn[ground])
            obst = ((l0 >= 0) & is_obstacle[geoms[:, 1]]) | ((l1 >= 0) & is_obstacle[geoms[:, 0]])
            obst &= dist <= 0.0
            collisions = np.bincount(ks[obst], minlength=n_samples).astype(int)
        gcs = s.ground_contact
        min_off = max(1, int(round(gcs.min_off_s * s.control.log_rate_hz)))
        contacts = hysteresis(grf, gcs.force_on_n, gcs.force_off_n, min_off)
        wall = time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.stop()
    duration = float(t_log[-1])
    return MujocoRun(
        t=t_log,
        qpos=qpos,
        qvel=qvel,
        X_b=X_b,
        P_links=P,
        q_cmd=q_cmd,
        grf=grf,
        contacts=contacts,
        collisions=collisions,
        ground_contacts=ground_contacts,
        mass=np.asarray(desc.mass, dtype=float),
        timestep_s=s.physics.timestep_s,
        wall_time_s=wall,
        realtime_factor=duration / wall if wall > 0 else float("inf"),
        extra={"n_obstacle_geoms": int(len(idx.obstacles)), "settle_s": s.control.settle_s},
    )


def result_from_run(run: MujocoRun, desc: RobotDescription, start_pose, rom_settings, source: str = ""):
    """The project's SimResult of a MuJoCo run: the ROM (eqs. 2-7, ``rom_settings``: ROMSettings) on the
    simulated link origins (CoM, heading, box, contact estimate), plus the physics contacts, ground forces
    and collisions."""
    from cobra_cli.robot.rom import rom_batch
    from cobra_cli.sim.result import SimResult

    rs = rom_settings
    rom = rom_batch(run.P_links, run.mass, rs.epsilon_m, float(start_pose[2]), rs.heading_hold_ratio)
    agree = float(np.mean(run.contacts == rom.C))
    n_coll = int(np.count_nonzero(run.collisions))
    return SimResult(
        engine="mujoco",
        t=run.t,
        com=rom.P_com,
        heading=rom.heading,
        box_half_extents=rom.Delta,
        contacts=rom.C,
        realtime_factor=run.realtime_factor,
        links=run.P_links,
        box_center=rom.box_center,
        joints_q=run.X_b[:, 6:],
        physics_contacts=run.contacts,
        grf=run.grf,
        collisions=run.collisions,
        metrics={
            "timestep_s": run.timestep_s,
            "wall_time_s": run.wall_time_s,
            "rom_physics_contact_agreement": agree,
            "physics_contact_links_mean": float(run.contacts.sum(axis=1).mean()),
            "collision_samples": n_coll,
            "collision_contacts_max": int(run.collisions.max()) if len(run.collisions) else 0,
            "joint_tracking_rms_rad": float(np.sqrt(np.mean((run.X_b[:, 6:] - run.q_cmd) ** 2))),
        },
        source=source,
        start_pose=tuple(float(v) for v in start_pose),
    )


def simulate_mujoco(
    desc: RobotDescription,
    joints: JointTrajectory,
    start_pose=(0.0, 0.0, 0.0),
    world=None,
    settings=None,
    progress: bool = False,
    video: str | None = None,
    source: str = "",
    rom_settings=None,
    **_ignored,
):
    """Engine entry point (cobra_cli.sim.engines): run ``joints`` in MuJoCo from ``start_pose``
    (CoM x, y, heading) and return a SimResult. ``settings``: MujocoSettings; ``rom_settings``: the ROM of
    the result (ROMSettings), both built by the caller. ``video``: optional .gif/.mp4 path (see render_video;
    when no renderer is available the one-line reason is stored in metrics['video'])."""
    if not isinstance(settings, MujocoSettings) or rom_settings is None:
        raise ValueError("simulate_mujoco: needs its MujocoSettings and ROMSettings (built by the caller)")
    s = settings
    run = simulate_run(desc, joints, start_pose, world=world, settings=s, progress=progress)
    res = result_from_run(run, desc, start_pose, rom_settings=rom_settings, source=source)
    if video:
        msg = render_video(desc, run, video, world=world, settings=s)
        res.metrics["video"] = msg or str(video)
    return res


def video_unavailable_reason(path: str | os.PathLike[str]) -> str | None:
    """One line saying what is missing for offscreen video to ``path``, or None if it can be made."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        return f"video: {path}: use a .gif or .mp4 file name"
    gl = os.environ.get("MUJOCO_GL", "").lower()
    if gl not in ("egl", "osmesa"):
        return "video: no offscreen OpenGL backend selected: set MUJOCO_GL=egl (or osmesa) to render video"
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            return "video: .mp4 needs the imageio-ffmpeg package (not installed); use a .gif file name"
    return None


def render_video(desc: RobotDescription, run: MujocoRun, path, world=None, *, settings: MujocoSettings,
                 camera_distance: float = 2.6) -> str | None:
    """Render ``run`` offscreen (MUJOCO_GL=egl or osmesa) to a .gif or .mp4, atomically, following the
    CoM with a tracking camera. Returns None on success or the one-line reason it could not."""
    reason = video_unavailable_reason(path)
    if reason:
        return reason
    import imageio.v2 as imageio
    import mujoco

    from cobra_cli.io import atomic_path

    s = settings
    model = build_model(desc, s, world)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, s.video.height, s.video.width)
    except Exception as exc:  # no GL context: report in one line
        return f"video: offscreen renderer unavailable ({type(exc).__name__}: {str(exc).splitlines()[0]})"
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = camera_distance, -35.0, 120.0
    dt = float(run.t[1] - run.t[0])
    every = max(1, int(round(1.0 / (s.video.fps * dt))))
    com = run.com
    try:
        with atomic_path(path) as tmp:
            fmt = {"format": "GIF", "duration": 1.0 / s.video.fps} if Path(path).suffix.lower() == ".gif" else {
                "format": "FFMPEG", "fps": s.video.fps}
            with imageio.get_writer(tmp, **fmt) as w:
                for k in range(0, len(run.t), every):
                    data.qpos[:] = run.qpos[k]
                    mujoco.mj_kinematics(model, data)
                    cam.lookat[:] = com[k]
                    renderer.update_scene(data, camera=cam)
                    w.append_data(renderer.render())
    finally:
        renderer.close()
    return None
