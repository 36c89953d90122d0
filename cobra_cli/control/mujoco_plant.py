"""MuJoCo as the plant of the NMPC closed loop (``cobra plan MAP --plant mujoco``).

The CPG runs here, as on the robot: each control tick (200 Hz, configs/mujoco.yaml ``control.rate_hz``,
which must equal the CPG rate) its joint angles (eq. 8) go to MuJoCo's position servos
(:class:`cobra_cli.sim.mujoco_engine.MujocoStepper`, the model generated from configs/cobra.yaml with
the map's obstacles as walls). What the NMPC observes is the reduced-order model (eqs. 2-6) of the
simulated link origins: P_com, the heading and the box, plus the CPG's own state. Robot-obstacle
contacts are counted at every tick (``metrics()``).
"""

from __future__ import annotations

import numpy as np

from cobra_cli.errors import InvalidInput
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPG, CPGSettings
from cobra_cli.robot.description import RobotDescription


class RomObserver:
    """The observed box of a plant whose links are measured: the ROM (eqs. 2-6) of link origins, its
    heading continuous from the previous observation."""

    def __init__(self, desc: RobotDescription, rom_settings, heading: float):
        self.mass = np.asarray(desc.mass, float)
        self.rs = rom_settings
        self.heading = float(heading)

    def __call__(self, P: np.ndarray):
        """ROM of the link origins P (T, 3, N); its last sample becomes the observation."""
        from cobra_cli.robot.rom import rom_batch

        rom = rom_batch(P, self.mass, self.rs.epsilon_m, self.heading, self.rs.heading_hold_ratio)
        self.heading = float(rom.heading[-1])
        return rom


class MujocoPlant:
    """Closed-loop plant on the MuJoCo simulation (a control.plant.Plant): com (2,),
    heading, Delta (3,), bc (3,) box centre in CoM-frame coordinates, height, CPG state x (3n,),
    q (n_joints,) the joint references in force, t."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start, world=None,
                 settings=None, rom_settings=None):
        from cobra_cli.sim.mujoco_engine import MujocoStepper

        if rom_settings is None or settings is None:
            raise ValueError("MujocoPlant: needs the MuJoCo and ROM settings (configs/mujoco.yaml, rom.yaml), "
                             "loaded by the caller")
        self.desc, self.model = desc, model
        self.cpg = CPG(desc.n_joints, cpg_settings)
        self.dt = self.cpg.dt
        self.sim = MujocoStepper(desc, settings, world)
        if abs(self.sim.dt - self.dt) > 1e-9:
            raise InvalidInput(
                f"--plant mujoco: the control period {self.sim.dt:g} s (configs/mujoco.yaml control.rate_hz) must "
                f"equal the CPG step {self.dt:g} s (configs/cpg.yaml)"
            )
        self.x = self.cpg.initial_state()
        self.q = np.zeros(desc.n_joints)
        self.sim.place(start, self.q)
        self.t = 0.0
        self.observer = RomObserver(desc, rom_settings, start[2])
        self._collision_samples = 0
        self._collision_max = 0
        self._observe(self.sim.links()[None])

    def _observe(self, P: np.ndarray):
        rom = self.observer(P)
        self.com = rom.P_com[-1, :2].copy()
        self.heading = float(rom.heading[-1])
        self.Delta = rom.Delta[-1].copy()
        self.bc = rom.box_center[-1].copy()
        self.height = float(rom.P_com[-1, 2])
        return rom

    def advance(self, U: np.ndarray) -> tuple:
        """Apply the CPG inputs U (n, 3n-1), one row per tick: the joint angles of the CPG state at the start
        of each tick are the servo references over it."""
        U = np.atleast_2d(U)
        X, q, _ = self.cpg.rollout(self.x, U)
        q[0] = self.q
        P = np.empty((len(U), 3, self.desc.n_links))
        for k in range(len(U)):
            self.sim.step(q[k])
            P[k] = self.sim.links()
            c = self.sim.obstacle_contacts()
            self._collision_samples += c > 0
            self._collision_max = max(self._collision_max, c)
        rom = self._observe(P)
        self.x, self.q = X[-1], q[-1]
        t = self.t + self.dt * np.arange(1, len(U) + 1)
        self.t = float(t[-1])
        return t, rom.P_com, rom.heading, rom.Delta, rom.box_center, q[1:]

    def level_psi(self, u: np.ndarray) -> float:
        """Heading of the optimiser's level frame consistent with the observed ROM heading."""
        _, qd, _ = self.cpg.joints(self.x, u)
        _, th, _, _, _, _ = self.model.evaluate(self.q, qd)
        return self.heading - th

    def metrics(self) -> dict:
        """Robot-obstacle contacts in the physics."""
        return {
            "collision_samples": int(self._collision_samples),
            "collision_contacts_max": int(self._collision_max),
        }
