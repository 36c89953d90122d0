"""The robot's motion model (robot/motion_model.py, robot/motion.py) as the NMPC and its plants use it.

One definition at two smoothness settings (configs/nmpc.yaml ``model``) and one of two ground rules
(``model.ground_rule``), the same for the NMPC, the plants and the ``model`` engine:

* ``plane`` (default): the links' least-squares plane refitted with lowness weights
  (:func:`cobra_cli.robot.motion_model.ground_plane_ls`), levelled by the Rodrigues rotation. Smooth form
  (the optimiser): sigmoid contacts of eq. (7) about the softmin lowest link, log-sum-exp box of eq. (6);
  exact form (plants, engine): the eq. (7) threshold about the lowest link and the exact box, the same
  plane; both the twist of eq. (9) at (q, qd) with the tilt held over the step.
* ``hull``: the LP "plane below all links highest at the CoM". Smooth form: :func:`body_expr` with the
  log-barrier LP of :func:`cobra_cli.robot.motion_model.ground_plane` (weight ``ground_smoothing_m``);
  exact form: every smoothness 0, i.e. robot/motion.py's MotionModel (the lower hull's facet under the
  CoM, the threshold of eq. 7, the exact box, rolling contact points, exact increments between
  consecutive samples, :meth:`BodyModel.hard_map`).

Frames. ``H(q)`` are the link origins in the head frame (eq. 1 with X_b = [0, 0, q]); the ground plane
is rotated to horizontal; ``L(q)`` are the levelled positions relative to the CoM (eqs. 2, 3); the level
frame's yaw is the head's yaw, psi.

Outputs of :func:`body_expr` and of the exact evaluators (all in the level frame):
  twist (3,): (vx, vy, wz) of the CoM (eq. 9, planar rows)
  heading offset theta_p: principal axis of the planar link cloud (eq. 4, levelled), 0 for a straight body
  half extents (3,): Delta (eq. 6) along/across that axis and vertical, plus the link radius (capsules)
  contacts (N,): the contact weights used (eq. 7)
  height: the CoM's height above the ground (lowest link minus its radius)
  box_center (2,): the box centre in the CoM frame (eq. 6: the box is not centred on the CoM)
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from cobra_cli.codegen import NumpyCall, compile_functions
from cobra_cli.robot import motion, motion_model, rom
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import fk_expr


@dataclass(frozen=True)
class BodyModelSettings:
    """Tunables of the model (``configs/nmpc.yaml`` section ``model``); a smoothness of 0 is the exact piece."""

    ground_rule: Literal["plane", "hull"] = "plane"  # module docstring
    contact_epsilon_m: float = 0.015  # eq. (7) threshold (paper)
    contact_smoothing_m: float = 0.003  # sigmoid width of the smoothed contact inside the optimiser
    softmin_m: float = 0.003  # softmin temperature for the lowest link inside the optimiser
    ground_weight_m: float = 0.05  # plane: lowness scale of the plane's second fit
    plane_regularisation: float = 1e-3  # plane: m^2 per unit slope^2 in the plane fits (keeps them defined)
    ground_smoothing_m: float = 0.005  # log-barrier weight of the ground-plane LP inside the optimiser
    ground_prior: float = 1.0  # slope prior of that LP (times the barrier weight): slopes the links leave free -> 0
    ground_newton_steps: int = 8  # damped Newton steps of that LP (unrolled in the optimiser)
    ground_passes: int = 1  # LP solves, each in the frame levelled by the previous (large tilts)
    wls_damping: float = 1e-4  # rotational damping of the least squares (m^2): one contact -> no spin
    wls_damping_translation: float = 1e-6  # translational damping (weight units): zero contacts -> hold
    box_smoothing_m: float = 0.01  # log-sum-exp width of the smooth box extent (an over-approximation)
    # hull: include the rate of the ground tilt in the link velocities (a pitch wave propels by tilting; the
    # exact model's increments include it). Off (and always with the plane rule, whose support switches
    # gave momentary CoM speeds of 20-36 m/s with it): the tilt is held over a step.
    tilt_rate: bool = True
    # hull: the optimiser takes the links' motion over each of its steps as the difference of the levelled
    # shapes at the step's ends (body_expr ``step``; the exact model's increments are such differences).
    step_velocity: bool = True

    @property
    def hull(self) -> bool:
        return self.ground_rule == "hull"

    def uses_step(self) -> bool:
        """Whether :func:`body_expr` takes the step's two ends (``step``): the hull rule's step_velocity."""
        return self.hull and self.step_velocity

    def smoothing(self) -> motion_model.Smoothing:
        return motion_model.Smoothing(contact_m=self.contact_smoothing_m, lowest_m=self.softmin_m,
                                      box_m=self.box_smoothing_m, ground_m=self.ground_smoothing_m)


def _head_shape(q, desc: RobotDescription):
    X = ca.vertcat(ca.SX.zeros(6), q) if isinstance(q, ca.SX) else ca.vertcat(ca.DM.zeros(6), q)
    return fk_expr(X, desc)  # eq. (1), head frame


def _level(q, desc: RobotDescription, s: BodyModelSettings):
    """(L, R, H~): levelled CoM-relative positions, the levelling rotation, head-frame relative positions."""
    N = desc.n_links
    H = _head_shape(q, desc)
    if s.hull:
        R = motion_model.level_rotation(H, desc.mass, s.ground_smoothing_m, s.ground_prior, s.ground_newton_steps,
                                        s.ground_passes)
    else:
        R = motion_model.rodrigues_to_up(*motion_model.ground_plane_ls(H, s.ground_weight_m, s.plane_regularisation))
    com = H @ ca.DM(desc.mass) / float(desc.total_mass)  # eq. (2)
    Ht = H - ca.repmat(com, 1, N)
    return R @ Ht, R, Ht  # eq. (3), levelled


def level_shape(q, desc: RobotDescription, s: BodyModelSettings):
    """L (3 x N): link positions relative to the CoM in the level frame of the smooth ground plane."""
    return _level(q, desc, s)[0]


def body_expr(q, qd, desc: RobotDescription, s: BodyModelSettings, smooth: bool = True, step=None):
    """(twist (3), theta_p, half_extents (3), contacts (N), height, box_center (2)) as CasADi expressions
    of (q, qd). smooth False: the exact form, symbolic for the plane rule (the hull rule's is numeric:
    :meth:`BodyModel.hard_map`).

    ``step`` = (q0, q1, h) (hull rule): the link velocities are the levelled shape's difference over a
    step of h from q0 to q1 ((L(q1) - L(q0)) / h, tilt included, as the exact model's increments are), not
    its rate at (q, qd): a support switch inside the step then moves the body by what it does over the
    step instead of by its momentary rate at one sample."""
    if not smooth and s.hull:
        raise ValueError("body_expr: the hull rule's exact model is robot/motion.py's numeric one (BodyModel.hard_map)")
    sm = s.smoothing() if smooth else motion_model.Smoothing()
    qs, qds = ca.SX.sym("q", desc.n_joints), ca.SX.sym("qd", desc.n_joints)
    Ls, Rs, Hs = _level(qs, desc, s)
    if s.hull and s.tilt_rate:
        Lds = ca.jtimes(Ls, qs, qds)
    else:  # the joints' motion in the level frame with the tilt held (see BodyModelSettings.tilt_rate)
        Lds = Rs @ ca.jtimes(Hs, qs, qds)
    shape = ca.Function("shape", [qs, qds], [Ls, Lds])
    L, Ld = shape(q, qd)
    if step is not None and s.hull:
        q0, q1, h = step
        Lf = ca.Function("level_shape", [qs], [Ls])
        Ld = (Lf(q1) - Lf(q0)) / h
    # robot/rom.py: heading (eq. 4, levelled), frame coordinates (eq. 5), box (eq. 6); motion_model:
    # contact weights (eq. 7); robot/motion.py: the planar no-slip least squares (eq. 9)
    theta_p = rom.heading_angle(L, 0.0)
    Pbar = rom.frame_coordinates(L, theta_p)
    z = L[2, :]
    w = motion_model.contact_weights(z, s.contact_epsilon_m, sm)
    D, bc = rom.box_extents(Pbar, sm.box_m if sm.box_m > 0 else None)
    v_o, wz, o = motion.planar_twist_about(L, Ld, w, s.wls_damping_translation, s.wls_damping)  # eq. (9)
    twist = ca.vertcat(v_o[0] + wz * o[1], v_o[1] - wz * o[0], wz)  # CoM velocity: v_o + wz e_z x (0 - o)
    # the plane rule's height bound takes the exact lowest link in both forms
    height = desc.radius - motion_model.soft_min(z, sm.lowest_m if s.hull else 0.0)
    half = ca.vertcat(D[0] + desc.radius, D[1] + desc.radius, D[2] + desc.radius)
    return twist, theta_p, half, w.T, height, bc[0:2]


_OUT = ["twist", "theta_p", "half", "C", "height", "box_center"]


class ExactMap:
    """The exact model along n consecutive joint samples: (Q (nj, n), Qd (nj, n)) -> (twist (3, n),
    theta_p (1, n), half (3, n), C (N, n), height (1, n), box_center (2, n)) as numpy arrays.

    Column k's twist is robot/motion.py's exact increment from sample k to sample k + 1 over the CPG step
    dt (the last column's: to q + dt qd), written as the twist that :func:`integrate_planar` integrates
    back to that increment; so integrating the twists reproduces MotionModel.run_joints. A call whose
    first sample is the last sample of an earlier call continues that call's ground-rule history (the
    pre-levelling up direction), so chunked runs integrate as one run does."""

    def __init__(self, model: BodyModel, n: int):
        self.model, self.n = model, n

    def __call__(self, Q, Qd):
        return self.model._exact(np.asarray(Q, float).T.reshape(-1, self.model.desc.n_joints),
                                 np.asarray(Qd, float).T.reshape(-1, self.model.desc.n_joints))


class BodyModel:
    """The motion model's exact evaluators (the plants, the ``model`` engine) and its smooth CasADi form
    (the NMPC), at the settings' ground rule."""

    _HISTORY = 256  # ground-rule histories remembered (keyed by a call's last joint sample)

    def __init__(self, desc: RobotDescription, settings: BodyModelSettings | None = None,
                 codegen_flags: list[str] | None = None, rom_settings=None, dt: float | None = None):
        """codegen_flags: compile the smooth model's numeric function to C with these compiler flags
        (cobra_cli/codegen.py; None: CasADi's virtual machine). rom_settings: robot/motion.py's settings
        of the exact model (given by the caller; None: ROMSettings' defaults), its eq. 7 threshold and
        dampings taken from ``settings``; dt: the sample interval of hard_map's columns (None: the default
        CPG step, CPGSettings().dt)."""
        from cobra_cli.robot.cpg import CPGSettings
        from cobra_cli.robot.rom import ROMSettings

        self.desc = desc
        self.settings = settings or BodyModelSettings()
        self.codegen_flags = codegen_flags
        s = self.settings
        rs = dataclasses.replace(rom_settings or ROMSettings(), epsilon_m=s.contact_epsilon_m,
                                 damping_rotation_m2=s.wls_damping, damping_translation=s.wls_damping_translation)
        self.dt = float(dt if dt is not None else CPGSettings().dt)
        self.motion = motion.MotionModel(desc, rs)
        self._hard_maps: dict[int, ExactMap | NumpyCall] = {}
        self._smooth_maps: dict[int, NumpyCall] = {}
        self._ups: OrderedDict[bytes, np.ndarray] = OrderedDict()

    @classmethod
    def from_settings(cls, desc: RobotDescription, nmpc_settings, rom_settings=None,  # noqa: ANN001
                      dt: float | None = None) -> BodyModel:
        """The model as configs/nmpc.yaml sets it up: its ``model`` section, compiled to C when ``codegen``;
        ``rom_settings``, ``dt``: as for the constructor."""
        s = nmpc_settings
        return cls(desc, s.model, list(s.codegen_flags) if s.codegen else None, rom_settings, dt)

    # ---- exact (numpy, robot/motion.py) ----------------------------------------------------------------
    def _up0(self, q0: np.ndarray):
        up = self._ups.get(np.asarray(q0, float).tobytes())
        return None if up is None else up.copy()

    def _remember(self, q_last: np.ndarray, up: np.ndarray) -> None:
        key = np.asarray(q_last, float).tobytes()
        self._ups[key] = np.asarray(up, float).copy()
        self._ups.move_to_end(key)
        while len(self._ups) > self._HISTORY:
            self._ups.popitem(last=False)

    def _levelled(self, q: np.ndarray):
        """LevelledShapes of consecutive samples q (T, nj), continuing a remembered ground-rule history."""
        L = self.motion.level(q, self._up0(q[0]))
        self._remember(q[-1], L.up[-1])
        return L

    def _exact(self, q: np.ndarray, qd: np.ndarray):
        T = q.shape[0]
        qx = np.vstack([q, q[-1:] + self.dt * qd[-1:]])  # the last column's step: q + dt qd
        L = self.motion.level(qx, self._up0(q[0]))
        self._remember(q[-1], L.up[T - 1])
        dpsi, tau = self.motion.increments(L)  # (T,), (T, 2): sample k -> k + 1
        m = self.motion.masses / self.motion.masses.sum()
        G = L.G[:T]
        c = L.G[:, :2, :] @ m  # (T + 1, 2) CoM in each sample's level frame
        cp, sp = np.cos(dpsi), np.sin(dpsi)
        c1 = np.stack([cp * c[1:, 0] - sp * c[1:, 1], sp * c[1:, 0] + cp * c[1:, 1]], -1)
        d = tau + c1 - c[:-1]  # the CoM's displacement over step k in level frame k
        ch, sh = np.cos(0.5 * dpsi), np.sin(0.5 * dpsi)  # integrate_planar turns it by the half step
        tw = np.stack([ch * d[:, 0] + sh * d[:, 1], -sh * d[:, 0] + ch * d[:, 1], dpsi], 0) / self.dt
        Lt = G - np.concatenate([c[:T], (G[:, 2, :] @ m)[:, None]], -1)[:, :, None]  # relative to the CoM
        th = rom.heading_angle(Lt, np.zeros(T))
        D, bc = rom.box_extents(rom.frame_coordinates(Lt, th))
        r = self.desc.radius
        height = (G[:, 2, :] @ m)[None, :]
        return (tw, th[None, :], (D + r).T, L.C[:T].T.astype(float), height, bc[:, :2].T)

    def level_shapes(self, q: np.ndarray) -> np.ndarray:
        """(T, 3, N) levelled link positions relative to the CoM of consecutive joint samples q (T, nj),
        the exact ground rule (hull: the history continued as in :meth:`hard_map`)."""
        q = np.atleast_2d(np.asarray(q, float))
        if not self.settings.hull:
            L = np.asarray(self._level_fun.map(len(q))(q.T))  # (3, T N): one 3 x N block per sample
            return L.reshape(3, len(q), -1).transpose(1, 0, 2)
        G = self._levelled(q).G
        m = self.motion.masses / self.motion.masses.sum()
        return G - (G @ m)[:, :, None]

    def hard_map(self, n: int) -> ExactMap | NumpyCall:
        """The exact model along n consecutive samples (hull: :class:`ExactMap`; plane: :attr:`hard_fun`
        mapped over the n columns, compiled when codegen_flags are given); built once per n."""
        if n not in self._hard_maps:
            self._hard_maps[n] = ExactMap(self, n) if self.settings.hull else NumpyCall(self._hard_base.map(n))
        return self._hard_maps[n]

    # ---- exact (CasADi, plane rule) ---------------------------------------------------------------------
    @cached_property
    def _level_fun(self) -> ca.Function:
        q = ca.SX.sym("q", self.desc.n_joints)
        return ca.Function("level_shape", [q], [level_shape(q, self.desc, self.settings)])

    @cached_property
    def hard_fun(self) -> ca.Function:
        """Plane rule: (q, qd) -> the outputs of :func:`body_expr` in the exact form (eq. 7 threshold)."""
        return self._body_function(False, "body_hard")

    @cached_property
    def _hard_base(self) -> ca.Function:
        return self._compiled(self.hard_fun, "cobra_body_exact")

    def _body_function(self, smooth: bool, name: str) -> ca.Function:
        nj = self.desc.n_joints
        q, qd = ca.SX.sym("q", nj), ca.SX.sym("qd", nj)
        out = body_expr(q, qd, self.desc, self.settings, smooth=smooth)
        return ca.Function(name, [q, qd], list(out), ["q", "qd"], _OUT)

    def _compiled(self, fun: ca.Function, name: str) -> ca.Function:
        """``fun`` compiled to C with the codegen flags (its CasADi form without them or without a compiler)."""
        if self.codegen_flags is not None:
            compiled = compile_functions([fun], list(self.codegen_flags), name)
            if compiled:
                return compiled[0]
        return fun

    # ---- smooth (CasADi) ------------------------------------------------------------------------------
    @cached_property
    def smooth_fun(self) -> ca.Function:
        """(q, qd) -> (twist (3), theta_p, half (3), contacts (N), height, box_center (2)), the smooth form."""
        return self._body_function(True, "body_smooth")

    @cached_property
    def _smooth_base(self) -> ca.Function:
        return self._compiled(self.smooth_fun, "cobra_body")

    def smooth_map(self, n: int) -> NumpyCall:
        """:attr:`smooth_fun` mapped over n columns (q (nj, n), qd (nj, n)) on numpy arrays, compiled when
        codegen_flags are given; built once per n."""
        if n not in self._smooth_maps:
            self._smooth_maps[n] = NumpyCall(self._smooth_base.map(n))
        return self._smooth_maps[n]

    def evaluate(self, q: np.ndarray, qd: np.ndarray, smooth: bool = False):
        """numpy: (twist (3,), theta_p float, half (3,), contacts (N,), height float, box_center (2,)) at one
        joint state (exact, hull: the twist of the step to q + dt qd)."""
        if smooth:
            tw, th, hf, C, z, bc = self.smooth_fun(q, qd)
        elif not self.settings.hull:
            tw, th, hf, C, z, bc = self.hard_fun(q, qd)
        else:
            tw, th, hf, C, z, bc = self.hard_map(1)(np.asarray(q, float)[:, None], np.asarray(qd, float)[:, None])
        return (np.asarray(tw).ravel(), float(np.asarray(th).ravel()[0]), np.asarray(hf).ravel(),
                np.asarray(C).ravel(), float(np.asarray(z).ravel()[0]), np.asarray(bc).ravel())


def integrate_planar(tw: np.ndarray, com, psi: float, t: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (9) integrated in the plane: the body twists tw (T, 3) = (vx, vy, wz) in the level frame, one
    per step of dt, move the CoM by dt R(psi + dt wz / 2) (vx, vy) (midpoint heading) from com (2,),
    level heading psi and time t. Returns (t (T,), com (T, 2), psi (T,)) after each step; the clock is
    accumulated step by step, as the plants' clocks are."""
    import math

    T = len(tw)
    out_com, out_psi, out_t = np.empty((T, 2)), np.empty(T), np.empty(T)
    cx, cy, ps, tk = float(com[0]), float(com[1]), float(psi), float(t)
    for k, (vx, vy, wz) in enumerate(np.asarray(tw, float).tolist()):
        pm = ps + 0.5 * dt * wz
        c, s = math.cos(pm), math.sin(pm)
        cx, cy = cx + dt * (c * vx - s * vy), cy + dt * (s * vx + c * vy)
        ps += dt * wz
        tk += dt
        out_com[k], out_psi[k], out_t[k] = (cx, cy), ps, tk
    return out_t, out_com, out_psi
