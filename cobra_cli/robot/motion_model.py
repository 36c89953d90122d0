"""The robot's one kinematic motion model with a smoothness parameter s per non-smooth piece (exact at s = 0).

Written once over numpy and CasADi (dispatch on :func:`cobra_cli.robot.rom.is_casadi`, as rom.py and
kinematics.py are). Each piece is the exact operation at s = 0 and a smooth one for s > 0:

  contact weight (eq. 7)   step(zmin + eps - z_i)       -> sigmoid of width ``contact_m``
  lowest link (eq. 7 base) min_j z_j                    -> softmin of temperature ``lowest_m``
  box extent (eq. 6)       max / min over links         -> log-sum-exp of temperature ``box_m``
  ground plane, rule hull  the plane below all links that is highest at the CoM (an LP: the lower
                           convex hull's facet under the CoM, motion.py's GroundRule) -> the same LP
                           with a log barrier of weight ``ground_m`` (:func:`ground_plane`)
  ground plane, rule plane a least-squares plane refitted with weights favouring the lowest links
                           (:func:`ground_plane_ls`): smooth in the shape, the same in both forms

Two ground rules (configs/nmpc.yaml ``model.ground_rule``) share every other piece here; the rule
``plane`` is smooth as it stands (its exact form differs from its smooth one only in the contacts,
lowest link and box), the rule ``hull`` is exact at ``ground_m`` = 0.

The NMPC evaluates the smooth form (configs/nmpc.yaml ``model``) symbolically; the plants and replay
engines evaluate the exact form, which for the ground plane is the numpy candidate search of
robot/motion.py (GroundRule, with its pre-levelling history and rolling contact points): s = 0 of
:func:`ground_plane` is that solve, and ``tests/robot/test_motion_model.py`` checks that the barrier
plane converges to the exact LP facet as s -> 0.

Barrier ground plane. With the links at (x_i, y_i, z_i) in the head frame and the CoM's ground
projection (cx, cy) (the mass-weighted mean, inside the links' hull, so the LP is bounded), maximise
a cx + b cy + c + s sum_i w_i log(z_i - a x_i - b y_i - c) - s k (a^2 + b^2) / 2 over the plane
z = a x + b y + c, with w_i = N m_i / M the links' masses (mean 1, so that a straight body's plane is
level). The small slope prior k (``ground_prior``, scaled by s so that it vanishes at s = 0)
keeps the slopes defined where the links do not determine them (a straight body, a body bent only in
pitch: no cross slope). The objective divided by s is self-concordant, so the damped Newton step
1 / (1 + lambda) (lambda the Newton decrement) never leaves the feasible set; a fixed number of such
steps (``ground_newton_steps``), unrolled, is a smooth function of the shape that CasADi
differentiates. Warm start: the least-squares plane's slopes, lowered below every link (softmin).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cobra_cli.robot import rom
from cobra_cli.robot.rom import is_casadi


@dataclass(frozen=True)
class Smoothing:
    """Smoothness of each non-smooth piece (m); 0 = the exact operation."""

    contact_m: float = 0.0
    lowest_m: float = 0.0
    box_m: float = 0.0
    ground_m: float = 0.0


# ---- scalar pieces -----------------------------------------------------------------------------------


def soft_min(z, tau: float):
    """min over links (tau = 0) or the softmin of temperature tau (<= min). numpy (..., N) -> (...);
    CasADi 1 x N (or N x 1) -> scalar."""
    if is_casadi(z):
        if tau <= 0:
            return ca.mmin(z)
        return rom.smooth_min(z if z.shape[0] == 1 else z.T, tau)  # log-sum-exp about the min
    z = np.asarray(z, float)
    m = z.min(-1)
    if tau <= 0:
        return m
    return m - tau * np.log(np.exp(-(z - m[..., None]) / tau).sum(-1))


def soft_step(x, width: float):
    """Heaviside step 1[x >= 0] (width = 0) or the sigmoid 1 / (1 + exp(-x / width)) (numpy: written with tanh,
    which cannot overflow; CasADi: as robot/rom.py writes it, so the plane rule keeps its numbers)."""
    if is_casadi(x):
        return ca.if_else(x >= 0, 1.0, 0.0) if width <= 0 else 1.0 / (1.0 + ca.exp(-x / width))
    x = np.asarray(x, float)
    return (x >= 0).astype(float) if width <= 0 else 0.5 + 0.5 * np.tanh(0.5 * x / width)  # no overflow


def contact_weights(z, epsilon: float, sm: Smoothing):
    """Eq. (7): w_i = step(lowest + epsilon - z_i) of the levelled heights z (numpy (..., N), CasADi 1 x N)."""
    lo = soft_min(z, sm.lowest_m)
    if not is_casadi(z):
        lo = np.asarray(lo)[..., None]
    return soft_step(lo + epsilon - z, sm.contact_m)


# ---- ground plane ------------------------------------------------------------------------------------


def _solve3(h, g):
    """Solve the symmetric 3 x 3 system [[h0, h1, h2], [h1, h3, h4], [h2, h4, h5]] d = g by Cramer's rule
    (elementwise: numpy arrays or CasADi scalars)."""
    h0, h1, h2, h3, h4, h5 = h
    c00, c01, c02 = h3 * h5 - h4 * h4, h2 * h4 - h1 * h5, h1 * h4 - h2 * h3
    c11, c12, c22 = h0 * h5 - h2 * h2, h1 * h2 - h0 * h4, h0 * h3 - h1 * h1
    det = h0 * c00 + h1 * c01 + h2 * c02
    g0, g1, g2 = g
    return ((c00 * g0 + c01 * g1 + c02 * g2) / det, (c01 * g0 + c11 * g1 + c12 * g2) / det,
            (c02 * g0 + c12 * g1 + c22 * g2) / det)


def ground_plane(P, masses, s: float, prior: float = 1.0, steps: int = 12):
    """The plane z = a x + b y + c below all links P that is highest at their CoM (module docstring),
    with the log barrier of weight s (m) > 0. numpy P (..., 3, N) -> (a, b, c) arrays (...); CasADi
    3 x N -> three scalars. s = 0 is the exact LP: :func:`ground_plane_exact` (numpy)."""
    if s <= 0:
        if is_casadi(P):
            raise ValueError("ground_plane: the exact plane (s = 0) is numpy's (robot/motion.py GroundRule)")
        return ground_plane_exact(P, masses)
    sym = is_casadi(P)
    m = np.asarray(masses, float) / float(np.sum(masses))
    if sym:
        x, y, z = P[0, :], P[1, :], P[2, :]
        S = ca.sum2
        cx, cy = S(ca.DM(m).T * x), S(ca.DM(m).T * y)
        sqrt = ca.sqrt
        n = P.shape[1]
    else:
        P = np.asarray(P, float)
        x, y, z = P[..., 0, :], P[..., 1, :], P[..., 2, :]

        def S(v):
            return v.sum(-1)

        cx, cy = x @ m, y @ m
        sqrt = np.sqrt
        n = P.shape[-1]

    def col(v):
        return v if sym else v[..., None]

    # warm start: the least-squares plane's slopes (regularised), lowered below every link
    mx, my, mz = S(x) / n, S(y) / n, S(z) / n
    dx, dy, dz = x - col(mx), y - col(my), z - col(mz)
    lam = 1e-3
    Sxx, Syy, Sxy = S(dx * dx) / n + lam, S(dy * dy) / n + lam, S(dx * dy) / n
    Sxz, Syz = S(dx * dz) / n, S(dy * dz) / n
    det = Sxx * Syy - Sxy * Sxy
    a, b = (Syy * Sxz - Sxy * Syz) / det, (Sxx * Syz - Sxy * Sxz) / det
    c = soft_min(z - col(a) * x - col(b) * y, s) - s
    k = prior
    # each link's barrier weighted by its mass (mean 1): a straight body's plane is then level (with equal
    # weights the barrier's optimum tilts it toward the heavier head)
    wm = ca.DM(n * m).T if sym else n * m
    for _ in range(steps):
        u = 1.0 / (z - col(a) * x - col(b) * y - col(c))
        u2 = wm * u * u
        u = wm * u
        # gradient and Hessian of F = -(a cx + b cy + c) / s - sum w log r + k (a^2 + b^2) / 2, minimised
        g = (-cx / s + S(u * x) + k * a, -cy / s + S(u * y) + k * b, -1.0 / s + S(u))
        h = (S(u2 * x * x) + k, S(u2 * x * y), S(u2 * x), S(u2 * y * y) + k, S(u2 * y), S(u2))
        d = _solve3(h, g)
        lam2 = g[0] * d[0] + g[1] * d[1] + g[2] * d[2]  # the Newton decrement squared (>= 0)
        t = 1.0 / (1.0 + sqrt(lam2 + 1e-300))  # self-concordant: this step stays feasible
        a, b, c = a - t * d[0], b - t * d[1], c - t * d[2]
    return a, b, c


def ground_plane_exact(P: np.ndarray, masses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact LP (numpy, a reference): among the planes through three links, through a pair with
    no cross slope, or horizontal through one link, that lie below all links (1e-9 m), the highest at
    the CoM's ground projection. P (..., 3, N) -> (a, b, c) arrays (...)."""
    from itertools import combinations

    P = np.asarray(P, float)
    lead = P.shape[:-2]
    P = P.reshape((-1,) + P.shape[-2:])
    m = np.asarray(masses, float) / float(np.sum(masses))
    N = P.shape[-1]
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    cx, cy = x @ m, y @ m
    planes = []
    for i in range(N):  # horizontal through one link
        planes.append((np.zeros(len(P)), np.zeros(len(P)), z[:, i]))
    for i, j in combinations(range(N), 2):  # through a pair, no slope across it
        ux, uy, uz = x[:, j] - x[:, i], y[:, j] - y[:, i], z[:, j] - z[:, i]
        L2 = ux * ux + uy * uy + 1e-300
        a, b = uz * ux / L2, uz * uy / L2
        planes.append((a, b, z[:, i] - a * x[:, i] - b * y[:, i]))
    for i, j, k in combinations(range(N), 3):
        ux, uy, uz = x[:, j] - x[:, i], y[:, j] - y[:, i], z[:, j] - z[:, i]
        vx, vy, vz = x[:, k] - x[:, i], y[:, k] - y[:, i], z[:, k] - z[:, i]
        nz = ux * vy - uy * vx
        ok = np.abs(nz) > 1e-9
        nzs = np.where(ok, nz, 1.0)
        a = np.where(ok, -(uy * vz - uz * vy) / nzs, np.nan)
        b = np.where(ok, -(uz * vx - ux * vz) / nzs, np.nan)
        planes.append((a, b, z[:, i] - a * x[:, i] - b * y[:, i]))
    A = np.stack([p[0] for p in planes], 1)  # (T, K)
    B = np.stack([p[1] for p in planes], 1)
    C = np.stack([p[2] for p in planes], 1)
    under = z[:, None, :] - (A[..., None] * x[:, None, :] + B[..., None] * y[:, None, :] + C[..., None])
    feas = np.nan_to_num(under.min(-1), nan=-np.inf) >= -1e-9
    val = np.where(feas, A * cx[:, None] + B * cy[:, None] + C, -np.inf)
    # ties (a pair or single inside a facet's plane): the least tilted of the highest
    best = np.nanargmax(val - 1e-12 * np.nan_to_num(A * A + B * B), 1)
    r = np.arange(len(P))
    return tuple(v[r, best].reshape(lead) for v in (A, B, C))


