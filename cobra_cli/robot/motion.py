"""Kinematic motion model (paper section "Kinematic Motion Model", eq. 9): no-slip of the contact links.

Planar form, velocity level
---------------------------
Eq. (9) constrains only the x and y velocities of the contact links. With all six base velocities
unknown, vz, wx and wy are then unobservable and least squares blows up (NOTES); so the unknowns here
are the planar base twist (vx, vy, wz), and height, roll and pitch come from the ground: on flat
ground they are a function of the shape q alone (the ground-plane rule below). Velocity level is
enough: the paper's acceleration rows are the time derivative of its velocity rows, so solving the
velocity rows at every step and integrating gives the same trajectory without a second solve.

Core (generic over numpy and CasADi, :func:`planar_twist`): for links i with positions p_i, velocities
pdot_i caused by the joints alone (base held) and weights w_i (C_i in the plant), solve

    min  sum_i w_i | v + wz e_z x (p_i - o) + pdot_i |_xy^2 + lam_t |v|^2 + lam_r wz^2

about the weighted contact centroid o, where the normal equations are diagonal:
v_o = -sum w pdot / (sum w + lam_t), wz = -sum w (r x pdot)_z / (sum w |r|^2 + lam_r), r = p - o.
Zero contacts give (0, 0, 0) (hold) and one contact gives no spin, never NaN.

Ground-plane rule (numpy plant, exact)
--------------------------------------
On flat ground the body rests on the facet of the lower convex hull of its links that lies under
its CoM: the plane below all links that is highest at the CoM (an LP; its dual is "the triangle of
links around the CoM with the lowest interpolated height", so the support is one link, a pair or a
triple). Quasi-static: the body starts from its previous up direction (pre-levelling, the one
sequential step, :meth:`GroundRule.prelevel_normals`) and tips onto the nearest facet. Candidates are
the single links, pairs and triples among the ``support_candidates`` lowest links in that frame; a
candidate is accepted if no link is more than ``support_tolerance_m`` below its plane and the CoM's
ground projection lies inside its triangle, or within ``support_margin_m`` (the capsule radius) of a
pair or single; among the accepted, the least tilted wins. Where none is accepted, or the tilt
exceeds ``support_recheck_tilt_deg`` (the CoM's projection then moves relative to the support), the
search is repeated in the new frame (among all links if the lowest do not hold it). Checked on 400
random shapes: the CoM is always over the support (tests). This tilts a pitch wave onto its lowest
front and back links, so that a travelling pitch wave propels (NOTES: without it, it only rocks),
and stays defined for a straight or pitch-only body (pairs with no cross slope). The levelled shape
G(q) then gives the contacts (eq. 7) and the planar no-slip solve.

Contact point (``contact_point``, default "roll"): a capsule turning about its own long axis rolls
on its circular cross-section, so its no-slip point is its lowest point, not its centre (NOTES: a
link-centre model predicts almost nothing for arc rolling). "capsule": the lower-end-cap pivot.
"box" (an addition for the flat-bottomed MuJoCo box links, not in the paper, whose eq. 9 holds the
link positions still): a box link pivots about an edge or corner instead of rolling, so the no-slip
points are the box corners of each contact link within ``box_corner_tolerance_m`` of its lowest
corner (material points, one least-squares row each). Measured against MuJoCo (`cobra validate-rom`,
sidewind-left 10 s, box links; median relative CoM error over 0.1 s / whole-run open loop):
origin 0.27 / 0.13, roll 0.31 / 0.14, capsule 0.32 / 0.26, box 0.35 / 0.23; roll gait, open loop:
roll 0.12, capsule 0.06, origin 0.99, box 0.23 (configs/rom.yaml has the table for capsule links too).

Ground points (``ground_points``, default "origin"): the ground rule below rests the body on its
link origins (round links, the lowest origin at the link radius) or, with "box", on each box link's
lowest corner (closer to MuJoCo's box-link body: link heights 1.3 vs 7.5 mm RMS, tilt 1 vs 4 deg,
but not a better prediction; configs/rom.yaml).

Because contacts and tilt depend on q (and the ground rule's up history) alone on flat ground, the
body-frame increment of each step is a function of (q_k, q_k+1): an open-loop run is evaluated
vectorised over time and only the planar poses are composed sequentially (cheap). The plant
integrates at the displacement level: the velocities of one step are the exact differences of the
levelled shapes (they include the change of tilt), and the planar increment is applied as an exact
rotation about the contact centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from itertools import combinations

import casadi as ca
import numpy as np

from cobra_cli.robot.cpg import CPG, CPGParams, CPGSettings, JointTrajectory
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.kinematics import Kinematics
from cobra_cli.robot.rom import ROMSettings, ROMTrajectory, is_casadi, rom_batch

# ---- eq. (9), generic core ---------------------------------------------------------------------------


def planar_twist_about(P, Pdot_q, w, lam_t: float = 1e-6, lam_r: float = 1e-4):
    """Eq. (9), planar damped weighted least squares about the weighted contact centroid o.

    numpy: P, Pdot_q (..., 3, N), w (..., N) -> (v_o (..., 2), wz (...,), o (..., 2)).
    CasADi: P, Pdot_q 3 x N, w 1 x N -> (v_o 2 x 1, wz, o 2 x 1).
    """
    if is_casadi(P) or is_casadi(Pdot_q) or is_casadi(w):
        W = ca.sum2(w)
        Wd = W + 1e-12
        ox, oy = ca.sum2(w * P[0, :]) / Wd, ca.sum2(w * P[1, :]) / Wd
        rx, ry = P[0, :] - ox, P[1, :] - oy
        bx, by = Pdot_q[0, :], Pdot_q[1, :]
        vx = -ca.sum2(w * bx) / (W + lam_t)
        vy = -ca.sum2(w * by) / (W + lam_t)
        wz = -ca.sum2(w * (rx * by - ry * bx)) / (ca.sum2(w * (rx * rx + ry * ry)) + lam_r)
        return ca.vertcat(vx, vy), wz, ca.vertcat(ox, oy)
    P, V, w = np.asarray(P, float), np.asarray(Pdot_q, float), np.asarray(w, float)
    W = w.sum(-1)
    Wd = W + 1e-12
    ox, oy = (w * P[..., 0, :]).sum(-1) / Wd, (w * P[..., 1, :]).sum(-1) / Wd
    rx, ry = P[..., 0, :] - ox[..., None], P[..., 1, :] - oy[..., None]
    bx, by = V[..., 0, :], V[..., 1, :]
    v = np.empty(W.shape + (2,))
    v[..., 0] = -(w * bx).sum(-1) / (W + lam_t)
    v[..., 1] = -(w * by).sum(-1) / (W + lam_t)
    wz = -(w * (rx * by - ry * bx)).sum(-1) / ((w * (rx * rx + ry * ry)).sum(-1) + lam_r)
    o = np.empty_like(v)
    o[..., 0], o[..., 1] = ox, oy
    return v, wz, o


def planar_twist(P_links, Pdot_q, w, lam_t: float = 1e-6, lam_r: float = 1e-4):
    """Eq. (9): base twist (vx, vy, wz) of the head link (link 0 = the base frame's origin p_b).

    P_links (3, N) world positions, Pdot_q (3, N) link velocities caused by q' alone with the base
    still, w (N,) contact weights (C in the plant, smooth weights in the optimiser). numpy -> (3,) array,
    CasADi -> 3 x 1. Generic: the same formula serves both.
    """
    v, wz, o = planar_twist_about(P_links, Pdot_q, w, lam_t, lam_r)
    if is_casadi(v):
        return ca.vertcat(v[0] - wz * (P_links[1, 0] - o[1]), v[1] + wz * (P_links[0, 0] - o[0]), wz)
    P = np.asarray(P_links, float)
    vx = v[..., 0] - wz * (P[..., 1, 0] - o[..., 1])
    vy = v[..., 1] + wz * (P[..., 0, 0] - o[..., 0])
    return np.stack([vx, vy, wz], -1)


# ---- ground-plane rule (numpy) ---------------------------------------------------------------------


def _rot_to_up(n: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) R = Ry(beta) Rx(alpha) taking the normals n (T, 3) (n_z > 0) onto +z.

    With n normalised and h = sqrt(ny^2 + nz^2): R = [[h, -nx ny/h, -nx nz/h], [0, nz/h, -ny/h], n^T]."""
    n = n / np.sqrt((n * n).sum(-1))[:, None]
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    h = np.maximum(np.sqrt(ny * ny + nz * nz), 1e-12)
    R = np.zeros((n.shape[0], 3, 3))
    R[:, 0, 0] = h
    R[:, 0, 1] = -nx * ny / h
    R[:, 0, 2] = -nx * nz / h
    R[:, 1, 1] = nz / h
    R[:, 1, 2] = -ny / h
    R[:, 2, :] = n
    return R


class GroundRule:
    """Exact flat-ground support of a shape (module docstring), vectorised over samples.

    Every candidate support is written as a triangle (i, j, k) of the lowest M links: a triple, a pair
    (i, j, j) whose plane has no cross slope (third vertex: virtual, perpendicular to the pair at the
    same height), or a single link (i, i, i) with a horizontal plane."""

    def __init__(self, desc: RobotDescription, settings: ROMSettings):
        self.desc = desc
        self.s = settings
        self.passes = settings.support_passes
        self.box_passes = 4  # ground_points box: at most this many re-searches as the lowest corners change
        self.m = np.asarray(desc.mass, float) / desc.total_mass
        self.sets = [self._candidates(min(settings.support_candidates, desc.n_links)), self._candidates(desc.n_links)]
        self._cos_recheck = float(np.cos(np.radians(settings.support_recheck_tilt_deg)))

    @staticmethod
    def _candidates(M: int) -> dict:
        """Candidate supports among M links as selection matrices: with L (.., 3, M) the lowest links,
        L @ Sa is each candidate's first vertex and L @ Du, L @ Dv its two edge vectors (zero where the
        vertex is virtual: singles and pairs get e_x, e_y or the pair's perpendicular instead)."""
        sup = [(i, i, i) for i in range(M)]
        sup += [(i, j, j) for i, j in combinations(range(M), 2)]
        sup += list(combinations(range(M), 3))
        n1, n2 = M, M * (M - 1) // 2
        K = len(sup)
        kind = np.array([0] * n1 + [1] * n2 + [2] * (K - n1 - n2))
        Sa, Du, Dv = np.zeros((M, K)), np.zeros((M, K)), np.zeros((M, K))
        for k, (i, j, m) in enumerate(sup):
            Sa[i, k] = 1.0
            if kind[k] >= 1:
                Du[j, k] += 1.0
                Du[i, k] -= 1.0
            if kind[k] == 2:
                Dv[m, k] += 1.0
                Dv[i, k] -= 1.0
        Eu = np.zeros((3, K))
        Eu[0, kind == 0] = 1.0  # singles: u = e_x, v = e_y (horizontal plane)
        Ev = np.zeros((3, K))
        Ev[1, kind == 0] = 1.0
        return {"M": M, "Sa": Sa, "Du": Du, "Dv": Dv, "Eu": Eu, "Ev": Ev,
                "single": (kind == 0).astype(float), "pair": (kind == 1).astype(float), "triple": kind == 2}

    def support_normal(self, Q: np.ndarray, full: bool = False, cxy: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(normals (T, 3), found (T,) bool) of the supporting plane of the roughly level shapes Q
        (T, 3, N), searched among the lowest M links, or among all links with ``full``. Where no
        candidate holds the CoM, the normal tips toward it (nearest feasible pair or single).
        ``cxy`` (T, 2): the CoM's ground projection if Q are not the link origins (default Q's)."""
        T = Q.shape[0]
        s = self.s
        cs = self.sets[1 if full else 0]
        order = np.argsort(Q[:, 2, :], axis=-1)[:, : cs["M"]]  # (T, M) lowest links
        if cxy is None:
            cxy = Q[:, :2, :] @ self.m  # (T, 2) CoM ground projection
        rows = np.arange(T)
        L = Q[rows[:, None], :, order].transpose(0, 2, 1)  # (T, 3, M)
        A = L @ cs["Sa"]  # (T, 3, K) first vertex
        U = L @ cs["Du"] + cs["Eu"]
        V = L @ cs["Dv"] + cs["Ev"]
        mp = cs["pair"]
        V[:, 0] -= mp * U[:, 1]  # pairs: v = perpendicular of u at the same height (no cross slope)
        V[:, 1] += mp * U[:, 0]
        ux, uy, uz = U[:, 0], U[:, 1], U[:, 2]
        vx, vy, vz = V[:, 0], V[:, 1], V[:, 2]
        nz = ux * vy - uy * vx
        ok = np.abs(nz) > 1e-8
        nzs = nz + (~ok)  # avoid division by zero where not ok
        b = (uz * vy - uy * vz) / nzs  # -n_x / n_z
        c = (ux * vz - uz * vx) / nzs  # -n_y / n_z
        a0 = A[:, 2] - b * A[:, 0] - c * A[:, 1]  # plane z = a0 + b x + c y
        # support contains the CoM projection: triples strictly (barycentric), pairs and singles within
        # the margin (the capsules' width)
        px, py = cxy[:, 0, None] - A[:, 0], cxy[:, 1, None] - A[:, 1]
        l1 = (px * vy - py * vx) / nzs
        l2 = (ux * py - uy * px) / nzs
        inside_tri = (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1)
        L2 = ux * ux + uy * uy
        t = np.clip((px * ux + py * uy) / (L2 + 1e-18), 0.0, 1.0) * (1 - cs["single"])
        ex, ey = px - t * ux, py - t * uy
        d2 = ex * ex + ey * ey
        contains = ok & np.where(cs["triple"], inside_tri, d2 <= s.support_margin_m**2)

        def feasible(ti, ki):
            """No link more than the tolerance below the plane of candidates (ti, ki)."""
            Qs = Q[ti]  # (m, 3, N)
            under = Qs[:, 2] - (a0[ti, ki, None] + b[ti, ki, None] * Qs[:, 0] + c[ti, ki, None] * Qs[:, 1])
            return under.min(-1) >= -s.support_tolerance_m

        # feasibility only where the CoM is contained (a few candidates per sample)
        ti, ki = np.nonzero(contains)
        score = np.full(contains.shape, np.inf)
        fe = feasible(ti, ki)
        score[ti[fe], ki[fe]] = (b * b + c * c)[ti[fe], ki[fe]]  # least tilt from the pre-level frame
        best = score.argmin(1)
        found = np.isfinite(score[rows, best])
        if not found.all():
            # the support under the CoM includes higher links: tip toward the CoM onto the feasible pair
            # or single nearest to it; the caller looks again from there
            nf = np.flatnonzero(~found)
            sub = ok[nf] & ~cs["triple"]
            ti, ki = np.nonzero(sub)
            dd = np.full(sub.shape, np.inf)
            fe = feasible(nf[ti], ki)
            dd[ti[fe], ki[fe]] = d2[nf[ti[fe]], ki[fe]]
            best[nf] = dd.argmin(1)
        n = np.ones((T, 3))
        n[:, 0], n[:, 1] = -b[rows, best], -c[rows, best]
        return n, found

    def prelevel_normals(self, S: np.ndarray, up0=None) -> np.ndarray:
        """Approximate up directions (T, 3), in head coordinates, of the shapes S (T, 3, N) resting
        quasi-statically, the start of the support search. The body keeps a continuous up direction
        (``up0`` before the first sample, default the head's z axis): a nearly planar link cloud
        (smallest scatter eigenvalue below 5 % of the middle one) lies in its plane if that is within 45
        degrees of the previous up, otherwise the up is the normal of the regularised least-squares plane
        z = a + b x + c y (slopes -> 0 where undetermined) if within 45 degrees, else the previous up is
        kept. So a flat arc whose bend direction rotates in the head frame rolls (the head turns over),
        while a body bent only in pitch (planar, but its plane vertical) stays upright."""
        D = S - S.mean(-1)[..., None]
        w, V = np.linalg.eigh(D @ np.swapaxes(D, -1, -2))
        npca = V[:, :, 0].tolist()
        planar = ((w[:, 1] > 1e-6) & (w[:, 0] < 0.05 * w[:, 1])).tolist()
        # (the least-squares normals below are unit vectors with n_z > 0 in head coordinates)
        dx, dy, dz = D[:, 0], D[:, 1], D[:, 2]
        lam = 1e-3 * S.shape[-1]
        Sxx, Syy, Sxy = (dx * dx).sum(-1) + lam, (dy * dy).sum(-1) + lam, (dx * dy).sum(-1)
        Sxz, Syz = (dx * dz).sum(-1), (dy * dz).sum(-1)
        det = Sxx * Syy - Sxy * Sxy
        nls = np.stack([-(Syy * Sxz - Sxy * Syz) / det, -(Sxx * Syz - Sxy * Sxz) / det, np.ones(len(det))], -1)
        nls = (nls / np.sqrt((nls * nls).sum(-1))[:, None]).tolist()
        cos45 = 0.7071067811865476
        u0 = np.array([0.0, 0.0, 1.0]) if up0 is None else np.asarray(up0, float)
        # fast path: where the chain never has to fall back or choose, it is the planes' normals (PCA where
        # planar, else least squares) with a continuous sign
        N_ = np.asarray(nls)
        pl = np.asarray(planar)
        if pl.any():
            P_ = V[:, :, 0]
            agree = np.abs((P_ * N_).sum(-1)) >= cos45
            N_ = np.where((pl & agree)[:, None], P_, N_)
            fast = bool(np.all(agree[pl]))
        else:
            fast = True
        if fast:
            d = np.concatenate([[N_[0] @ u0], (N_[1:] * N_[:-1]).sum(-1)])
            if np.all(np.abs(d) >= cos45):
                return N_ * np.cumprod(np.sign(d))[:, None]
        px, py, pz = float(u0[0]), float(u0[1]), float(u0[2])
        out = np.empty((S.shape[0], 3))
        for k in range(S.shape[0]):  # sequential: the one history-dependent step, plain floats
            for cand, use in ((npca[k], planar[k]), (nls[k], True)):
                if not use:
                    continue
                cx, cy, cz = cand
                d = cx * px + cy * py + cz * pz
                if d >= cos45:
                    px, py, pz = cx, cy, cz
                    break
                if d <= -cos45:
                    px, py, pz = -cx, -cy, -cz
                    break
            out[k] = (px, py, pz)
        return out

    @staticmethod
    def _low_corners(R: np.ndarray, Kk: np.ndarray) -> np.ndarray:
        """(T, 3, N): each link's lowest corner in the frames R (T, 3, 3), from its corners Kk (T, 3, N, 8)."""
        Z = np.einsum("tij,tjnk->tink", R, Kk)
        i = np.argmin(Z[:, 2], axis=-1)  # (T, N)
        return np.take_along_axis(Z, i[:, None, :, None], axis=-1)[..., 0]

    def _support_points(self, R: np.ndarray, Sk: np.ndarray, Kk: np.ndarray | None):
        """(points (T, 3, N), CoM ground projection (T, 2) or None) the support is searched among, in
        the frames R: the link origins, or with box corners Kk each link's lowest corner."""
        if Kk is None:
            return R @ Sk, None
        return self._low_corners(R, Kk), (R @ Sk)[:, :2, :] @ self.m

    def _rest(self, Sk: np.ndarray, R0: np.ndarray, Kk: np.ndarray | None = None) -> np.ndarray:
        """Rotations (T, 3, 3) resting the shapes Sk (T, 3, N) on their support, searched from the
        pre-levelling rotations R0 (T, 3, 3) (the least tilted accepted facet from there). ``Kk``
        (T, 3, N, 8): the links' box corners; then the body rests on each link's lowest corner (in
        the current frame) instead of the link origins."""
        Q0, c0 = self._support_points(R0, Sk, Kk)
        n, found = self.support_normal(Q0, cxy=c0)
        R1 = _rot_to_up(n) @ R0
        # look again, among all links and in the new frame, where the support was not among the lowest
        # M (then the normal was tipped toward the CoM) or the tilt was large (then the CoM's ground
        # projection has moved relative to the support)
        miss = np.flatnonzero(~found | (n[:, 2] / np.sqrt((n * n).sum(-1)) < self._cos_recheck))
        for _ in range(self.passes):
            if miss.size == 0:
                break
            Qm, cm = self._support_points(R1[miss], Sk[miss], None if Kk is None else Kk[miss])
            n, found = self.support_normal(Qm, cxy=cm)  # in the new frame the support is among the lowest
            if not found.all():
                nf = np.flatnonzero(~found)
                n[nf], found[nf] = self.support_normal(Qm[nf], full=True, cxy=None if cm is None else cm[nf])
            R1[miss] = _rot_to_up(n) @ R1[miss]
            miss = miss[~found | (n[:, 2] / np.sqrt((n * n).sum(-1)) < self._cos_recheck)]
        if Kk is not None:
            # box corners: each tilt can change which corner of a link is lowest, so search again in
            # the new frame until the support found there is level (a fixed point; a few passes)
            todo = np.arange(Sk.shape[0])
            for _ in range(self.box_passes):
                Qm, cm = self._support_points(R1[todo], Sk[todo], Kk[todo])
                n, found = self.support_normal(Qm, cxy=cm)
                if not found.all():
                    nf = np.flatnonzero(~found)
                    n[nf], found[nf] = self.support_normal(Qm[nf], full=True, cxy=cm[nf])
                tilted = n[:, 2] / np.sqrt((n * n).sum(-1)) < 1.0 - 1e-12
                todo, n = todo[tilted], n[tilted]
                if todo.size == 0:
                    break
                R1[todo] = _rot_to_up(n) @ R1[todo]
        return R1

    def level(self, S: np.ndarray, up0=None, block: int = 512, K: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Head-frame shapes S (T, 3, N) -> (R (T, 3, 3), G (T, 3, N), up (T, 3)): the rotation that rests
        each shape on its support, the levelled shape G = R S + (0, 0, h) with the lowest link centre at
        the link radius above the ground z = 0 (the head stays at the horizontal origin), and the
        pre-levelling up directions in head coordinates, the rule's history (:meth:`prelevel_normals`;
        pass ``up[-1]`` as ``up0`` to continue a run). ``K`` (T, 3, N, 8): the links' box corners in
        head coordinates (``ground_points: box``): the shape then rests on the lower convex hull of
        each link's lowest corner and the lowest corner is put on the ground."""
        T = S.shape[0]
        R = np.empty((T, 3, 3))
        up = self.prelevel_normals(S, up0)
        for k0 in range(0, T, block):
            sl = slice(k0, k0 + block)
            R[sl] = self._rest(S[sl], _rot_to_up(up[sl]), None if K is None else K[sl])
        G = R @ S
        if K is None:
            G[:, 2, :] += self.desc.radius - G[:, 2, :].min(axis=-1, keepdims=True)
        else:  # the lowest box corner on the ground
            G[:, 2, :] -= np.einsum("tj,tjnk->tnk", R[:, 2, :], K).min(axis=(-1, -2))[:, None]
        return R, G, up


# ---- the numpy plant --------------------------------------------------------------------------------


def wrap_angle(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def euler_xyz_from_R(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 3) (roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll) (kinematics.py)."""
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], -1)


@dataclass(frozen=True)
class LevelledShapes:
    """Shapes resting on flat ground, in the level frame (head at the horizontal origin, yaw psi = 0).

    q (T, n); R (T, 3, 3) head orientation in the level frame; G (T, 3, N) link positions; C (T, N) bool
    contacts (eq. 7 on G); RL (T, N, 3, 3) link orientations in the level frame (None if not needed);
    up (T, 3) the ground rule's pre-levelling up directions in head coordinates (its history)."""

    q: np.ndarray
    R: np.ndarray
    G: np.ndarray
    C: np.ndarray
    RL: np.ndarray | None = None
    up: np.ndarray | None = None


@dataclass(frozen=True)
class KinematicRun:
    """Result of integrating the motion model along a joint trajectory (T samples, step dt).

    pose (T, 3): (x, y, psi) of the level frame (head's ground position and level-frame yaw);
    X_b (T, 6 + n): base states; P (T, 3, N) world link positions; rom: the ROM along the run (eqs.
    2-7, heading continuous); contacts (T, N) bool used by the no-slip solve; up (T, 3) the ground
    rule's history (body up direction in head coordinates): to continue a run in pieces, pass
    ``pose[-1]``, ``rom.heading[-1]`` and ``up[-1]`` as run_joints' pose0, heading0 and up0."""

    t: np.ndarray
    pose: np.ndarray
    X_b: np.ndarray
    P: np.ndarray
    rom: ROMTrajectory
    contacts: np.ndarray
    up: np.ndarray | None = None

    @property
    def com(self) -> np.ndarray:
        return self.rom.P_com


class MotionModel:
    """The no-slip kinematic motion model (eq. 9) as a numpy plant, with the CPG at ``cpg.dt``.

    Planar pose (x, y, psi): the level frame's origin on the ground below the head link and its yaw.
    X_b = [x_h, y_h, z_h, roll, pitch, yaw, q] follows from the pose and q (height, roll, pitch from
    the ground rule).
    """

    def __init__(
        self,
        desc: RobotDescription,
        settings: ROMSettings | None = None,
        cpg_settings: CPGSettings | None = None,
        kin: Kinematics | None = None,
    ):
        self.desc = desc
        self.settings = settings or ROMSettings()
        self.kin = kin or Kinematics(desc)
        self.cpg = CPG(desc.n_joints, cpg_settings)
        self.ground = GroundRule(desc, self.settings)
        self.nj = desc.n_joints

    @cached_property
    def masses(self) -> np.ndarray:
        return np.asarray(self.desc.mass, float)

    # -- shapes ------------------------------------------------------------------------------------
    def level(self, q: np.ndarray, up0=None) -> LevelledShapes:
        """q (T, n) -> LevelledShapes. ``up0``: the body's up direction in head coordinates before the
        first sample (default: the head's z axis, i.e. the head upright)."""
        return self._level(q, up0)[0]

    def _level(self, q: np.ndarray, up0=None, X_extra: np.ndarray | None = None):
        """(LevelledShapes, world link positions (3, N) of the base state X_extra or None): one FK call."""
        q = np.atleast_2d(np.asarray(q, float))
        T = q.shape[0]
        X = np.zeros((T + (X_extra is not None), 6 + self.nj))
        X[:T, 6:] = q
        if X_extra is not None:
            X[T] = X_extra
        if self.settings.contact_point != "origin" or self.settings.ground_points == "box":
            S, RL = self.kin.fk_frames_batch(X)
            RL = RL[:T]
        else:
            S, RL = self.kin.fk_batch(X), None
        P_extra = S[T] if X_extra is not None else None
        S = S[:T]
        K = None
        if self.settings.ground_points == "box":  # (T, 3, N, 8) box corners in head coordinates
            K = S[:, :, :, None] + np.einsum("tnij,nkj->tink", RL, self._box_corner_offsets)
        R, G, up = self.ground.level(S, up0, K=K)
        if RL is not None:
            RL = R[:, None] @ RL
        z = G[:, 2, :]
        C = z <= z.min(axis=-1, keepdims=True) + self.settings.epsilon_m  # eq. (7), z^ vertical
        return LevelledShapes(q=q, R=R, G=G, C=C, RL=RL, up=up), P_extra

    def increments(self, L: LevelledShapes) -> tuple[np.ndarray, np.ndarray]:
        """Planar body-frame increments between consecutive shapes: (dpsi (T-1,), tau (T-1, 2)) such that
        shape k+1 placed by g -> Rz(dpsi) g + tau over shape k keeps the contact links of sample k still
        (eq. 9 as exact differences over the step)."""
        G0, G1 = L.G[:-1], L.G[1:]
        w = L.C[:-1].astype(float)
        if self.settings.contact_point == "box":
            # flat-bottomed links: the no-slip points are the box corners of each contact link that lie
            # within box_corner_tolerance_m of its lowest corner (a face, an edge or a corner)
            Kc = self._box_corners(L)  # (T, 3, 8N) corner positions, link-major
            z = Kc[:-1, 2].reshape(Kc.shape[0] - 1, -1, 8)
            low = z <= z.min(-1, keepdims=True) + self.settings.box_corner_tolerance_m
            w = (low & L.C[:-1, :, None]).reshape(z.shape[0], -1).astype(float)
            G0, G1 = Kc[:-1], Kc[1:]
        Pm = 0.5 * (G0 + G1)
        D = G1 - G0
        if L.RL is not None and self.settings.contact_point != "box":
            D = D + self._contact_point_motion(L)
        v, wz, o = planar_twist_about(Pm, D, w, self.settings.damping_translation, self.settings.damping_rotation_m2)
        # exact rotation by wz about o (in the k+1 coordinates, o approx. the midpoint centroid)
        c, s = np.cos(wz), np.sin(wz)
        ox, oy = o[:, 0], o[:, 1]
        tau = np.stack([ox - (c * ox - s * oy) + v[:, 0], oy - (s * ox + c * oy) + v[:, 1]], -1)
        return wz, tau

    def _contact_point_motion(self, L: LevelledShapes) -> np.ndarray:
        """(T-1, 3, N): displacement of each link's no-slip point relative to its origin over each step.

        th: the link's rotation increment (rotation vector of RL_k+1 RL_k^T); a^: its long axis.
        "roll": the capsule rolls on its circular cross-section about a^ only: d = (th . a^) a^ x (-r z^).
        "capsule": the material point at the capsule's lowest point c = p + e - r z^, with e the offset of
        its lower end cap, e = -h tanh(a_z / 0.035) a^ (h = half the capsule's straight part, e -> 0 for
        a level capsule), moves by th x (c - p): the link pivots about its lower end and rolls on it.
        """
        r = self.desc.radius
        if self.settings.contact_point == "roll":
            # the rotation about the link axis over the step, small angle: phi = (z_k . y_k+1 - y_k . z_k+1) / 2;
            # then d = phi a^ x (-r z^) = -r phi (a_y, -a_x, 0)
            R0, R1 = L.RL[:-1], L.RL[1:]
            phi = 0.5 * ((R0[..., 2] * R1[..., 1]).sum(-1) - (R0[..., 1] * R1[..., 2]).sum(-1))  # columns: axes
            a = 0.5 * (R0[..., 0] + R1[..., 0])
            out = np.zeros((phi.shape[0], 3, phi.shape[1]))
            out[:, 0, :] = -r * phi * a[..., 1]
            out[:, 1, :] = r * phi * a[..., 0]
            return out
        dR = L.RL[1:] @ np.swapaxes(L.RL[:-1], -1, -2)  # (T-1, N, 3, 3)
        th = 0.5 * np.stack([dR[..., 2, 1] - dR[..., 1, 2], dR[..., 0, 2] - dR[..., 2, 0], dR[..., 1, 0] - dR[..., 0, 1]], -1)
        a = 0.5 * (L.RL[1:, :, :, 0] + L.RL[:-1, :, :, 0])  # (T-1, N, 3) link axes over the step
        a = a / np.sqrt((a * a).sum(-1))[..., None]
        d = -self._capsule_half[None, :, None] * np.tanh(a[..., 2:3] / 0.035) * a
        d[..., 2] -= r
        out = np.cross(th, d)  # (T-1, N, 3)
        return np.swapaxes(out, -1, -2)

    @cached_property
    def _box_corner_offsets(self) -> np.ndarray:
        """(N, 8, 3) the eight corners of each flat-bottomed box link in its own frame: half sizes from
        :func:`cobra_cli.robot.rom.link_half_sizes` (the MuJoCo box links, without clearance)."""
        from cobra_cli.robot.rom import link_geom_offsets, link_half_sizes

        signs = np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], float)
        K = signs[None] * link_half_sizes(self.desc, "box")[:, None, :]
        K[:, :, 0] += link_geom_offsets(self.desc)[:, None]  # box centre midway between the joints
        return K

    def _box_corners(self, L: LevelledShapes) -> np.ndarray:
        """(T, 3, 8N) positions of the box links' corners in the level frame (link-major: link i's
        corners are columns 8i..8i+7)."""
        K = L.G.transpose(0, 2, 1)[:, :, None, :] + np.einsum("tnij,nkj->tnki", L.RL, self._box_corner_offsets)
        return K.reshape(K.shape[0], -1, 3).transpose(0, 2, 1)

    @cached_property
    def _capsule_half(self) -> np.ndarray:
        """(N,) half length of each link capsule's straight part: half the link pitch minus the radius."""
        sp = np.asarray(self.desc.spacing, float)
        pitch = np.concatenate([[sp[0]], 0.5 * (sp[1:] + sp[:-1]), [sp[-1]]])
        return np.maximum(0.5 * pitch - self.desc.radius, 0.0)

    @staticmethod
    def compose(pose0, dpsi: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Compose planar increments from pose0 (x, y, psi): -> poses (T, 3), T = len(dpsi) + 1."""
        psi = pose0[2] + np.concatenate([[0.0], np.cumsum(dpsi)])
        c, s = np.cos(psi[:-1]), np.sin(psi[:-1])
        d = np.stack([c * tau[:, 0] - s * tau[:, 1], s * tau[:, 0] + c * tau[:, 1]], -1)
        xy = np.asarray(pose0[:2], float) + np.vstack([[0.0, 0.0], np.cumsum(d, axis=0)])
        return np.column_stack([xy, psi])

    def place(self, pose: np.ndarray, L: LevelledShapes) -> tuple[np.ndarray, np.ndarray]:
        """World link positions P (T, 3, N) and base states X_b (T, 6 + n) of the levelled shapes at poses (T, 3)."""
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        Gx, Gy = L.G[:, 0, :], L.G[:, 1, :]
        P = np.empty_like(L.G)
        P[:, 0] = c[:, None] * Gx - s[:, None] * Gy + pose[:, 0, None]
        P[:, 1] = s[:, None] * Gx + c[:, None] * Gy + pose[:, 1, None]
        P[:, 2] = L.G[:, 2]
        eul = euler_xyz_from_R(L.R)
        X = np.empty((pose.shape[0], 6 + self.nj))
        X[:, 0:3] = P[:, :, 0]
        X[:, 3:5] = eul[:, :2]
        X[:, 5] = pose[:, 2] + eul[:, 2]
        X[:, 6:] = L.q
        return P, X

    # -- poses from base states ----------------------------------------------------------------------
    @staticmethod
    def head_up(X_b: np.ndarray) -> np.ndarray:
        """World up in the head frame of X_b: R_b^T e_z, R_b = Rz(yaw) Ry(pitch) Rx(roll)."""
        r, p = float(X_b[3]), float(X_b[4])
        return np.array([-np.sin(p), np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)])

    def pose_from_base_state(self, X_b: np.ndarray, G: np.ndarray | None = None, P_links: np.ndarray | None = None) -> np.ndarray:
        """Planar pose (x, y, psi) that places the levelled shape of X_b's q best onto X_b's links in the
        ground plane (2-D Procrustes, mass weighted). Accepts any X_b, e.g. a simulated one. ``G``: the
        levelled shape (3, N) of X_b's q, ``P_links`` the links of X_b, if already known."""
        X_b = np.asarray(X_b, float)
        Pw = (self.kin.fk(X_b) if P_links is None else P_links)[:2]
        G = (self.level(X_b[6:][None, :], self.head_up(X_b)).G[0] if G is None else G)[:2]
        m = self.masses / self.masses.sum()
        cw, cg = Pw @ m, G @ m
        A, B = Pw - cw[:, None], G - cg[:, None]
        sxy = (m * (B[0] * A[1] - B[1] * A[0])).sum()
        sxx = (m * (B[0] * A[0] + B[1] * A[1])).sum()
        psi = float(np.arctan2(sxy, sxx))
        c, s = np.cos(psi), np.sin(psi)
        t = cw - np.array([c * cg[0] - s * cg[1], s * cg[0] + c * cg[1]])
        return np.array([t[0], t[1], psi])

    def pose_from_com(self, q0: np.ndarray, com_xy, heading: float) -> np.ndarray:
        """Planar pose that puts the CoM of shape q0 at ``com_xy`` with ROM heading ``heading``."""
        L = self.level(np.asarray(q0, float)[None, :])
        P, _ = self.place(np.zeros((1, 3)), L)
        r = rom_batch(P, self.masses, self.settings.epsilon_m)
        dpsi = heading - float(r.heading[0])
        c, s = np.cos(dpsi), np.sin(dpsi)
        cx, cy = r.P_com[0, 0], r.P_com[0, 1]
        return np.array([com_xy[0] - (c * cx - s * cy), com_xy[1] - (s * cx + c * cy), dpsi])

    # -- runs ----------------------------------------------------------------------------------------
    def run_joints(
        self,
        q: np.ndarray,
        dt: float,
        pose0,
        t0: float = 0.0,
        heading0: float | None = None,
        chunk: int = 4000,
        progress=None,
        up0=None,
    ) -> KinematicRun:
        """Integrate the motion model along joint samples q (T, n) spaced dt from pose0 (x, y, psi).

        Evaluated vectorised in chunks of ``chunk`` steps; ``progress(done, total)`` is called after each.
        ``up0``: the body's up direction in head coordinates at the start (default: head upright)."""
        q = np.atleast_2d(np.asarray(q, float))
        T = q.shape[0]
        poses, Gs, Rs, Cs, Us = [], [], [], [], []
        pose = np.asarray(pose0, float)
        k0 = 0
        up = up0
        while True:
            k1 = min(k0 + chunk, T - 1)
            L = self.level(q[k0 : k1 + 1], up)
            up = L.up[-1]
            dpsi, tau = self.increments(L)
            pc = self.compose(pose, dpsi, tau)
            sl = slice(0 if k0 == 0 else 1, None)
            poses.append(pc[sl])
            Gs.append(L.G[sl])
            Rs.append(L.R[sl])
            Cs.append(L.C[sl])
            Us.append(L.up[sl])
            pose = pc[-1]
            if progress is not None:
                progress(k1, T - 1)
            if k1 >= T - 1:
                break
            k0 = k1
        L = LevelledShapes(q=q, R=np.concatenate(Rs), G=np.concatenate(Gs), C=np.concatenate(Cs))  # RL not kept
        pose = np.concatenate(poses)
        P, X = self.place(pose, L)
        rom = rom_batch(P, self.masses, self.settings.epsilon_m, heading0)
        t = t0 + dt * np.arange(T)
        return KinematicRun(t=t, pose=pose, X_b=X, P=P, rom=rom, contacts=L.C, up=np.concatenate(Us))

    def predict_from_joints(self, X_b0: np.ndarray, q: np.ndarray, dt: float, heading0: float | None = None,
                            contacts: np.ndarray | None = None) -> KinematicRun:
        """Open-loop prediction from an externally given base state X_b0 (e.g. simulated) along joint
        samples q (T, n) (q[0] the joints at X_b0; T - 1 steps of dt). The increments use consecutive
        samples of q, so no q' is needed. ``contacts`` (T, N) bool: use these contact links in the
        no-slip solve instead of the model's eq. 7 estimate (a diagnostic: e.g. a simulator's contacts).
        Returns the KinematicRun (CoM: ``.com`` (T, 3))."""
        q = np.atleast_2d(np.asarray(q, float))
        L, P0 = self._level(q, self.head_up(X_b0), np.asarray(X_b0, float))
        if contacts is not None:
            C = np.asarray(contacts, bool)
            if C.shape != L.C.shape:
                raise ValueError(f"contacts: expected shape {L.C.shape}, got {C.shape}")
            L = LevelledShapes(q=L.q, R=L.R, G=L.G, C=C, RL=L.RL, up=L.up)
        pose0 = self.pose_from_base_state(X_b0, L.G[0], P0)
        dpsi, tau = self.increments(L)
        pose = self.compose(pose0, dpsi, tau)
        P, X = self.place(pose, L)
        rom = rom_batch(P, self.masses, self.settings.epsilon_m, heading0)
        return KinematicRun(t=dt * np.arange(q.shape[0]), pose=pose, X_b=X, P=P, rom=rom, contacts=L.C, up=L.up)

    def _cpg_powers(self, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(Ad^k, sum_{j<k} Ad^j) for k = 0..n_steps, cached: X_k = Ad^k X_0 + S_k Bd u for a held u."""
        cache = self.__dict__.setdefault("_powers", {})
        if n_steps not in cache:
            nx = self.cpg.Ad.shape[0]
            Ap = np.empty((n_steps + 1, nx, nx))
            Sp = np.empty((n_steps + 1, nx, nx))
            Ap[0], Sp[0] = np.eye(nx), np.zeros((nx, nx))
            for k in range(n_steps):
                Ap[k + 1] = self.cpg.Ad @ Ap[k]
                Sp[k + 1] = Sp[k] + Ap[k]
            cache[n_steps] = (Ap, Sp)
        return cache[n_steps]

    def predict(self, X_b: np.ndarray, X_cpg: np.ndarray, u_schedule: np.ndarray, n_steps: int) -> KinematicRun:
        """Open-loop prediction over n_steps CPG steps from (X_b, X_cpg) under inputs u_schedule
        ((3n-1,) held, or (n_steps, 3n-1)). Sample 0 is X_b itself (its joints), samples 1.. come from the
        CPG. Returns a KinematicRun of n_steps + 1 samples."""
        U = np.asarray(u_schedule, float)
        X_cpg = np.asarray(X_cpg, float)
        if U.ndim == 1:
            Ap, Sp = self._cpg_powers(n_steps)
            X = Ap @ X_cpg + Sp @ (self.cpg.Bd @ U)
        else:
            X = np.empty((n_steps + 1, X_cpg.shape[0]))
            X[0] = X_cpg
            for k in range(n_steps):
                X[k + 1] = self.cpg.Ad @ X[k] + self.cpg.Bd @ U[k]
        n = self.nj
        q = X[:, n : 2 * n] * np.sin(X[:, :n])
        q[0] = np.asarray(X_b, float)[6:]
        return self.predict_from_joints(X_b, q, self.cpg.dt)

    def step(self, X_b: np.ndarray, X_cpg: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One plant step at the CPG rate: (X_b, X_cpg, u = [a; omega; phi]) -> (next X_b, next X_cpg)."""
        X_cpg1 = self.cpg.step(X_cpg, np.asarray(u, float))
        n = self.nj
        q1 = X_cpg1[n : 2 * n] * np.sin(X_cpg1[:n])
        q = np.vstack([np.asarray(X_b, float)[6:], q1])
        run = self.predict_from_joints(X_b, q, self.cpg.dt)
        return run.X_b[-1], X_cpg1

    def run_params(self, params: CPGParams, duration: float, pose0=(0.0, 0.0, 0.0), settled: bool = True) -> KinematicRun:
        """Open-loop run of constant CPG parameters for ``duration`` s from a settled (or zero) CPG state,
        starting at planar pose0."""
        x0 = self.cpg.initial_state(params, settled=settled)
        n_steps = int(round(duration / self.cpg.dt))
        U = np.broadcast_to(params.as_vector(), (max(n_steps, 1), 3 * self.nj - 1))
        _, q, _ = self.cpg.rollout(x0, U)
        return self.run_joints(q[: n_steps + 1], self.cpg.dt, pose0)

    def run_trajectory(self, joints: JointTrajectory, pose0) -> KinematicRun:
        """Integrate along a joint reference (its q at its own rate) from planar pose0."""
        dt = float(joints.t[1] - joints.t[0]) if len(joints.t) > 1 else self.cpg.dt
        return self.run_joints(np.asarray(joints.q, float), dt, pose0, t0=float(joints.t[0]))
