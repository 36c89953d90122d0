"""Forward kinematics of the snake (paper eq. 1): X_b -> P_links (3 x N), written once.

The chain is defined symbolically with CasADi operations, so the same expression serves the optimiser
(CasADi SX/MX, via :func:`fk_expr`) and the simulation (numpy, via the compiled functions of
:class:`Kinematics`). The Jacobian is CasADi's automatic derivative of that one expression.

Conventions
-----------
* State X_b = [p_b (3), Phi_b (3), q (n_joints)]; p_b is the head link's origin (the base frame of the
  paper), Phi_b = (roll, pitch, yaw) are XYZ Euler angles applied extrinsically (about world x, then
  y, then z), so R_b = Rz(yaw) Ry(pitch) Rx(roll) and yaw is the head's heading.
* The head link's x axis points forward (toward the head's front); the body trails behind it along
  -x. Joint J_i sits midway between link origins i and i+1 and turns link i+1 relative to link i about
  the link's y axis ('pitch', positive = nose of the trailing link down... i.e. right-hand rule about
  +y) or z axis ('yaw', right-hand rule about +z).
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from cobra_cli.robot.description import RobotDescription


def rot_x(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def euler_xyz(Phi):
    """R_b = Rz(Phi[2]) Ry(Phi[1]) Rx(Phi[0]) (extrinsic X, then Y, then Z)."""
    return rot_z(Phi[2]) @ rot_y(Phi[1]) @ rot_x(Phi[0])


def _chain(X_b, desc: RobotDescription):
    """The serial chain of eq. (1): (link origins [3 x 1] * N, link orientations [3 x 3] * N)."""
    nj = desc.n_joints
    p = X_b[0:3]
    R = euler_xyz(X_b[3:6])
    cols, rots = [p], [R]
    for i in range(nj):
        half = float(desc.spacing[i]) / 2.0
        back = ca.DM([-half, 0.0, 0.0])
        joint = p + R @ back
        qi = X_b[6 + i]
        R = R @ (rot_y(qi) if desc.axes[i] == "pitch" else rot_z(qi))
        p = joint + R @ back
        cols.append(p)
        rots.append(R)
    return cols, rots


def fk_expr(X_b, desc: RobotDescription):
    """Paper eq. (1): link origins P_links = F(X_b), a 3 x N CasADi expression.

    X_b: CasADi vector of length 6 + n_joints (SX, MX or DM).
    """
    return ca.horzcat(*_chain(X_b, desc)[0])


def link_frames_expr(X_b, desc: RobotDescription):
    """Link orientations of the same chain as :func:`fk_expr`: a 3 x 3N expression [R_1 ... R_N]
    (columns of R_i: link i's x axis along the body toward the head, y, z)."""
    return ca.horzcat(*_chain(X_b, desc)[1])


class _Buffered:
    """A CasADi Function of one dense input and one dense output evaluated through its FunctionBuffer
    (no DM conversion: about 3x less overhead than ``f(x).full()`` for the small calls made here)."""

    def __init__(self, f: ca.Function):
        self.f = f
        self.buf, self.ev = f.buffer()
        si, so = f.sparsity_in(0), f.sparsity_out(0)
        # CasADi is column-major: a C-ordered array of the transposed shape has the same memory layout
        self.x = np.zeros((si.size2(), si.size1()))
        self.y = np.zeros((so.size2(), so.size1()))
        self.buf.set_arg(0, memoryview(self.x))
        self.buf.set_res(0, memoryview(self.y))

    def __call__(self, xT: np.ndarray) -> np.ndarray:
        """xT: the input transposed (rows = columns of the CasADi input). Returns the output transposed
        (a view of the internal buffer: copy it before the next call)."""
        self.x[...] = xT
        self.ev()
        return self.y


class Kinematics:
    """Compiled numpy evaluators of :func:`fk_expr` and its Jacobian for one robot description."""

    def __init__(self, desc: RobotDescription):
        self.desc = desc
        self.nx = 6 + desc.n_joints
        self.n_links = desc.n_links

    @cached_property
    def _sym(self):
        X = ca.SX.sym("X_b", self.nx)
        P = fk_expr(X, self.desc)
        return X, P

    @cached_property
    def fk_fun(self) -> ca.Function:
        """CasADi Function X_b (nx) -> P_links (3 x N)."""
        X, P = self._sym
        return ca.Function("fk", [X], [P], ["X_b"], ["P_links"])

    @cached_property
    def fk_frames_fun(self) -> ca.Function:
        """CasADi Function X_b -> (P_links (3 x N), R_links (3 x 3N))."""
        X, P = self._sym
        return ca.Function("fk_frames", [X], [P, link_frames_expr(X, self.desc)], ["X_b"], ["P_links", "R_links"])

    @cached_property
    def _frames_stacked_fun(self) -> ca.Function:
        """X_b -> one 12 x N matrix: rows 0-2 the link origin, rows 3-11 its rotation (column-major)."""
        X, P = self._sym
        Rl = link_frames_expr(X, self.desc)
        N = self.n_links
        cols = [ca.vertcat(P[:, i], ca.vec(Rl[:, 3 * i : 3 * i + 3])) for i in range(N)]
        return ca.Function("fk_frames_stacked", [X], [ca.horzcat(*cols)])

    def fk_frames_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X (T, nx) -> (P (T, 3, N), R (T, N, 3, 3)) link origins and orientations (one CasADi call and
        one conversion per block of samples)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        T, N = X.shape[0], self.n_links
        cache = self.__dict__.setdefault("_frames_maps", {})
        B = T if T <= 64 else 512
        f = cache.get(B)
        if f is None:
            f = cache[B] = _Buffered(self._frames_stacked_fun.map(B))
        Ps, Rs = [], []
        for k0 in range(0, T, B):
            Xk = X[k0 : k0 + B]
            n = Xk.shape[0]
            if n < B:
                Xk = np.vstack([Xk, np.repeat(Xk[-1:], B - n, axis=0)])
            M = f(Xk).reshape(B, N, 12)[:n].copy()  # (n, N, 12): per link [p, vec(R) column-major]; copy: buffer reused
            Ps.append(M[:, :, 0:3].transpose(0, 2, 1))
            Rs.append(M[:, :, 3:12].reshape(n, N, 3, 3).transpose(0, 1, 3, 2))  # [col][row] -> [row][col]
        return np.concatenate(Ps), np.concatenate(Rs)

    @cached_property
    def jac_fun(self) -> ca.Function:
        """CasADi Function X_b -> J (3N x nx), J = d vec(P_links) / d X_b, vec stacking link by link."""
        X, P = self._sym
        return ca.Function("fk_jac", [X], [ca.jacobian(ca.vec(P), X)], ["X_b"], ["J"])

    @cached_property
    def vel_fun(self) -> ca.Function:
        """CasADi Function (X_b, Xdot_b) -> (P_links, Pdot_links), both 3 x N (Pdot = J Xdot)."""
        X, P = self._sym
        Xd = ca.SX.sym("Xdot_b", self.nx)
        Pd = ca.reshape(ca.jtimes(ca.vec(P), X, Xd), 3, self.n_links)
        return ca.Function("fk_vel", [X, Xd], [P, Pd], ["X_b", "Xdot_b"], ["P_links", "Pdot_links"])

    def fk(self, X_b: np.ndarray) -> np.ndarray:
        """X_b (nx,) -> P_links (3, N)."""
        return self._fk_map(1)(np.asarray(X_b, dtype=float).reshape(1, -1)).T.copy()

    def jacobian(self, X_b: np.ndarray) -> np.ndarray:
        """X_b (nx,) -> J (3N, nx); rows 3i..3i+2 are link i's x, y, z."""
        return np.asarray(self.jac_fun(np.asarray(X_b, dtype=float)))

    def velocities(self, X_b: np.ndarray, Xdot_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X_b, Xdot_b) -> (P_links (3, N), Pdot_links (3, N))."""
        P, Pd = self.vel_fun(np.asarray(X_b, dtype=float), np.asarray(Xdot_b, dtype=float))
        return np.asarray(P), np.asarray(Pd)

    def _fk_map(self, T: int) -> _Buffered:
        """fk_fun mapped over T samples, cached (building a map Function costs far more than calling it)."""
        cache = self.__dict__.setdefault("_fk_maps", {})
        f = cache.get(T)
        if f is None:
            f = cache[T] = _Buffered(self.fk_fun.map(T))
        return f

    def fk_batch(self, X: np.ndarray) -> np.ndarray:
        """X (T, nx) -> P (T, 3, N)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        T = X.shape[0]
        # Evaluate in blocks of a few fixed sizes so that only a handful of mapped Functions are built.
        N = self.n_links
        if T <= 64:
            out = self._fk_map(T)(X)  # (N*T, 3): the (3, N*T) output transposed, link blocks per sample
            return out.reshape(T, N, 3).transpose(0, 2, 1).copy()
        B = 512
        parts = []
        for k0 in range(0, T, B):
            Xk = X[k0 : k0 + B]
            n = Xk.shape[0]
            if n < B:
                Xk = np.vstack([Xk, np.repeat(Xk[-1:], B - n, axis=0)])
            parts.append(self._fk_map(B)(Xk).reshape(B, N, 3).transpose(0, 2, 1)[:n].copy())  # buffer reused
        return np.concatenate(parts, axis=0)


def straight_base_state(desc: RobotDescription, com_xy: tuple[float, float], yaw: float, z: float = 0.0):
    """X_b of the straight body lying flat with its CoM at ``com_xy`` and the head toward ``yaw``.

    Returns (nx,) numpy array. The CoM of the straight body lies ``d`` behind the head along the body,
    d = sum_i m_i s_i / M with s_i the arc length of link i from the head.
    """
    s = np.concatenate([[0.0], np.cumsum(desc.spacing)])
    d = float(np.dot(desc.mass, s) / desc.mass.sum())
    X = np.zeros(6 + desc.n_joints)
    X[0] = com_xy[0] + d * np.cos(yaw)
    X[1] = com_xy[1] + d * np.sin(yaw)
    X[2] = z
    X[5] = yaw
    return X
