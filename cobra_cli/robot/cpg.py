"""The coupled central pattern generator (paper section "Low-level Joint Control", after Bing et al.).

State X_cpg = [theta (n), r (n), rdot (n)] for n = n_joints oscillators; inputs (a (n), omega (n),
phi (n-1)), phi_i = varphi_{i+1} - varphi_i the relative phase of consecutive joints.

    theta' = mu A theta + omega - mu B phi          (paper, CPG state equation)
    r''    = gamma^2 (a - r) - gamma r'              (damping ratio 0.5)
    q = r sin(theta), q' and q'' as in eq. (8)

The paper prints A with +1 in its corners; with +1 the relative phases do not lock (A then has a
positive eigenvalue). Phase locking theta_{i+1} - theta_i -> phi_i is gradient descent on
sum_i (theta_{i+1} - theta_i - phi_i)^2, which gives A = -L with L the chain Laplacian: -1 in the
corners, -2 on the inner diagonal, +1 off the diagonal. B (n x n-1) has +1 on its diagonal and -1
below it, as printed.

The model is linear in (state, input), so it is discretised exactly (zero-order hold on the inputs)
with one matrix exponential: X_{k+1} = Ad X_k + Bd u_k. The same (Ad, Bd) serve numpy and CasADi.
Parameters may change at any step; theta and r are states, so q stays continuous.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from cobra_cli.config import load_settings


@dataclass(frozen=True)
class RampSettings:
    """Rate limits on the commanded CPG inputs (configs/cpg.yaml ``ramp``).

    The CPG smooths a parameter change, but not gently enough for the servos: a step in the relative
    phases phi is corrected at rate mu * (B dphi), e.g. 31 rad/s for a sidewinding direction flip at
    mu = 10, and a step in amplitude makes r' peak near 0.54 gamma da. So every change of the inputs is
    sent as a ramp of small steps, one row every ``row_period_s``, each no larger than rate * period.
    """

    amplitude_rate: float = 0.5  # rad/s
    frequency_rate: float = 1.0  # rad/s^2
    phase_rate: float = 0.5  # rad/s
    row_period_s: float = 0.02


@dataclass(frozen=True)
class CPGSettings:
    rate_hz: float = 200.0
    mu: float = 10.0
    gamma: float = 20.0
    ramp: RampSettings = field(default_factory=RampSettings)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


def load_cpg_settings(path=None) -> CPGSettings:
    return load_settings(CPGSettings, "cpg", path)


@dataclass(frozen=True)
class CPGParams:
    """CPG inputs: amplitude a (n,), frequency omega (n,) in rad/s, relative phase phi (n-1,)."""

    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray

    def as_vector(self) -> np.ndarray:
        """u = [a; omega; phi] of length 3n - 1."""
        return np.concatenate([self.amplitude, self.frequency, self.phase])

    @classmethod
    def from_vector(cls, u: np.ndarray, n: int) -> CPGParams:
        u = np.asarray(u, dtype=float)
        return cls(u[:n].copy(), u[n : 2 * n].copy(), u[2 * n : 3 * n - 1].copy())


def coupling_matrices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(A (n x n), B (n x n-1)): A = -L, the negated chain Laplacian (see module docstring)."""
    A = np.zeros((n, n))
    for i in range(n):
        if i > 0:
            A[i, i - 1] = 1.0
            A[i, i] -= 1.0
        if i < n - 1:
            A[i, i + 1] = 1.0
            A[i, i] -= 1.0
    B = np.zeros((n, n - 1))
    for i in range(n - 1):
        B[i, i] = 1.0
        B[i + 1, i] = -1.0
    return A, B


def continuous_system(n: int, s: CPGSettings) -> tuple[np.ndarray, np.ndarray]:
    """(Ac (3n x 3n), Bc (3n x 3n-1)) of X_cpg' = Ac X_cpg + Bc [a; omega; phi] (paper's block form)."""
    A, B = coupling_matrices(n)
    Z, I = np.zeros((n, n)), np.eye(n)
    Ac = np.block([[s.mu * A, Z, Z], [Z, Z, I], [Z, -(s.gamma**2) * I, -s.gamma * I]])
    Bc = np.block(
        [
            [Z, I, -s.mu * B],
            [Z, Z, np.zeros((n, n - 1))],
            [s.gamma**2 * I, Z, np.zeros((n, n - 1))],
        ]
    )
    return Ac, Bc


