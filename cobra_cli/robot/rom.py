"""Reduced-order model of the snake (paper section "Reduced-Order Modeling", eqs. 2-7).

X_b -> P_links (eq. 1, robot/kinematics.py) -> {P_com, R_com, Delta, C}.

The pieces are written once, generic over numpy and CasADi (SX/MX/DM): pass a numpy array
``P`` of shape (..., 3, N) (any leading batch dimensions) or a CasADi 3 x N matrix; the same
formula runs. The numpy ROM (:func:`rom_from_points`, :class:`ReducedOrderModel`) uses these same
definitions with the exact max (eq. 6) and the exact threshold (eq. 7); the optimiser can use the
smooth variants (log-sum-exp box, sigmoid contact weights) of the same functions.

CoM frame: the rule chosen (eq. 4 and its continuity rule, made well defined)
-----------------------------------------------------------------------------
The paper takes R_com = U from the SVD of P~ (eq. 4) and flips x and z to agree with the previous
frame. The SVD is undefined for a straight body (two zero singular values) and, for a body bent
only in pitch, its smallest-variance axis is horizontal, so z tips over and eq. 7 picks the wrong
links. Eq. 7 assumes flat ground, and on flat ground it is only meaningful if z is vertical: with a
body axis tilted by a small angle a, the end links' heights in the frame differ by L a, more than
epsilon for a = 1 deg over 1.7 m. So the frame used here is the *levelled* SVD frame:

* x^ = the first singular vector of the horizontal rows of P~ (the principal axis of the link
  cloud projected on the ground: the SVD of eq. 4 on the ground plane, in closed form
  heading = psi_ref + 0.5 atan2(...), see :func:`heading_angle`). Its sign (the paper's "flip x to
  agree with the previous frame") is the one nearest to the previous heading, or, without a previous
  frame, to the direction from the CoM to the head. Straight body: x^ is the body axis (one nonzero
  singular value, always defined). Body bent only in pitch: its ground projection is a line, x^ is
  along it. Only a body whose ground projection is isotropic has no axis; then x^ keeps the
  previous heading (atan2(0, 0) = 0 offset). Nearly isotropic (a curled body): the axis is defined
  but spins with tiny shape changes (measured: 0.6 rad per 5 ms sample at eigenvalue ratios above
  0.72), so the numpy ROM keeps the previous heading while the ratio of the planar scatter
  eigenvalues, min/max, exceeds ``heading_hold_ratio`` (configs/rom.yaml; elongated bodies, ratio
  below it, are unaffected; the symbolic :func:`heading_angle` has no such guard).
* z^ = world up (the most vertical direction orthogonal to the levelled x^); never tips over.
* y^ = z^ x x^ (the paper's cross-product rule).

Heading = yaw of x^. Coordinates in the frame (eq. 5): the paper writes R P~; with R's columns the
axes, the coordinates are P_bar = R^T P~. Box (eq. 6): Delta = (max - min)/2 per axis. The box is
not centred on the CoM when the masses differ (COBRA's head is heavier); its centre in the CoM frame
is returned as ``box_center``. Contact (eq. 7): the box base is the lowest link, min(P_bar_z); link i
is in contact if P_bar_z,i <= min_j P_bar_z,j + epsilon (the paper writes the base as -Delta_z,
which equals the minimum only for a box centred on the CoM).

Contact on the links' lowest points (an addition, not the paper's eq. 7): eq. 7 tests link origins,
but a link touches the ground with its surface. :func:`contact_signal_low_points` applies the same
threshold rule to each link's lowest surface point (:func:`link_low_points`, from the link
orientations and the link geometry :func:`link_half_sizes`). configs/rom.yaml ``contact_estimate``
selects which form the ROM validation (`cobra validate-rom`) uses; :func:`rom_batch`,
:func:`rom_from_points` (ROMState.C) and the motion model keep the paper's origin form.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from cobra_cli.config import load_settings
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import Kinematics


@dataclass(frozen=True)
class ROMSettings:
    """``configs/rom.yaml``: the ROM (eqs. 2-7) and the no-slip motion model (eq. 9)."""

    epsilon_m: float = 0.015
    damping_translation: float = 1e-6
    damping_rotation_m2: float = 1e-4
    support_tolerance_m: float = 0.001
    support_margin_m: float = 0.035
    support_candidates: int = 7
    support_recheck_tilt_deg: float = 8.0
    support_passes: int = 2
    contact_point: Literal["origin", "roll", "capsule", "box"] = "roll"
    box_corner_tolerance_m: float = 0.005
    ground_points: Literal["origin", "box"] = "origin"
    heading_hold_ratio: float = 0.5
    contact_estimate: Literal["origin", "low_point"] = "low_point"
    low_point_epsilon_m: float = 1.0e-4


def load_rom_settings(path=None) -> ROMSettings:
    return load_settings(ROMSettings, "rom", path)


# ---- generic numpy / CasADi helpers --------------------------------------------------------------


def is_casadi(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


class _Ops:
    """The few math functions the generic formulas need, for numpy ((..., N) rows) or CasADi (1 x N)."""

    def __init__(self, sym: bool):
        self.sym = sym
        m = ca if sym else np
        self.exp, self.log, self.sqrt, self.cos, self.sin = m.exp, m.log, m.sqrt, m.cos, m.sin
        self.atan2 = ca.atan2 if sym else np.arctan2

    def row(self, P, i):
        return P[i, :] if self.sym else P[..., i, :]

    def sum(self, v):
        """Sum over links -> scalar (per batch element)."""
        return ca.sum2(v) if self.sym else v.sum(-1)

    def max(self, v):
        return ca.mmax(v) if self.sym else v.max(-1)

    def min(self, v):
        return ca.mmin(v) if self.sym else v.min(-1)

    def b(self, s):
        """Broadcast a per-sample scalar against a row of links."""
        return s if self.sym else np.asarray(s)[..., None]

    def stack(self, items):
        return ca.vertcat(*items) if self.sym else np.stack(items, axis=-1)


def ops_for(P) -> _Ops:
    return _Ops(is_casadi(P))


def _mass_row(masses, o: _Ops):
    w = np.asarray(masses, dtype=float) / float(np.sum(masses))
    return ca.DM(w).T if o.sym else w


# ---- eqs. 2-7, generic ----------------------------------------------------------------------------


def com(P, masses):
    """Eq. (2): P_com = sum m_i p_i / sum m_i. P (..., 3, N) or CasADi 3 x N -> (..., 3) or 3 x 1."""
    o = ops_for(P)
    w = _mass_row(masses, o)
    if not o.sym:
        return P @ w
    return o.stack([o.sum(o.row(P, k) * w) for k in range(3)])


def relative_positions(P, masses):
    """Eq. (3): P~ = P_links - P_com per link (same shape as P), and P_com."""
    o = ops_for(P)
    c = com(P, masses)
    if o.sym:
        return P - ca.repmat(c, 1, P.shape[1]), c
    return P - c[..., :, None], c


def heading_angle(Pt, psi_ref):
    """Eq. (4), levelled (module docstring): yaw of x^, the principal axis of the ground projection of
    P~ (..., 3, N), chosen among its two senses as the one nearest to ``psi_ref`` (rad, per sample).

    Closed form of the SVD's first singular vector of the 2 x N horizontal block: with S the 2 x 2
    scatter matrix, the axis angle t solves tan 2t = 2 Sxy / (Sxx - Syy); written relative to psi_ref,
    heading = psi_ref + 0.5 atan2(sin 2(t - psi_ref), cos 2(t - psi_ref)), smooth in P and psi_ref.
    """
    o = ops_for(Pt)
    x, y = o.row(Pt, 0), o.row(Pt, 1)
    Sxx, Syy, Sxy = o.sum(x * x), o.sum(y * y), o.sum(x * y)
    c2, s2 = o.cos(2 * psi_ref), o.sin(2 * psi_ref)
    d = Sxx - Syy
    return psi_ref + 0.5 * o.atan2(2 * Sxy * c2 - d * s2, d * c2 + 2 * Sxy * s2)


def planar_eigen_ratio(Pt: np.ndarray) -> np.ndarray:
    """Ratio min/max (0 = a line, 1 = isotropic) of the eigenvalues of the 2 x 2 ground-plane scatter
    matrix of P~ (..., 3, N) (numpy): how well eq. 4's principal axis is defined. Shape (...)."""
    x, y = Pt[..., 0, :], Pt[..., 1, :]
    Sxx, Syy, Sxy = np.sum(x * x, -1), np.sum(y * y, -1), np.sum(x * y, -1)
    mean = 0.5 * (Sxx + Syy)
    rad = np.hypot(0.5 * (Sxx - Syy), Sxy)
    return np.where(mean + rad > 0.0, (mean - rad) / np.maximum(mean + rad, 1e-300), 1.0)