def _plane_slopes_ls(P, w, lam: float, prior):
    """Weighted LS plane z = alpha x + beta y + c through P (CasADi 3 x N, weights w N x 1; numpy
    (..., 3, N), w (..., N)), slopes regularised toward ``prior`` (lam in m^2 per unit slope^2).
    Returns (alpha, beta)."""
    if is_casadi(P):
        W = ca.sum1(w)
        mx, my, mz = ca.dot(w, P[0, :].T) / W, ca.dot(w, P[1, :].T) / W, ca.dot(w, P[2, :].T) / W
        dx, dy, dz = P[0, :].T - mx, P[1, :].T - my, P[2, :].T - mz

        def S(v):
            return ca.dot(w, v) / W
    else:
        P, w = np.asarray(P, float), np.asarray(w, float)
        W = w.sum(-1)
        m = [(w * P[..., k, :]).sum(-1) / W for k in range(3)]
        dx, dy, dz = (P[..., k, :] - m[k][..., None] for k in range(3))

        def S(v):
            return (w * v).sum(-1) / W
    Sxx, Syy, Sxy = S(dx * dx) + lam, S(dy * dy) + lam, S(dx * dy)
    Sxz, Syz = S(dx * dz) + lam * prior[0], S(dy * dz) + lam * prior[1]
    det = Sxx * Syy - Sxy * Sxy
    return (Syy * Sxz - Sxy * Syz) / det, (Sxx * Syz - Sxy * Sxz) / det


