"""MuJoCo as the plant of the NMPC closed loop (``cobra plan MAP --plant mujoco``, issue 5).

The CPG runs here, as on the robot: each control tick (200 Hz, configs/mujoco.yaml ``control.rate_hz``,
which must equal the CPG rate) its joint angles (eq. 8) go to MuJoCo's position servos
(:class:`cobra_cli.sim.mujoco_engine.MujocoStepper`, the model generated from configs/cobra.yaml with
the map's obstacles as walls). What the NMPC observes is the reduced-order model (eqs. 2-6) of the
simulated link origins: P_com, the heading and the box, plus the CPG's own state. Robot-obstacle
contacts are counted at every tick (``metrics()``).
"""

from __future__ import annotations

import numpy as np

from cobra_cli.control.motion_plant import RobotMotionPlant
from cobra_cli.errors import InvalidInput
from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPG, CPGSettings
from cobra_cli.robot.description import RobotDescription


class MujocoPlant(RobotMotionPlant):
    """Closed-loop plant on the MuJoCo simulation. State as :class:`RobotMotionPlant`: com (2,), heading,
    Delta (3,), bc (3,) box centre in CoM-frame coordinates, height, CPG state x (3n,), q (n_joints,)
    the joint references in force, t."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start, world=None,
                 settings=None, rom_settings=None):
        from cobra_cli.robot.rom import load_rom_settings
        from cobra_cli.sim.mujoco_engine import MujocoStepper

        self.desc, self.model = desc, model
        self.rom_settings = rom_settings or load_rom_settings()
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
        self.heading = float(start[2])
        self._collision_samples = 0
        self._collision_max = 0
        self._observe(self.sim.links()[None])

    def _observe(self, P: np.ndarray):
        """ROM of the link origins P (T, 3, N), continuous in heading from the last observation."""
        from cobra_cli.robot.rom import rom_batch

        rs = self.rom_settings
        rom = rom_batch(P, np.asarray(self.desc.mass, float), rs.epsilon_m, self.heading, rs.heading_hold_ratio)
        self._observe_rom(rom, -1)
        return rom

    def advance(self, U: np.ndarray):
        """Apply the CPG inputs U (n, 3n-1), one row per tick: the joint angles of the CPG state at the start
        of each tick are the servo references over it. Returns (t (n,), com (n, 3), heading (n,),
        Delta (n, 3), box_center (n, 3), q (n, n_joints)) after each tick."""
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

    def metrics(self) -> dict:
        """Plant-specific metrics for plan.json: robot-obstacle contacts in the physics."""
        return {
            "collision_samples": int(self._collision_samples),
            "collision_contacts_max": int(self._collision_max),
        }