def head_direction(Pt):
    """Yaw of the direction from the CoM to the head link (link 0) in the ground plane."""
    o = ops_for(Pt)
    if o.sym:
        return ca.atan2(Pt[1, 0], Pt[0, 0])
    return np.arctan2(Pt[..., 1, 0], Pt[..., 0, 0])


def frame_coordinates(Pt, heading):
    """Eq. (5): P_bar = R_com^T P~ with R_com = Rz(heading) (levelled frame): rows (u, v, z)."""
    o = ops_for(Pt)
    c, s = o.b(o.cos(heading)), o.b(o.sin(heading))
    x, y, z = o.row(Pt, 0), o.row(Pt, 1), o.row(Pt, 2)
    if o.sym:
        return ca.vertcat(c * x + s * y, -s * x + c * y, z)
    out = np.empty(np.shape(Pt))
    out[..., 0, :] = c * x + s * y
    out[..., 1, :] = -s * x + c * y
    out[..., 2, :] = z
    return out


def rotation_com(heading):
    """R_com (3, 3) (numpy) with columns x^, y^ = z^ x x^, z^ = up, for a scalar heading."""
    c, s = np.cos(heading), np.sin(heading)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def smooth_max(v, tau):
    """Log-sum-exp over links: >= max(v), exceeds it by at most tau log N."""
    o = ops_for(v)
    m = o.max(v)
    if o.sym:
        return m + tau * ca.log(ca.sum2(ca.exp((v - m) / tau)))
    return m + tau * np.log(np.sum(np.exp((v - m[..., None]) / tau), axis=-1))