def ground_plane_ls(P, lowness_m: float, lam: float = 1e-3):
    """Ground rule ``plane``: the slopes (alpha, beta) of a least-squares plane through the links P (head
    frame; CasADi 3 x N, numpy (..., 3, N)), refitted once with weights exp(-(h_i - softmin h) / lowness_m)
    of the links' heights h above the first fit, which favour the lowest links: the body then rests on
    its lowest front and back links (a pitch wave on several troughs), and the plane stays defined for a
    straight body or one bent only in pitch (slopes regularised by lam toward the first fit's)."""
    if is_casadi(P):
        n = P.shape[1]
        a1, b1 = _plane_slopes_ls(P, ca.DM.ones(n), lam, (0, 0))
        h = P[2, :].T - a1 * P[0, :].T - b1 * P[1, :].T
        lo = -lowness_m * ca.log(ca.sum1(ca.exp(-h / lowness_m)))  # softmin (h is centimetres: no overflow)
        w2 = ca.exp(-(h - lo) / lowness_m)
        return _plane_slopes_ls(P, w2, lam, ca.vertcat(a1, b1))
    P = np.asarray(P, float)
    a1, b1 = _plane_slopes_ls(P, np.ones(P.shape[:-2] + P.shape[-1:]), lam, (0.0, 0.0))
    h = P[..., 2, :] - a1[..., None] * P[..., 0, :] - b1[..., None] * P[..., 1, :]
    lo = -lowness_m * np.log(np.exp(-h / lowness_m).sum(-1))
    w2 = np.exp(-(h - lo[..., None]) / lowness_m)
    return _plane_slopes_ls(P, w2, lam, (a1, b1))


