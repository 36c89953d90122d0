"""Planar reduced-order body model as the NMPC needs it, written once over CasADi SX.

ADAPTER (control/): the robot-model issue owns the ROM (robot/rom.py), the no-slip motion model
(robot/motion.py) and the gait map (robot/gaits.py). This module composes the pieces the optimiser
needs into one symbolic function of the joint state, so that the same expression is evaluated
symbolically inside the NMPC (smooth contact weights) and numerically in the plant (the exact
threshold of eq. 7). Where robot/ offers the piece, it is used; the remainder is documented here and
should move into robot/ (see the report).

Frames. ``H(q)`` are the link origins in the head frame (eq. 1 with X_b = [0, 0, q]). The ground rule
("level frame"): a weighted least-squares plane through the links, refitted once with weights that
favour the lowest links, is rotated to horizontal (Rodrigues rotation of its normal onto z). This
tilts the body onto its lowest front and back links (a pitch wave then rests on several troughs,
not one) and stays defined for a straight body and for a body bent only in pitch (the plane's
cross-slope is regularised to zero). ``L(q)`` are the levelled positions relative to the CoM (eqs. 2,
3); the level frame's yaw is the head's yaw, psi.

Outputs of :func:`body_expr` (all in the level frame):
  twist (3,): (vx, vy, wz) of the CoM by damped weighted least squares on eq. (9), planar rows only
  heading offset theta_p: principal axis of the planar link cloud (eq. 4, levelled), 0 for a straight body
  half extents (3,): Delta (eq. 6) along/across that axis and vertical, plus the link radius (capsules)
  contacts (N,): the contact weights used (eq. 7)
  height: the CoM's height above the ground (lowest link minus its radius)
  box_center (2,): the box centre in the CoM frame (eq. 6: the box is not centred on the CoM)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from cobra_cli.codegen import NumpyCall, compile_functions
from cobra_cli.robot import motion, rom
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import fk_expr


@dataclass(frozen=True)
class BodyModelSettings:
    """Tunables of the model (``configs/nmpc.yaml`` section ``model``)."""

    contact_epsilon_m: float = 0.015  # eq. (7) threshold (paper)
    contact_smoothing_m: float = 0.003  # sigmoid width of the smoothed contact inside the optimiser
    softmin_m: float = 0.003  # softmin temperature for the lowest link inside the optimiser
    ground_weight_m: float = 0.05  # lowness scale of the second ground-plane fit (configs/nmpc.yaml: calibration)
    plane_regularisation: float = 1e-3  # m^2 per unit slope^2 in the plane fit (keeps it defined)
    wls_damping: float = 1e-4  # rotational damping of the least squares (m^2): one contact -> no spin
    wls_damping_translation: float = 1e-6  # translational damping (weight units): zero contacts -> hold
    box_smoothing_m: float = 0.01  # log-sum-exp width of the smooth box extent (an over-approximation)
    # Include the rate of the ground tilt in the link velocities. Off: the tilt is held over each step,
    # so a change of support re-levels the body without moving it (with it on, support switches of the
    # smooth ground rule produced momentary CoM speeds of 20-36 m/s in a scan of random gaits).
    tilt_rate: bool = False


def _softmin(z, tau):
    zm = ca.mmin(z) if isinstance(z, ca.DM) else None
    if zm is None:
        return -tau * ca.log(ca.sum1(ca.exp(-z / tau)))
    return zm - tau * ca.log(ca.sum1(ca.exp(-(z - zm) / tau)))


def _plane_slopes(P, w, lam, prior):
    """Weighted LS plane z = alpha x + beta y + c through P (3 x N) with weights w (N,), slopes
    regularised toward ``prior`` (2,). Returns (alpha, beta)."""
    W = ca.sum1(w)
    mx = ca.dot(w, P[0, :].T) / W
    my = ca.dot(w, P[1, :].T) / W
    mz = ca.dot(w, P[2, :].T) / W
    dx, dy, dz = P[0, :].T - mx, P[1, :].T - my, P[2, :].T - mz
    Sxx = ca.dot(w, dx * dx) / W + lam
    Syy = ca.dot(w, dy * dy) / W + lam
    Sxy = ca.dot(w, dx * dy) / W
    Sxz = ca.dot(w, dx * dz) / W + lam * prior[0]
    Syz = ca.dot(w, dy * dz) / W + lam * prior[1]
    det = Sxx * Syy - Sxy * Sxy
    return (Syy * Sxz - Sxy * Syz) / det, (Sxx * Syz - Sxy * Sxz) / det


def _level_rotation(alpha, beta):
    """Rotation taking the plane normal n ~ (-alpha, -beta, 1) onto z (Rodrigues, smooth near identity)."""
    nrm = ca.sqrt(alpha**2 + beta**2 + 1)
    n = ca.vertcat(-alpha, -beta, 1) / nrm
    v = ca.vertcat(n[1], -n[0], 0)  # n x z
    c = n[2]
    K = ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))
    return ca.DM.eye(3) + K + (K @ K) / (1 + c)


def _level(q, desc: RobotDescription, s: BodyModelSettings):
    """(L, R, H~): levelled CoM-relative positions, the levelling rotation, head-frame relative positions."""
    nj = desc.n_joints
    X = ca.vertcat(ca.SX.zeros(6), q) if isinstance(q, ca.SX) else ca.vertcat(ca.DM.zeros(6), q)
    H = fk_expr(X, desc)  # eq. (1), head frame
    m = ca.DM(desc.mass)
    ones = ca.DM.ones(nj + 1)
    a1, b1 = _plane_slopes(H, ones, s.plane_regularisation, (0, 0))
    h = H[2, :].T - a1 * H[0, :].T - b1 * H[1, :].T
    w2 = ca.exp(-(h - _softmin(h, s.ground_weight_m)) / s.ground_weight_m)
    a2, b2 = _plane_slopes(H, w2, s.plane_regularisation, ca.vertcat(a1, b1))
    R = _level_rotation(a2, b2)
    com = H @ m / float(desc.total_mass)  # eq. (2)
    return R @ (H - ca.repmat(com, 1, nj + 1)), R, H - ca.repmat(com, 1, nj + 1)  # eq. (3), levelled


def level_shape(q, desc: RobotDescription, s: BodyModelSettings):
    """L (3 x N): link positions relative to the CoM in the level frame (eqs. 1-3 + ground rule)."""
    return _level(q, desc, s)[0]


def body_expr(q, qd, desc: RobotDescription, s: BodyModelSettings, smooth: bool):
    """(twist (3), theta_p, half_extents (2), contacts (N)) as CasADi expressions of (q, qd)."""
    N = desc.n_links
    qs, qds = ca.SX.sym("q", desc.n_joints), ca.SX.sym("qd", desc.n_joints)
    Ls, Rs, Hs = _level(qs, desc, s)
    if s.tilt_rate:
        Lds = ca.jtimes(Ls, qs, qds)
    else:  # the joints' motion in the level frame with the tilt held (see BodyModelSettings.tilt_rate)
        Lds = Rs @ ca.jtimes(Hs, qs, qds)
    shape = ca.Function("shape", [qs, qds], [Ls, Lds])
    L, Ld = shape(q, qd)
    # robot/rom.py: heading (eq. 4, levelled: principal axis of the ground projection, the sense nearest
    # the head's), frame coordinates (eq. 5), box (eq. 6, smooth log-sum-exp in the optimiser), contact
    # weights (eq. 7 smoothed); robot/motion.py: the planar no-slip least squares (eq. 9).
    theta_p = rom.heading_angle(L, 0.0)
    Pbar = rom.frame_coordinates(L, theta_p)
    z = L[2, :]
    if smooth:
        w = rom.contact_weights(Pbar, s.contact_epsilon_m, s.contact_smoothing_m, s.softmin_m)
        D, bc = rom.box_extents(Pbar, s.box_smoothing_m)
    else:
        w = ca.if_else(z - ca.mmin(z) <= s.contact_epsilon_m, 1.0, 0.0)  # eq. (7), exact
        D, bc = rom.box_extents(Pbar, None)
    v_o, wz, o = motion.planar_twist_about(L, Ld, w, s.wls_damping_translation, s.wls_damping)  # eq. (9)
    twist = ca.vertcat(v_o[0] + wz * o[1], v_o[1] - wz * o[0], wz)  # CoM velocity: v_o + wz e_z x (0 - o)
    height = desc.radius - ca.mmin(z)
    half = ca.vertcat(D[0] + desc.radius, D[1] + desc.radius, D[2] + desc.radius)
    del N
    return twist, theta_p, half, w.T, height, bc[0:2]


class BodyModel:
    """Compiled evaluators of :func:`body_expr` for the plant (exact contacts) and symbolic access."""

    def __init__(self, desc: RobotDescription, settings: BodyModelSettings | None = None,
                 codegen_flags: list[str] | None = None):
        """codegen_flags: compile the plant's function to C with these compiler flags (cobra_cli/codegen.py;
        None: CasADi's virtual machine)."""
        self.desc = desc
        self.settings = settings or BodyModelSettings()
        self.codegen_flags = codegen_flags
        self._hard_maps: dict[int, NumpyCall] = {}

    @classmethod
    def from_settings(cls, desc: RobotDescription, nmpc_settings) -> BodyModel:  # noqa: ANN001
        """The model as configs/nmpc.yaml sets it up: its ``model`` section, compiled to C when ``codegen``."""
        s = nmpc_settings
        return cls(desc, s.model, list(s.codegen_flags) if s.codegen else None)

    def level_shapes(self, q: np.ndarray) -> np.ndarray:
        """(T, 3, N) levelled link positions relative to the CoM (:func:`level_shape`) of joint samples q (T, nj)."""
        T = len(q)
        L = np.asarray(self._level_fun.map(T)(np.asarray(q, float).T))  # (3, T N): one 3 x N block per sample
        return L.reshape(3, T, -1).transpose(1, 0, 2)

    @cached_property
    def _level_fun(self) -> ca.Function:
        q = ca.SX.sym("q", self.desc.n_joints)
        return ca.Function("level_shape", [q], [level_shape(q, self.desc, self.settings)])

    def hard_map(self, n: int) -> NumpyCall:
        """:attr:`hard_fun` mapped over n columns (q (nj, n), qd (nj, n)) on numpy arrays, compiled when
        codegen_flags are given (3.7 ms instead of 14 ms for 601 columns, the same numbers); built once per n."""
        if n not in self._hard_maps:
            self._hard_maps[n] = NumpyCall(self._hard_base.map(n))
        return self._hard_maps[n]

    @cached_property
    def _hard_base(self) -> ca.Function:
        if self.codegen_flags is not None:
            compiled = compile_functions([self.hard_fun], list(self.codegen_flags), "cobra_body")
            if compiled:
                return compiled[0]
        return self.hard_fun

    @cached_property
    def hard_fun(self) -> ca.Function:
        """(q, qd) -> (twist (3), theta_p, half (2), contacts (N)), exact threshold (plant)."""
        nj = self.desc.n_joints
        q, qd = ca.SX.sym("q", nj), ca.SX.sym("qd", nj)
        out = body_expr(q, qd, self.desc, self.settings, smooth=False)
        return ca.Function("body_hard", [q, qd], list(out), ["q", "qd"], ["twist", "theta_p", "half", "C", "height", "box_center"])

    @cached_property
    def smooth_fun(self) -> ca.Function:
        nj = self.desc.n_joints
        q, qd = ca.SX.sym("q", nj), ca.SX.sym("qd", nj)
        out = body_expr(q, qd, self.desc, self.settings, smooth=True)
        return ca.Function("body_smooth", [q, qd], list(out), ["q", "qd"], ["twist", "theta_p", "half", "C", "height", "box_center"])

    def evaluate(self, q: np.ndarray, qd: np.ndarray, smooth: bool = False):
        """numpy: (twist (3,), theta_p float, half (3,), contacts (N,), height float, box_center (2,))."""
        f = self.smooth_fun if smooth else self.hard_fun
        tw, th, hf, C, z, bc = f(q, qd)
        return (np.asarray(tw).ravel(), float(th), np.asarray(hf).ravel(), np.asarray(C).ravel(), float(z),
                np.asarray(bc).ravel())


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