def smooth_min(v, tau):
    """Soft minimum over links: <= min(v)."""
    return -smooth_max(-v, tau)


def box_extents(Pbar, tau: float | None = None):
    """Eq. (6): (Delta (..., 3), box_center (..., 3)) from P_bar. tau None: the exact max/min (plant);
    tau > 0: log-sum-exp max and min (smooth over-approximation for the optimiser)."""
    o = ops_for(Pbar)
    if not o.sym and tau is None:
        Hi, Lo = Pbar.max(-1), Pbar.min(-1)
        return 0.5 * (Hi - Lo), 0.5 * (Hi + Lo)
    hi, lo = [], []
    for k in range(3):
        r = o.row(Pbar, k)
        if tau is None:
            hi.append(o.max(r))
            lo.append(o.min(r))
        else:
            hi.append(smooth_max(r, tau))
            lo.append(smooth_min(r, tau))
    Hi, Lo = o.stack(hi), o.stack(lo)
    return 0.5 * (Hi - Lo), 0.5 * (Hi + Lo)


#: Corner order of :func:`box_corners` (a cycle around the box, in its frame).
BOX_CORNER_SIGNS = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], float)


def box_corners(com, heading, half, center=None) -> np.ndarray:
    """The ground box of eq. (6) in the world: (..., 4, 2) corners (cycle order, BOX_CORNER_SIGNS) of the
    rectangle with half extents ``half`` (..., >= 2) about ``center`` (..., >= 2; box centre in the CoM
    frame, default 0), rotated by ``heading`` (...) and placed at ``com`` (..., >= 2). numpy; the
    leading dimensions broadcast."""
    com = np.asarray(com, float)[..., :2]
    half = np.asarray(half, float)[..., :2]
    loc = BOX_CORNER_SIGNS * half[..., None, :]
    if center is not None:
        loc = loc + np.asarray(center, float)[..., None, :2]
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    return com[..., None, :] + np.stack([c * loc[..., 0] - s * loc[..., 1], s * loc[..., 0] + c * loc[..., 1]], -1)


def body_box_corners(com, heading, Delta, center, radius: float) -> np.ndarray:
    """The box the corridor must hold, (..., 4, 2): eq. (6)'s box of the link origins (half extents
    ``Delta`` (..., >= 2), centre ``center`` or None) grown by the link ``radius`` on every side (the links
    have a cross-section). The closed loop's and the replay's ``corridor_violation_max_m`` both use it."""
    return box_corners(com, heading, np.asarray(Delta, float)[..., :2] + radius, center)


def contact_signal(Pbar, epsilon: float):
    """Eq. (7), exact: C_i = P_bar_z,i <= min_j P_bar_z,j + epsilon. numpy (..., 3, N) -> (..., N) bool."""
    z = Pbar[..., 2, :]
    return z <= np.min(z, axis=-1, keepdims=True) + epsilon


