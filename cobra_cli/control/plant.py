"""The plant a closed loop steers, and the registry of plants (``cobra plan --plant``).

A plant starts at a pose (its constructor), is advanced by a chunk of CPG inputs (one row per CPG step)
and is observed the way the NMPC needs it: the CoM (2,), the box heading, the box half extents without
the link radius, the box centre in CoM-frame coordinates, the CoM height, the joints, the CPG state and
the time. Two plants, named as the engines of ``cobra simulate`` (sim/engines.py), so that a plan made on
a plant replays on the engine of the same name:

* ``model`` -- the NMPC's body model in its exact form (eq. 9 with the exact eq. 7 threshold, not the
  optimiser's smoothed weights) at the CPG rate (:class:`ModelPlant`);
* ``mujoco`` -- the MuJoCo simulation of the robot among the map's walls (control/mujoco_plant.py).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cobra_cli.robot.body_model import BodyModel, integrate_planar
from cobra_cli.robot.cpg import CPG, CPGSettings
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import box_corners
from cobra_cli.sim.engines import check_name

#: (t (n,), com (n, 3), heading (n,), Delta (n, 3), box centre (n, 3), q (n, n_joints)) after each step
Samples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class Plant(Protocol):
    """What the closed loops read from and do to a plant. ``x`` (the CPG state) is written by the loop
    when a new schedule starts from another state (:func:`cobra_cli.control.command.send_within_limits`);
    ``com`` and ``t`` when the run stops at the goal inside a chunk (:func:`stop_at_goal`)."""

    desc: RobotDescription
    cpg: CPG
    dt: float
    t: float
    x: np.ndarray
    q: np.ndarray
    com: np.ndarray
    heading: float
    Delta: np.ndarray
    bc: np.ndarray
    height: float

    def advance(self, U: np.ndarray) -> Samples:
        """Apply the CPG inputs U (n, 3n-1), one row per CPG step; the samples after each step."""
        ...

    def level_psi(self, u: np.ndarray) -> float:
        """Heading of the optimiser's level frame consistent with the observed box heading (input u in force)."""
        ...

    def metrics(self) -> dict:
        """Plant-specific plan.json metrics (none for the model)."""
        ...


def observed_corners(pl: Plant) -> np.ndarray:
    """(4, 2) corners of the observed box (eq. 6 about its centre, plus the link radius)."""
    half = np.asarray(pl.Delta[:2]) + pl.desc.radius
    return box_corners(pl.com, pl.heading, half, np.asarray(pl.bc[:2]))


def stop_at_goal(pl: Plant, samples: Samples, goal: np.ndarray, tol: float) -> int:
    """How many of the chunk's samples to keep: up to the first inside the goal disc (the plant's CoM and
    time are set to that sample's), else all."""
    t, com = samples[0], samples[1]
    hit = np.nonzero(np.linalg.norm(com[:, :2] - np.asarray(goal)[None, :], axis=1) <= tol)[0]
    if not hit.size:
        return len(t)
    keep = int(hit[0]) + 1
    pl.com, pl.t = com[keep - 1, :2].copy(), float(t[keep - 1])
    return keep