class CPG:
    """Exactly discretised CPG for ``n`` joints at ``settings.rate_hz`` (or another step ``dt``)."""

    def __init__(self, n: int, settings: CPGSettings | None = None, dt: float | None = None):
        self.n = n
        self.settings = settings or CPGSettings()
        self.dt = float(dt if dt is not None else self.settings.dt)
        self.Ac, self.Bc = continuous_system(n, self.settings)
        nx, nu = self.Ac.shape[0], self.Bc.shape[1]
        M = np.zeros((nx + nu, nx + nu))
        M[:nx, :nx] = self.Ac
        M[:nx, nx:] = self.Bc
        E = expm(M * self.dt)
        self.Ad = E[:nx, :nx]  # (3n, 3n)
        self.Bd = E[:nx, nx:]  # (3n, 3n-1)

    def initial_state(self, params: CPGParams | None = None, settled: bool = False, phase_locked: bool = False) -> np.ndarray:
        """X_cpg (3n,). Zero (straight body at rest), or, with ``settled``, phases locked to ``params.phase``
        and amplitudes at ``params.amplitude``; with ``phase_locked`` only, phases locked and amplitudes
        zero: a straight body at rest whose amplitudes then grow in without a re-phasing transient."""
        x = np.zeros(3 * self.n)
        if (settled or phase_locked) and params is not None:
            x[: self.n] = np.concatenate([[0.0], np.cumsum(params.phase)])
        if settled and params is not None:
            x[self.n : 2 * self.n] = params.amplitude
        return x

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One exact step: X_cpg (3n,), u = [a; omega; phi] (3n-1,) -> next X_cpg."""
        return self.Ad @ x + self.Bd @ u

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """X_cpg' (3n,) of the continuous model."""
        return self.Ac @ x + self.Bc @ u

    def joints(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Paper eq. (8): (q, q', q'') (each (n,)) from the CPG state and the current inputs."""
        n = self.n
        theta, r, rd = x[:n], x[n : 2 * n], x[2 * n :]
        xd = self.derivative(x, u)
        thd, rdd = xd[:n], xd[2 * n :]
        thdd = self.Ac[:n, :n] @ thd  # theta'' = mu A theta' (omega, phi held)
        s, c = np.sin(theta), np.cos(theta)
        q = r * s
        qd = rd * s + r * thd * c
        qdd = rdd * s + 2 * rd * thd * c + r * thdd * c - r * thd**2 * s
        return q, qd, qdd

    def rollout(self, x0: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the CPG over inputs U (T, 3n-1), one row per step.

        Returns (X (T+1, 3n) states including x0, q (T+1, n), qd (T+1, n)); sample k is at time k dt and
        uses input row min(k, T-1) for its derivative.
        """
        U = np.atleast_2d(U)
        T = U.shape[0]
        X = np.empty((T + 1, 3 * self.n))
        X[0] = x0
        for k in range(T):
            X[k + 1] = self.Ad @ X[k] + self.Bd @ U[k]
        n = self.n
        q = X[:, n : 2 * n] * np.sin(X[:, :n])
        return X, q, self.joint_rates(X, np.vstack([U, U[-1:]]))

    def joint_rates(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Paper eq. (8)'s q' (T, n) at the states X (T, 3n) under the inputs U (T, 3n-1), row by row as
        :meth:`joints` computes it (einsum, not a matrix product: it sums each row in the matrix-vector
        product's order, so the numbers are those of :meth:`joints` to the last bit)."""
        n = self.n
        theta, r, rd = X[:, :n], X[:, n : 2 * n], X[:, 2 * n :]
        thd = (np.einsum("ij,kj->ki", self.Ac, X) + np.einsum("ij,kj->ki", self.Bc, U))[:, :n]
        return rd * np.sin(theta) + r * thd * np.cos(theta)


@dataclass(frozen=True)
class JointTrajectory:
    """Joint reference sampled at a fixed rate: t (T,), q (T, n), qd (T, n) in rad and rad/s."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray

    @property
    def rate_hz(self) -> float:
        return float(1.0 / (self.t[1] - self.t[0])) if len(self.t) > 1 else 0.0


@dataclass(frozen=True)
class CPGSchedule:
    """Piecewise-constant CPG inputs, the record a plan keeps so that its joints can be regenerated.

    t (M,): times (s, non-decreasing, t[0] = 0) at which a new input row takes effect;
    U (M, 3n-1): rows [a (n); omega (n); phi (n-1)]. Row j applies from CPG step round(t_j * rate) on.
    """

    t: np.ndarray
    U: np.ndarray

    @classmethod
    def constant(cls, params: CPGParams) -> CPGSchedule:
        """The inputs ``params`` from t = 0 on, without a ramp (tests and analysis only: the amplitude step
        at t = 0 drives the joints faster than the servos allow; use :meth:`ramped_start`)."""
        return cls(np.array([0.0]), params.as_vector()[None, :])

    @classmethod
    def ramped_start(cls, params: CPGParams, settings: CPGSettings) -> CPGSchedule:
        """Start from the straight body (amplitudes 0, frequency and phases of ``params``) and ramp the
        amplitudes in at the rate limits of ``settings.ramp``."""
        u = params.as_vector()
        n = params.amplitude.shape[0]
        u0 = u.copy()
        u0[:n] = 0.0
        return cls(np.array([0.0]), u0[None, :]).then(0.0, u, settings)

    def then(self, t0: float, u_new: np.ndarray, settings: CPGSettings) -> CPGSchedule:
        """This schedule up to ``t0``, then a rate-limited ramp from the input in force at ``t0`` to ``u_new``
        (3n-1,). ``t0`` is rounded to the CPG step grid; rows at or after ``t0`` are replaced."""
        dt = settings.dt
        k0 = int(round(t0 / dt))
        k_rows = np.round(np.asarray(self.t) / dt).astype(int)
        keep = k_rows < k0
        if not np.any(keep):  # replace the whole schedule: ramp from its first row
            u_from = np.asarray(self.U)[0]
            t_kept, U_kept = np.zeros(0), np.zeros((0, len(u_new)))
        else:
            u_from = np.asarray(self.U)[np.flatnonzero(keep)[-1]]
            t_kept, U_kept = np.asarray(self.t)[keep], np.asarray(self.U)[keep]
        rows_t, rows_U = ramp_rows(u_from, np.asarray(u_new, dtype=float), k0 * dt, settings)
        if not np.any(keep) and k0 > 0:  # keep the first row in force before t0
            rows_t = np.concatenate([[0.0], rows_t])
            rows_U = np.vstack([u_from[None, :], rows_U])
        return CPGSchedule(np.concatenate([t_kept, rows_t]), np.vstack([U_kept, rows_U]))

    def params_at(self, j: int, n: int) -> CPGParams:
        return CPGParams.from_vector(self.U[j], n)

    def step_inputs(self, n_steps: int, dt: float) -> np.ndarray:
        """(n_steps, 3n-1): the input row in force at each CPG step k = 0..n_steps-1."""
        k_change = np.round(np.asarray(self.t) / dt).astype(int)
        idx = np.searchsorted(k_change, np.arange(n_steps), side="right") - 1
        return np.asarray(self.U)[np.clip(idx, 0, None)]


def ramp_rows(u_from: np.ndarray, u_to: np.ndarray, t0: float, settings: CPGSettings) -> tuple[np.ndarray, np.ndarray]:
    """Rows (t (K,), U (K, 3n-1)) of a linear ramp from ``u_from`` to ``u_to`` starting at ``t0``, one row every
    ``ramp.row_period_s`` (rounded to whole CPG steps), each step within the rate limits; the last row is
    ``u_to`` exactly. K = 1 when the change is already within one step's limits."""
    n = (len(u_to) + 1) // 3
    r = settings.ramp
    steps_per_row = max(1, int(round(r.row_period_s / settings.dt)))
    period = steps_per_row * settings.dt
    rate = np.concatenate([np.full(n, r.amplitude_rate), np.full(n, r.frequency_rate), np.full(n - 1, r.phase_rate)])
    du = u_to - u_from
    K = max(1, int(np.ceil(np.max(np.abs(du) / (rate * period)) - 1e-9)))
    frac = np.arange(1, K + 1) / K
    U = u_from[None, :] + frac[:, None] * du[None, :]
    U[-1] = u_to
    t = t0 + np.arange(K) * period
    return t, U


def start_state(cpg: CPG, schedule: CPGSchedule) -> np.ndarray:
    """The CPG state every plan, simulation and export starts from: the straight body at rest (r = 0, so
    q = 0) with the phases already locked to the first row's phi, so that no re-phasing transient
    follows (with r = 0 the phases do not move the body)."""
    return cpg.initial_state(schedule.params_at(0, cpg.n), phase_locked=True)


def run_schedule(
    cpg: CPG, schedule: CPGSchedule, duration: float, x0: np.ndarray | None = None
) -> tuple[JointTrajectory, np.ndarray]:
    """Integrate the CPG under ``schedule`` for ``duration`` seconds from ``x0`` (default:
    :func:`start_state`). Returns (JointTrajectory with T = round(duration/dt) + 1 samples at the CPG
    rate, the CPG states X (T, 3n)). This is the one code path that plans, simulations and exports share."""
    n_steps = int(round(duration / cpg.dt))
    U = schedule.step_inputs(max(n_steps, 1), cpg.dt)
    x0 = start_state(cpg, schedule) if x0 is None else np.asarray(x0, dtype=float)
    X, q, qd = cpg.rollout(x0, U)
    X, q, qd = X[: n_steps + 1], q[: n_steps + 1], qd[: n_steps + 1]
    t = np.arange(n_steps + 1) * cpg.dt
    return JointTrajectory(t=t, q=q, qd=qd), X