def link_half_sizes(desc: RobotDescription, shape: str = "box", clearance_m: float = 0.0) -> np.ndarray:
    """(N, 3) half sizes of each link's collision geometry in its own frame, as the MuJoCo model
    builds it (cobra_cli/sim/mjcf.py, copied here so that the ROM does not import the simulator): the
    link spans joint to joint (span = mean of the neighbouring spacings, the end links one spacing).
    box: (span/2 - clearance/2, r, r), a flat-bottomed 2r x 2r box centred on the origin; capsule:
    (span/2, r, r), a capsule of radius r whose straight part spans the link."""
    sp = np.asarray(desc.spacing, dtype=float)
    span = np.concatenate([[sp[0]], 0.5 * (sp[1:] + sp[:-1]), [sp[-1]]])
    r = float(desc.radius)
    hx = 0.5 * (span - clearance_m) if shape == "box" else 0.5 * span
    return np.column_stack([hx, np.full_like(span, r), np.full_like(span, r)])


def link_geom_offsets(desc: RobotDescription) -> np.ndarray:
    """(N,) position of each link geom's centre along the link's x axis, m: midway between its two
    joints (0 for equal spacings; cobra_cli/sim/mjcf.py places the geoms the same way)."""
    sp = np.asarray(desc.spacing, dtype=float)
    front = np.concatenate([[sp[0]], sp]) / 2.0
    back = np.concatenate([sp, [sp[-1]]]) / 2.0
    return 0.5 * (front - back)


def link_low_points(P_links: np.ndarray, R_links: np.ndarray, half_sizes: np.ndarray, shape: str = "box",
                    offsets: np.ndarray | None = None) -> np.ndarray:
    """Height of the lowest surface point of each link (numpy). P_links (..., 3, N) origins, R_links
    (..., N, 3, 3) orientations (columns: the link axes in the world), half_sizes (N, 3)
    (:func:`link_half_sizes`), offsets (N,) geom centres along the link axis
    (:func:`link_geom_offsets`, default 0) -> (..., N). box: z_c - sum_k h_k |R_zk| (its lowest
    corner); capsule: z_c - h_x |R_zx| - r (its lower end cap); z_c = z + offset R_zx."""
    z = np.asarray(P_links, dtype=float)[..., 2, :]
    Rz = np.asarray(R_links, dtype=float)[..., 2, :]  # (..., N, 3): world-z components of the link axes
    h = np.asarray(half_sizes, dtype=float)
    if offsets is not None:
        z = z + np.asarray(offsets, dtype=float) * Rz[..., 0]
    if shape == "box":
        return z - np.sum(h * np.abs(Rz), axis=-1)
    return z - h[:, 0] * np.abs(Rz[..., 0]) - h[:, 1]


def contact_signal_low_points(z_low: np.ndarray, epsilon: float) -> np.ndarray:
    """Eq. (7) applied to the links' lowest surface points instead of their origins (not the paper's
    form, which tests link positions): C_i = z_low,i <= min_j z_low,j + epsilon. (..., N) -> bool.

    A flat-bottomed link touches the ground with a corner or an edge while its origin (between its
    joints) can be higher than another link's origin; its lowest point is not. Measured against MuJoCo
    (`cobra validate-rom`), where the geometry is exact, epsilon need only absorb the stiff contact's
    penetration (~0.1 mm): see configs/rom.yaml ``contact_estimate``."""
    z = np.asarray(z_low, dtype=float)
    return z <= np.min(z, axis=-1, keepdims=True) + epsilon


def contact_weights(Pbar, epsilon: float, width: float, tau: float):
    """Smooth eq. (7) for the optimiser: w_i = sigmoid((softmin_j z_j + epsilon - z_i) / width), in
    (0, 1); numpy (..., N) or CasADi 1 x N."""
    o = ops_for(Pbar)
    z = o.row(Pbar, 2)
    zmin = o.b(smooth_min(z, tau))
    return 1.0 / (1.0 + o.exp(-(zmin + epsilon - z) / width))


# ---- the numpy ROM -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ROMState:
    """ROM state {P_com, R_com, Delta, C} of one sample.

    P_com (3,) m; R_com (3, 3) columns x^ (toward the head), y^, z^ (up); Delta (3,) box half
    extents along x^, y^, z^ (eq. 6); C (N,) bool contacts (eq. 7); heading: yaw of x^ (rad, continuous
    with the previous frame if one was given); box_center (3,): box centre in CoM-frame coordinates.
    """

    P_com: np.ndarray
    R_com: np.ndarray
    Delta: np.ndarray
    C: np.ndarray
    heading: float
    box_center: np.ndarray