def model_chunk(model: BodyModel, cpg: CPG, x: np.ndarray, q: np.ndarray, com: np.ndarray, psi: float,
                t: float, U: np.ndarray) -> dict:
    """The optimiser's motion model with the exact eq. (7) threshold over the inputs U (T, 3n-1), one row
    per CPG step, from CPG state x (3n,), joints q (n,), CoM com (2,), level heading psi and time t.

    Step k: the twist at the joint state before the step, (q_k, qd_k) = eq. (8) of (x_k, u_k), moves the
    CoM by dt R(psi + dt wz / 2) v (eq. 9, midpoint heading); the box after it is that of q_{k+1}. The
    body model is evaluated for the whole chunk in one mapped call (the shape quantities depend on the
    joints only); only the CoM and heading integration runs step by step.

    Returns, after each step: t (T,), com (T, 2), psi (T,), heading (T,) (box heading = psi + theta_p),
    Delta (T, 3) (half extents without the link radius), bc (T, 2) (box centre, CoM frame), z (T,) (CoM
    height), q (T, n); and x (3n,), the CPG state after the last step."""
    U = np.atleast_2d(np.asarray(U, float))
    T = U.shape[0]
    X, Q, Qd = cpg.rollout(x, U)  # eq. (8) at every step (q' of step k: state k, input k)
    Qd = Qd[:-1]
    Q[0] = q
    tw, th, half, _, z, bc = model.hard_map(T + 1)(Q.T, np.vstack([Qd, Qd[-1:]]).T)
    tw, half, bc = np.asarray(tw).T, np.asarray(half).T, np.asarray(bc).T
    th, z = np.asarray(th).ravel(), np.asarray(z).ravel()
    out_t, out_com, out_psi = integrate_planar(tw[:T], com, psi, t, cpg.dt)
    return {"t": out_t, "com": out_com, "psi": out_psi, "heading": out_psi + th[1:],
            "Delta": half[1:] - model.desc.radius, "bc": bc[1:], "z": z[1:], "q": Q[1:].copy(), "x": X[-1].copy()}


class ModelPlant:
    """The NMPC's own body model (:mod:`cobra_cli.robot.body_model`) as the plant: eq. (9) with the exact
    eq. (7) threshold, stepped at the CPG rate (:func:`model_chunk`); what the ``model`` engine
    (sim/body_engine.py) integrates, so a plan replays there as planned. State: com (2,), psi (the level
    frame's heading), CPG state x (3n,)."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start):
        self.desc, self.model = desc, model
        self.cpg = CPG(desc.n_joints, cpg_settings)
        self.dt = self.cpg.dt
        self.x = self.cpg.initial_state()
        self.com = np.asarray(start[:2], float).copy()
        self.psi = float(start[2])  # straight body: the principal axis is the head's axis
        self.t = 0.0
        self.q = np.zeros(desc.n_joints)
        _, th, half, _, z, self.bc = model.evaluate(self.q, self.q)
        self.heading, self.height = self.psi + th, z
        self.Delta = half - desc.radius

    def advance(self, U: np.ndarray) -> Samples:
        r = model_chunk(self.model, self.cpg, self.x, self.q, self.com, self.psi, self.t, U)
        self.x, self.q, self.t = r["x"], r["q"][-1].copy(), float(r["t"][-1])
        self.com, self.psi = r["com"][-1].copy(), float(r["psi"][-1])
        self.bc, self.height = r["bc"][-1].copy(), float(r["z"][-1])
        self.heading, self.Delta = float(r["heading"][-1]), r["Delta"][-1].copy()
        T = len(r["t"])
        return (r["t"], np.column_stack([r["com"], r["z"]]), r["heading"], r["Delta"],
                np.column_stack([r["bc"], np.zeros(T)]), r["q"])

    def level_psi(self, u: np.ndarray) -> float:
        return self.psi

    def metrics(self) -> dict:
        return {}


def _mujoco_plant(desc, cpg_settings, model, start, world, rom_settings, mujoco_settings):
    from cobra_cli.control.mujoco_plant import MujocoPlant  # MuJoCo is imported only when used

    return MujocoPlant(desc, cpg_settings, model, start, world, mujoco_settings, rom_settings)


#: plant name -> factory(desc, cpg_settings, model, start, world, rom_settings, mujoco_settings)
PLANTS = {
    "model": lambda desc, cs, model, start, world, rom, mj: ModelPlant(desc, cs, model, start),
    "mujoco": _mujoco_plant,
}
def check_plant(plant: str, option: str = "--plant") -> str:
    """``plant`` if it names a plant; else InvalidInput (a renamed one says its new name)."""
    return check_name(plant, PLANTS, "plant", option)


def make_plant(plant: str, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start, world=None,
               rom_settings=None, mujoco_settings=None) -> Plant:
    """The plant named ``plant`` (PLANTS) at the pose ``start`` (x, y, heading); the MuJoCo plant also takes
    the map (its walls) and its ROM and MuJoCo settings."""
    return PLANTS[check_plant(plant)](desc, cpg_settings, model, tuple(start), world, rom_settings, mujoco_settings)
