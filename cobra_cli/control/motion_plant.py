"""The robot's exact motion model (robot/motion.py) as the plant of the NMPC closed loop
(``cobra plan --plant motion``); the MuJoCo plant (mujoco_plant.py) observes the same way."""

from __future__ import annotations

import numpy as np

from cobra_cli.robot.body_model import BodyModel
from cobra_cli.robot.cpg import CPGSettings
from cobra_cli.robot.description import RobotDescription


class RobotMotionPlant:
    """The robot's exact motion model (:class:`cobra_cli.robot.motion.MotionModel`: exact ground rule, exact
    eq. (7) threshold, rolling contact points) stepped at the CPG rate, advanced a chunk at a time.

    Observed state for the NMPC: CoM (2,) and ROM heading from the ROM (eqs. 2-6), the CPG state x."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, model: BodyModel, start, rom_settings=None):
        from cobra_cli.robot.motion import MotionModel
        from cobra_cli.robot.rom import load_rom_settings

        self.desc, self.model = desc, model
        self.mm = MotionModel(desc, rom_settings or load_rom_settings(), cpg_settings)
        self.cpg = self.mm.cpg
        self.dt = self.cpg.dt
        self.x = self.cpg.initial_state()
        q0 = np.zeros(desc.n_joints)
        self.pose = self.mm.pose_from_com(q0, start[:2], start[2])
        self.q = q0
        self.t = 0.0
        run = self.mm.run_joints(q0[None, :].repeat(2, 0), self.dt, self.pose, heading0=start[2])
        self.up = None  # the ground rule's up direction before the next chunk (None: head upright)
        self._observe_rom(run.rom, 0)

    def advance(self, U: np.ndarray):
        """Apply the inputs U (n, 3n-1), one row per CPG step. Returns (t (n,), com (n, 3), heading (n,),
        Delta (n, 3), box_center (n, 3) in CoM-frame coordinates, q (n, n_joints)) after each step."""
        U = np.atleast_2d(U)
        n_steps = U.shape[0]
        X, q, _ = self.cpg.rollout(self.x, U)
        q[0] = self.q
        # continue the ground rule from the last chunk's up direction (KinematicRun: a run continues from
        # pose[-1], heading[-1] and up[-1]), so that the loop's chunks integrate as one run would
        run = self.mm.run_joints(q, self.dt, self.pose, heading0=self.heading, up0=self.up)
        self.x, self.q, self.pose, self.up = X[-1], q[-1], run.pose[-1], run.up[-1].copy()
        self._observe_rom(run.rom, -1)
        t = self.t + self.dt * np.arange(1, n_steps + 1)
        self.t = float(t[-1])
        return t, run.rom.P_com[1:], run.rom.heading[1:], run.rom.Delta[1:], run.rom.box_center[1:], q[1:]

    def _observe_rom(self, rom, k: int) -> None:
        """The observed state (com, heading, Delta, box centre, height) from sample k of a ROM trajectory."""
        self.com = rom.P_com[k, :2].copy()
        self.heading = float(rom.heading[k])
        self.Delta = rom.Delta[k].copy()
        self.bc = rom.box_center[k].copy()
        self.height = float(rom.P_com[k, 2])

    def level_psi(self, u: np.ndarray) -> float:
        """Heading of the optimiser's level frame consistent with the observed ROM heading."""
        _, qd, _ = self.cpg.joints(self.x, u)
        _, th, _, _, _, _ = self.model.evaluate(self.q, qd)
        return self.heading - th