def rom_from_points(
    P_links: np.ndarray,
    masses: np.ndarray,
    epsilon: float = 0.015,
    prev: ROMState | float | None = None,
    hold_ratio: float = ROMSettings.heading_hold_ratio,
) -> ROMState:
    """Eqs. (2)-(7) for one sample: P_links (3, N) -> ROMState. ``prev``: the previous ROMState (or its
    heading) for the continuity rule; None: x^ points from the CoM toward the head. A nearly round
    ground projection (:func:`planar_eigen_ratio` > ``hold_ratio``) keeps the reference heading."""
    Pt, c = relative_positions(np.asarray(P_links, dtype=float), masses)
    ref = head_direction(Pt) if prev is None else (prev.heading if isinstance(prev, ROMState) else prev)
    if prev is not None and float(planar_eigen_ratio(Pt)) > hold_ratio:
        h = float(ref)
    else:
        h = float(heading_angle(Pt, float(ref)))
    Pbar = frame_coordinates(Pt, h)
    D, bc = box_extents(Pbar)
    return ROMState(P_com=c, R_com=rotation_com(h), Delta=D, C=contact_signal(Pbar, epsilon), heading=h, box_center=bc)


@dataclass(frozen=True)
class ROMTrajectory:
    """ROM over T samples: P_com (T, 3), heading (T,), Delta (T, 3), box_center (T, 3), C (T, N) bool."""

    P_com: np.ndarray
    heading: np.ndarray
    Delta: np.ndarray
    box_center: np.ndarray
    C: np.ndarray


def rom_batch(
    P: np.ndarray,
    masses: np.ndarray,
    epsilon: float = 0.015,
    heading0: float | None = None,
    hold_ratio: float = ROMSettings.heading_hold_ratio,
) -> ROMTrajectory:
    """Eqs. (2)-(7) for a time series P (T, 3, N), with the continuity rule along time: each heading is
    the axis sense nearest to the previous one (first sample: nearest to ``heading0`` or, if None, to
    the head direction). Samples whose ground projection is nearly round (:func:`planar_eigen_ratio`
    > ``hold_ratio``) keep the previous heading (the first sample: the reference one)."""
    P = np.asarray(P, dtype=float)
    Pt, c = relative_positions(P, masses)
    x, y = Pt[:, 0, :], Pt[:, 1, :]
    Sxx, Syy, Sxy = np.sum(x * x, -1), np.sum(y * y, -1), np.sum(x * y, -1)
    two_t = np.arctan2(2 * Sxy, Sxx - Syy)  # 2 x axis angle, defined modulo 2 pi
    ref = float(head_direction(Pt[0])) if heading0 is None else float(heading0)
    hold = planar_eigen_ratio(Pt) > hold_ratio
    if np.any(hold):  # forward-fill the axis of the last well-defined sample
        last = np.maximum.accumulate(np.where(hold, -1, np.arange(len(two_t))))
        two_t = np.where(last >= 0, two_t[np.maximum(last, 0)], 2.0 * ref)
    d = np.diff(two_t)
    two_t = two_t[0] + np.concatenate([[0.0], np.cumsum(d - 2 * np.pi * np.round(d / (2 * np.pi)))])  # unwrap:
    # continuity, successive axes differ by less than 90 degrees
    first = ref if hold[0] else float(heading_angle(Pt[0], ref))
    h = 0.5 * two_t + (first - 0.5 * two_t[0])
    Pbar = frame_coordinates(Pt, h)
    D, bc = box_extents(Pbar)
    return ROMTrajectory(P_com=c, heading=h, Delta=D, box_center=bc, C=contact_signal(Pbar, epsilon))


class ReducedOrderModel:
    """X_b -> ROMState for one robot: FK (eq. 1, compiled CasADi) followed by eqs. (2)-(7)."""

    def __init__(self, desc: RobotDescription, settings: ROMSettings | None = None, kin: Kinematics | None = None):
        self.desc = desc
        self.settings = settings or ROMSettings()
        self.kin = kin or Kinematics(desc)

    @cached_property
    def masses(self) -> np.ndarray:
        return np.asarray(self.desc.mass, dtype=float)

    def evaluate(self, X_b: np.ndarray, prev: ROMState | float | None = None) -> ROMState:
        """X_b (6 + n_joints,) -> ROMState."""
        return rom_from_points(self.kin.fk(X_b), self.masses, self.settings.epsilon_m, prev,
                               self.settings.heading_hold_ratio)

    def from_points(self, P_links: np.ndarray, prev: ROMState | float | None = None) -> ROMState:
        return rom_from_points(P_links, self.masses, self.settings.epsilon_m, prev, self.settings.heading_hold_ratio)

    def batch(self, P: np.ndarray, heading0: float | None = None) -> ROMTrajectory:
        return rom_batch(P, self.masses, self.settings.epsilon_m, heading0, self.settings.heading_hold_ratio)