def rodrigues_to_up(alpha, beta):
    """Rotation taking the normal of z = alpha x + beta y + c, n ~ (-alpha, -beta, 1), onto +z (Rodrigues,
    smooth near identity; ground rule ``plane``). CasADi scalars -> 3 x 3; numpy (...) -> (..., 3, 3)."""
    if is_casadi(alpha) or is_casadi(beta):
        nrm = ca.sqrt(alpha**2 + beta**2 + 1)
        n = ca.vertcat(-alpha, -beta, 1) / nrm
        v = ca.vertcat(n[1], -n[0], 0)  # n x z
        c = n[2]
        K = ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))
        return ca.DM.eye(3) + K + (K @ K) / (1 + c)
    alpha, beta = np.asarray(alpha, float), np.asarray(beta, float)
    nrm = np.sqrt(alpha**2 + beta**2 + 1)
    n0, n1, c = -alpha / nrm, -beta / nrm, 1 / nrm
    K = np.zeros(alpha.shape + (3, 3))
    K[..., 0, 2], K[..., 1, 2], K[..., 2, 0], K[..., 2, 1] = -n0, -n1, n0, n1  # v = (n1, -n0, 0)
    return np.eye(3) + K + (K @ K) / (1 + c)[..., None, None]


def rot_to_up(n):
    """Rotation R = Ry(beta) Rx(alpha) taking the normal n (n_z > 0) onto +z: numpy (..., 3) -> (..., 3, 3),
    CasADi 3-vector -> 3 x 3. With n normalised, h = sqrt(ny^2 + nz^2):
    R = [[h, -nx ny / h, -nx nz / h], [0, nz / h, -ny / h], n^T] (robot/motion.py levels with the same)."""
    if is_casadi(n):
        n = n / ca.norm_2(n)
        nx, ny, nz = n[0], n[1], n[2]
        h = ca.sqrt(ny * ny + nz * nz)
        return ca.vertcat(ca.horzcat(h, -nx * ny / h, -nx * nz / h), ca.horzcat(0, nz / h, -ny / h),
                          ca.horzcat(nx, ny, nz))
    n = np.asarray(n, float)
    n = n / np.sqrt((n * n).sum(-1))[..., None]
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    h = np.maximum(np.sqrt(ny * ny + nz * nz), 1e-12)
    R = np.zeros(n.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = h, -nx * ny / h, -nx * nz / h
    R[..., 1, 1], R[..., 1, 2] = nz / h, -ny / h
    R[..., 2, :] = n
    return R


def level_rotation(P, masses, s: float, prior: float = 1.0, steps: int = 12, passes: int = 1):
    """The rotation resting the shape P (head frame) on its ground plane (:func:`ground_plane`). With
    ``passes`` > 1 the plane is found again in the levelled frame and the rotations composed (the CoM's
    ground projection moves with a large tilt; robot/motion.py's GroundRule searches again the same way)."""
    sym = is_casadi(P)
    R = None
    Q = P
    for _ in range(passes):
        a, b, _ = ground_plane(Q, masses, s, prior, steps)
        if sym:
            Rk = rot_to_up(ca.vertcat(-a, -b, 1))
        else:
            Rk = rot_to_up(np.stack([-a, -b, np.ones_like(a)], -1))
        R = Rk if R is None else Rk @ R
        Q = R @ P
    return R
