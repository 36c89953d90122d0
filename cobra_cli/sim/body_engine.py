"""Engine ``model``: the NMPC's own motion model (robot/body_model.py) in its exact form, at the
configured ground rule (configs/nmpc.yaml ``model.ground_rule``: the lowness-weighted least-squares plane
with the eq. 7 threshold, or robot/motion.py's lower-hull model), integrated along a joint reference.

This is the model ``cobra plan`` steers by default (``--plant model``): a plan replayed here reproduces
the plan's own trajectory and metrics, so ``cobra simulate PLAN.json`` (default ``--engine model``)
checks that the recorded CPG schedule regenerates what was planned. ``--engine mujoco`` is the physics;
an open-loop replay of a feedback plan drifts there.

Step k (as control.plant.model_chunk): the twist of step k (``plane``: at (q_k, qd_k); ``hull``: of the
exact increment from q_k to q_{k+1}) moves the CoM by dt R(psi + dt wz / 2) v; the box after it is that
of q_{k+1}. Obstacles are not simulated: with a world, ``collisions`` counts the links inside an obstacle."""

from __future__ import annotations

import time

import numpy as np

from cobra_cli.robot.body_model import BodyModel, integrate_planar
from cobra_cli.robot.cpg import JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.sim.result import SimResult


def _links(model: BodyModel, q: np.ndarray, com: np.ndarray, psi: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(T, 3, N) world link positions: the levelled shape (eqs. 1-3) about the CoM, yawed by psi."""
    L = model.level_shapes(q)
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    x = com[:, 0:1] + c * L[:, 0] - s * L[:, 1]
    y = com[:, 1:2] + s * L[:, 0] + c * L[:, 1]
    return np.stack([x, y, height[:, None] + L[:, 2]], axis=1)


def simulate_body(
    desc: RobotDescription,
    joints: JointTrajectory,
    start_pose,
    world=None,
    settings=None,
    source: str = "",
    **kw,
) -> SimResult:
    """Integrate the body model along ``joints`` (q, qd at the CPG rate) from ``start_pose`` (CoM x, y,
    heading of the CoM frame). ``settings``: the NMPC's settings (control/nmpc.py NMPCSettings: its
    ``model`` section and codegen flags), loaded by the caller."""
    from cobra_cli.sim.kinematic import link_collisions

    if settings is None:
        raise ValueError("engine model: needs the NMPC's settings (its model section)")
    model = BodyModel.from_settings(desc, settings)
    q, qd = np.asarray(joints.q, float), np.asarray(joints.qd, float)
    T = q.shape[0]
    dt = float(joints.t[1] - joints.t[0]) if T > 1 else 0.0
    wall0 = time.perf_counter()
    tw, th, half, C, z, bc = model.hard_map(T)(q.T, qd.T)
    tw, half, C, bc = (np.asarray(a).T for a in (tw, half, C, bc))
    th, z = np.asarray(th).ravel(), np.asarray(z).ravel()
    t0 = float(joints.t[0])
    psi0 = float(start_pose[2]) - th[0]  # the CoM frame's heading is the level heading + theta_p
    t_k, com_k, psi_k = integrate_planar(tw[: T - 1], start_pose[:2], psi0, t0, dt)
    t = np.concatenate([[t0], t_k])
    com = np.vstack([np.asarray(start_pose[:2], float), com_k])
    psi = np.concatenate([[psi0], psi_k])
    links = _links(model, q, com, psi, z)
    wall = time.perf_counter() - wall0
    duration = float(t[-1] - t[0])
    return SimResult(
        engine="model",
        t=t,
        com=np.column_stack([com, z]),
        heading=psi + th,
        box_half_extents=half - desc.radius,
        contacts=C > 0.5,
        realtime_factor=duration / max(wall, 1e-9),
        links=links,
        box_center=np.column_stack([bc, np.zeros(T)]),
        joints_q=q,
        collisions=link_collisions(world, links, desc.radius) if world is not None else None,
        source=source,
        start_pose=(float(start_pose[0]), float(start_pose[1]), float(start_pose[2])),
        metrics={"wall_time_s": wall},
    )
