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
  heading offset theta_p: principal axis of the planar link cloud (eq. 4, planar), 0 for a straight body
  half extents (3,): Delta_x, Delta_y along/across that axis (eq. 6) plus the link radius, Delta_z
  contacts (N,): the contact weights used (eq. 7)
  height: the CoM's height above the ground (lowest link minus its radius)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import fk_expr


@dataclass(frozen=True)
class BodyModelSettings:
    """Tunables of the model (``configs/nmpc.yaml`` section ``model``)."""

    contact_epsilon_m: float = 0.015  # eq. (7) threshold (paper)
    contact_smoothing_m: float = 0.003  # sigmoid width of the smoothed contact inside the optimiser
    softmin_m: float = 0.003  # softmin temperature for the lowest link inside the optimiser
    ground_weight_m: float = 0.01  # lowness scale of the second ground-plane fit
    plane_regularisation: float = 1e-3  # m^2 per unit slope^2 in the plane fit (keeps it defined)
    wls_damping: float = 1e-4  # damping of the least squares (m^2), keeps one or zero contacts finite
    box_smoothing_m: float = 0.01  # log-sum-exp width of the smooth box extent (an over-approximation)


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


def level_shape(q, desc: RobotDescription, s: BodyModelSettings):
    """L (3 x N): link positions relative to the CoM in the level frame (eqs. 1-3 + ground rule)."""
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
    return R @ (H - ca.repmat(com, 1, nj + 1))  # eq. (3), levelled


def body_expr(q, qd, desc: RobotDescription, s: BodyModelSettings, smooth: bool):
    """(twist (3), theta_p, half_extents (2), contacts (N)) as CasADi expressions of (q, qd)."""
    N = desc.n_links
    qs, qds = ca.SX.sym("q", desc.n_joints), ca.SX.sym("qd", desc.n_joints)
    Ls = level_shape(qs, desc, s)
    shape = ca.Function("shape", [qs, qds], [Ls, ca.jtimes(Ls, qs, qds)])
    L, Ld = shape(q, qd)  # Ld: shape velocity (includes the rate of the ground tilt)
    z = L[2, :].T
    if smooth:
        zmin = _softmin(z, s.softmin_m)
        w = 1 / (1 + ca.exp(-(s.contact_epsilon_m - (z - zmin)) / s.contact_smoothing_m))  # eq. (7) smoothed
    else:
        w = ca.if_else(z - ca.mmin(z) <= s.contact_epsilon_m, 1.0, 0.0)  # eq. (7), exact
    # eq. (9), planar: v + wz x L_i + Ld_i = 0 for links in contact, damped weighted least squares.
    x, y = L[0, :].T, L[1, :].T
    ux, uy = Ld[0, :].T, Ld[1, :].T
    lam = s.wls_damping
    sw, swx, swy = ca.sum1(w), ca.dot(w, x), ca.dot(w, y)
    swr = ca.dot(w, x * x + y * y)
    M = ca.vertcat(
        ca.horzcat(sw + lam, 0, -swy),
        ca.horzcat(0, sw + lam, swx),
        ca.horzcat(-swy, swx, swr + lam),
    )
    rhs = -ca.vertcat(ca.dot(w, ux), ca.dot(w, uy), ca.dot(w, x * uy - y * ux))
    twist = ca.solve(M, rhs)
    # eq. (4) in the plane: principal axis of the link cloud; eq. (6): extents along it.
    m = ca.DM(desc.mass) / float(desc.total_mass)
    Sxx, Syy, Sxy = ca.dot(m, x * x), ca.dot(m, y * y), ca.dot(m, x * y)
    theta_p = 0.5 * ca.atan2(2 * Sxy, Sxx - Syy + 1e-9)
    c, sn = ca.cos(theta_p), ca.sin(theta_p)
    px, py = c * x + sn * y, -sn * x + c * y
    if smooth:
        t = s.box_smoothing_m
        dx = t * ca.log(ca.sum1(ca.exp(px / t)) + ca.sum1(ca.exp(-px / t)))
        dy = t * ca.log(ca.sum1(ca.exp(py / t)) + ca.sum1(ca.exp(-py / t)))
    else:
        dx = ca.fmax(ca.mmax(px), -ca.mmin(px))
        dy = ca.fmax(ca.mmax(py), -ca.mmin(py))
    # eq. (6) vertical extent and the CoM height above the ground (exact, reporting only)
    dz = 0.5 * (ca.mmax(z) - ca.mmin(z)) + desc.radius
    height = desc.radius - ca.mmin(z)
    half = ca.vertcat(dx, dy, dz) + ca.vertcat(desc.radius, desc.radius, 0)
    del N
    return twist, theta_p, half, w, height


class BodyModel:
    """Compiled evaluators of :func:`body_expr` for the plant (exact contacts) and symbolic access."""

    def __init__(self, desc: RobotDescription, settings: BodyModelSettings | None = None):
        self.desc = desc
        self.settings = settings or BodyModelSettings()

    @cached_property
    def hard_fun(self) -> ca.Function:
        """(q, qd) -> (twist (3), theta_p, half (2), contacts (N)), exact threshold (plant)."""
        nj = self.desc.n_joints
        q, qd = ca.SX.sym("q", nj), ca.SX.sym("qd", nj)
        out = body_expr(q, qd, self.desc, self.settings, smooth=False)
        return ca.Function("body_hard", [q, qd], list(out), ["q", "qd"], ["twist", "theta_p", "half", "C", "height"])

    @cached_property
    def smooth_fun(self) -> ca.Function:
        nj = self.desc.n_joints
        q, qd = ca.SX.sym("q", nj), ca.SX.sym("qd", nj)
        out = body_expr(q, qd, self.desc, self.settings, smooth=True)
        return ca.Function("body_smooth", [q, qd], list(out), ["q", "qd"], ["twist", "theta_p", "half", "C", "height"])

    def evaluate(self, q: np.ndarray, qd: np.ndarray, smooth: bool = False):
        """numpy: (twist (3,), theta_p float, half (3,), contacts (N,), height float)."""
        f = self.smooth_fun if smooth else self.hard_fun
        tw, th, hf, C, z = f(q, qd)
        return np.asarray(tw).ravel(), float(th), np.asarray(hf).ravel(), np.asarray(C).ravel(), float(z)
