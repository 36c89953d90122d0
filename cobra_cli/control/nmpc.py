"""NMPC over CPG parameters (paper section "Nonlinear Model Predictive Control"), CasADi.

Decision vector (``formulation: lifted``, the paper's): the gait numbers g (6,) held over the horizon
(pitch and yaw amplitude, phase per joint, yaw-wave offset, frequency, and the offset gradient that
turns the body in place; names in ``GAIT_NAMES``; a number with equal bounds in configs/nmpc.yaml is
fixed, as the offset gradient is by default) and mapped to the full CPG vectors (a (n), omega (n),
phi (n-1)) by :func:`gait_vectors`, plus the CoM
P_com,1..N (2 each) and the heading psi_1..N of the level frame. Equalities: P_com,i+1, psi_i+1 equal
the motion model's prediction (eq. 9, via :mod:`cobra_cli.robot.body_model`, smoothed contacts) from
the current robot state and CPG internal state; the CPG is linear, so its state at every sample is an
exact affine function of its initial state and of u(g) (matrix exponential of the continuous model).
``formulation: condensed`` substitutes the P_com out (only g remains), the faster variant.

Sampling: step k covers [t_k, t_k + h]; the twist is sampled at the step's midpoint (exact CPG state
there) and integrated with the midpoint heading. The box (eq. 6) at that midpoint pose must lie inside
the active convex corridor polygon, A c <= b - m_k for its four corners c (m_k: :func:`margin_schedule`,
tightening from 0 to the margin, relaxed at first by the box's present excess; with ``switch_polygon``
(the lattice loop) the steps from :meth:`NMPC.switch_step` on use the next polygon instead); the CoM height stays
below ``max_com_height_m`` (the smooth ground rule can otherwise stand a folded body on its end).

Solvers (``solver`` in configs/nmpc.yaml): gauss-newton (the default, with ``formulation: condensed``,
which it needs): a Gauss-Newton SQP with AD forward Jacobians (6 directions) and one 7-variable elastic
QP (qpOASES) per iteration; ipopt (L-BFGS Hessian by default, exact selectable) on either formulation,
slower.
The model is one SX function per step (``_stage_function``: CPG step, eq. 8, the body model, eq. 9,
the box rows), called N times from an MX graph; the functions the solve evaluates (Gauss-Newton
residuals and forward Jacobian, rollout, violation) are compiled to C once and cached
(cobra_cli/codegen.py, ``codegen`` in configs/nmpc.yaml), or expanded into CasADi's virtual machine.
Every solve tries the given starts (previous solution, presets) and keeps the best feasible one; if
none is feasible, the least-violating one is used only if it violates less than the previous
parameters would ("recovery", counted), otherwise the solve has failed. Gauss-Newton runs the starts in
``solve_threads`` threads, each start on its own evaluators (the same numbers in any thread count), and
may stop all but the best few after a few iterations (``multistart_prune_iter``).

Cost: sum_i w_track ||P_com,i - P_des,i||^2 + w_terminal ||P_com,N - P_des,N||^2
      + w_reg ||(g - g_prev) / (g_max - g_min)||^2   (smooth changes between solves)
      + w_yaw_amp A_yaw^2                               (narrow footprint when it costs nothing)
      + w_next sum_{c, j} hinge(A_next,j c - b_next,j + margin)^2   (next-polygon fit)
      + sum_i w_heading,i sin^2(psi_box,i - psi_des,i)             (heading reference, when given)
The references may vary along the horizon: the A* loop tracks one look-ahead point (P_des,i all equal)
with one heading; the lattice loop (lattice_loop.py) gives each step the pose its plan predicts then.
The heading term is on only when the closed loop passes psi_des (closed_loop.reference_heading: the
map's goal heading, or else the heading at which the box fits best at the goal, when the box at its
present heading would not fit there); sin^2 has period pi, as the box is symmetric.
The next-polygon term: c runs over the four corners of the box at the last step's midpoint pose, (A_next,
b_next) is the corridor polygon after the active one (the active one itself when it is the last, so the
term vanishes), hinge(e) = (e + sqrt(e^2 + eps^2)) / 2 is a smooth max(e, 0). Tracking a look-ahead
point alone gives the horizon no reason to turn the body before a corridor that leaves a room at a
right angle (turning first makes the tracking worse for a while); the closed loop switches to the next
polygon only once the whole box fits in it, so the box has to be steered there. It is one more block of
least-squares residuals for Gauss-Newton and a cost term for IPOPT.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.linalg import expm

from cobra_cli.codegen import NumpyCall, compile_functions
from cobra_cli.config import load_settings
from cobra_cli.io import silence_c_stdout
from cobra_cli.robot.body_model import BodyModelSettings, body_expr
from cobra_cli.robot.cpg import CPGParams, CPGSettings, continuous_system
from cobra_cli.robot.description import RobotDescription

N_GAIT = 6
_BUILD_LOCK = threading.Lock()
#: b of the padding rows (A = 0) that fill a polygon up to max_polygon_sides: never active
PAD_B = 1e3
#: gauss-newton (default): condensed Gauss-Newton SQP (qpOASES on a small elastic QP per iteration);
#: ipopt: interior point on either formulation.
SOLVERS = ("ipopt", "gauss-newton")
GAIT_NAMES = ("pitch_amplitude", "yaw_amplitude", "phase_per_joint", "yaw_offset", "frequency_hz", "offset_gradient")


@dataclass(frozen=True)
class NMPCSettings:
    """configs/nmpc.yaml (documented there); the defaults are its values, but for the presets, which
    only the file lists."""

    horizon_steps: int = 25
    step_s: float = 0.12
    update_s: float = 0.5
    formulation: str = "condensed"
    solver: str = "gauss-newton"
    ipopt_hessian: str = "limited-memory"
    max_iter: int = 10
    tolerance: float = 1e-4
    gn_penalty: float = 1e3
    gait_lower: list[float] = field(default_factory=lambda: [0.2, 0.0, -1.0, -3.1416, 0.3, -3.1416])
    gait_upper: list[float] = field(default_factory=lambda: [0.6, 0.8, 1.0, 3.1416, 0.6, 3.1416])
    w_track: float = 1.0
    w_terminal: float = 4.0
    w_reg: float = 0.02
    w_yaw_amp: float = 0.01
    w_next: float = 1.0
    next_smoothing_m: float = 0.01
    w_heading: float = 1.0
    lookahead_m: float = 1.0
    corridor_margin_m: float = 0.03
    margin_ramp_s: float = 1.0
    transition_heading: bool = True
    safety_check_s: float = 3.0
    safety_resolves: int = 2
    max_com_height_m: float = 0.25
    servo_velocity_fraction: float = 0.8
    yaw_idle_rad: float = 0.0
    bridge_polygon: bool = True
    bridge_max_sides: int = 8
    bridge_grow_m: float = 0.03
    max_polygon_sides: int = 12
    multistart_every: int = 2
    multistart_keep: int = 2
    solve_threads: int = 2
    multistart_prune_iter: int = 0
    multistart_survivors: int = 2
    presets: dict[str, list[float]] = field(default_factory=dict)
    hold: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0])
    time_limit_s: float = 150.0
    time_limit_per_m_s: float = 10.0
    max_failures: int = 5
    codegen: bool = True
    codegen_flags: list[str] = field(default_factory=lambda: ["-O1"])
    model: BodyModelSettings = field(default_factory=BodyModelSettings)


def load_nmpc_settings(path=None) -> NMPCSettings:
    from cobra_cli.errors import InvalidInput

    s = load_settings(NMPCSettings, "nmpc", path)  # --config overrides configs/nmpc.yaml key by key
    if s.formulation not in ("lifted", "condensed"):
        raise InvalidInput(f"nmpc: formulation: must be 'lifted' or 'condensed', got {s.formulation!r}")
    if s.solver not in SOLVERS:
        raise InvalidInput(f"nmpc: solver: must be one of {', '.join(SOLVERS)}, got {s.solver!r}")
    if len(s.gait_lower) != N_GAIT or len(s.gait_upper) != N_GAIT:
        raise InvalidInput(f"nmpc: gait_lower/gait_upper: need {N_GAIT} values ({', '.join(GAIT_NAMES)})")
    for name, v in [("hold", s.hold), *((f"presets.{k}", v) for k, v in s.presets.items())]:
        if len(v) != N_GAIT:
            raise InvalidInput(f"nmpc: {name}: need {N_GAIT} gait numbers ({', '.join(GAIT_NAMES)}), got {len(v)}")
    return s


def solve_threads(s: NMPCSettings) -> int:
    """Threads of the Gauss-Newton multi-start: ``solve_threads``, capped by the CPUs and by the
    environment's COBRA_SOLVE_THREADS (the batch runner sets it to its threads per job)."""
    cap = os.environ.get("COBRA_SOLVE_THREADS", "").strip()
    n = min(int(s.solve_threads), os.cpu_count() or 1)
    if cap.isdigit() and int(cap) > 0:
        n = min(n, int(cap))
    return max(1, n)


class _GNKit:
    """One start's Gauss-Newton evaluators: residual + Jacobian (gn) and residual (gn0) functions and the
    elastic QPs by number of constraint rows, each on its own numpy buffers (codegen.NumpyCall is not
    safe to share between threads, and qpOASES hot-starts from the last QP it solved)."""

    def __init__(self, gn: ca.Function, gn0: ca.Function, nd: int):
        self.gn, self.gn0, self.nd = NumpyCall(gn), NumpyCall(gn0), nd
        self._qps: dict[int, NumpyCall] = {}

    def qp(self, m: int) -> NumpyCall:
        """The elastic QP of the Gauss-Newton step over (d, s) (nd + 1 variables) with m constraint rows."""
        if m not in self._qps:
            nv = self.nd + 1
            H = ca.DM.ones(nv, nv)
            # qpOASES prints its licence banner on construction; one thread at a time redirects fd 1
            with _BUILD_LOCK, silence_c_stdout():
                self._qps[m] = NumpyCall(ca.conic(
                    "gnqp", "qpoases", {"h": H.sparsity(), "a": ca.DM.ones(m, nv).sparsity()},
                    {"printLevel": "none", "error_on_fail": False},
                ))
        return self._qps[m]


def gait_vectors(g, desc: RobotDescription):
    """Gait numbers g = (A_pitch, A_yaw, Omega, delta, f, delta_grad) (6,) -> CPG inputs
    u = [a (n); omega (n); phi (n-1)] through the gait library's one map
    (:func:`cobra_cli.robot.gaits.gait_vectors`, amplitude taper zero; delta_grad is its offset_gradient,
    which turns the body in place when the two halves sidewind in opposite directions).
    numpy arrays in, numpy out; CasADi SX in, SX column out."""
    from cobra_cli.robot import gaits

    a, om, ph = gaits.gait_vectors(desc, g[0], g[1], g[2], g[3], g[4], 0.0, g[5])
    if isinstance(g, (ca.SX, ca.MX)):
        return ca.vertcat(a, om, ph)
    return np.concatenate([np.ravel(a), np.ravel(om), np.ravel(ph)]).astype(float)


def gait_params(g, desc: RobotDescription) -> CPGParams:
    return CPGParams.from_vector(gait_vectors(np.asarray(g, float), desc), desc.n_joints)


def margin_schedule(N: int, h: float, margin: float, ramp_s: float, v0: float = 0.0) -> np.ndarray:
    """(N,) corridor margin of each step (A c <= b - m_k; step k's box is sampled at t_k = (k + 1/2) h).

    Constraint tightening: m_k = margin * min(1, t_k / ramp_s) - max(v0, 0) * max(0, 1 - t_k / ramp_s):
    the margin grows from 0 to ``margin`` over the first ``ramp_s`` seconds, so that a box already closer
    to a wall than ``margin`` (the plant is not the optimiser's smoothed model) is still a feasible start,
    and a box already ``v0`` > 0 outside is allowed that much at first and must be back inside by
    ``ramp_s``. ramp_s = 0: the constant margin everywhere."""
    t = (np.arange(N) + 0.5) * h
    if ramp_s <= 0:
        return np.full(N, float(margin))
    r = np.minimum(1.0, t / ramp_s)
    return margin * r - max(float(v0), 0.0) * (1.0 - r)


def _corners(Pm, hd, hf, bc):
    """The four corners (2,) each of the box with centre Pm + R(hd) bc, half extents hf, heading hd."""
    c, sn = ca.cos(hd), ca.sin(hd)
    out = []
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        lx, ly = bc[0] + sx * hf[0], bc[1] + sy * hf[1]
        out.append(Pm + ca.vertcat(c * lx - sn * ly, sn * lx + c * ly))
    return out


@dataclass(frozen=True)
class NMPCSolution:
    """One solve: gait numbers g (6,) sent now (piece 1), the CPG inputs u (3n-1,), predicted CoM
    (N+1, 2) and heading (N+1,), objective, ok (usable), status string, solve time ms, number of starts
    tried, and all decision numbers w (nd,)."""

    g: np.ndarray
    u: np.ndarray
    com_pred: np.ndarray
    psi_pred: np.ndarray
    objective: float
    ok: bool
    status: str
    solve_ms: float
    starts: int
    w: np.ndarray


class NMPC:
    """The optimiser, built once (compiled or expanded) and called with the current state as parameters."""

    def __init__(self, desc: RobotDescription, cpg_settings: CPGSettings, settings: NMPCSettings):
        self.desc, self.cs, self.s = desc, cpg_settings, settings
        self.n = desc.n_joints
        self.N = settings.horizon_steps
        self.h = settings.step_s
        self.K = settings.max_polygon_sides
        self.lb = np.array(settings.gait_lower, float)
        self.ub = np.array(settings.gait_upper, float)
        # joint limits bound the amplitudes (robot limits)
        amax = float(min(np.min(np.abs(desc.q_min)), np.min(np.abs(desc.q_max))))
        self.ub[0] = min(self.ub[0], amax)
        self.ub[1] = min(self.ub[1], amax)
        if np.any(self.ub < self.lb):
            raise ValueError("nmpc: gait_upper must be >= gait_lower")
        self.nd = N_GAIT  # decision numbers: the gait numbers
        # per-number scale of the regulariser and the Levenberg-Marquardt term; a number with equal bounds
        # is fixed (the QP keeps its step at 0)
        self.gait_scale = np.where(self.ub - self.lb > 0, self.ub - self.lb, 1.0)
        self._build()
        self._n_solves = 0

    # ---- symbolic model ---------------------------------------------------------------------------
    def _step_maps(self):
        """(Ad, Bd) over one NMPC step h and (Ah, Bh) over h/2: exact ZOH of the linear CPG."""
        Ac, Bc = continuous_system(self.n, self.cs)
        nx, nu = Ac.shape[0], Bc.shape[1]
        M = np.zeros((nx + nu, nx + nu))
        M[:nx, :nx], M[:nx, nx:] = Ac, Bc
        out = []
        for T in (self.h, self.h / 2):
            E = expm(M * T)
            out += [E[:nx, :nx], E[:nx, nx:]]
        return out

    def _stage_function(self, Ac, Ad, Ah) -> ca.Function:
        """One NMPC step as an SX function (called N times from the MX graph: the C code and the VM
        instructions hold it once). (x_k, P_k, psi_k, alpha_k, B_h u_cur, B_h du, B_d u_cur, B_d du,
        B_c u_cur, B_c du, A, b) -> (x_k+1, P_k+1, psi_k+1, corridor and height rows (4K+1,),
        box (7,) = [midpoint CoM (2), box heading, half extents (2), box centre in the CoM frame (2)])."""
        s, n, h, K = self.s, self.n, self.h, self.K
        S = ca.SX.sym
        xs, P, psi, alpha = S("x", 3 * n), S("P", 2), S("psi"), S("alpha")
        Bh0, Bhd, Bd0, Bdd = S("Bh0", 3 * n), S("Bhd", 3 * n), S("Bd0", 3 * n), S("Bdd", 3 * n)
        Bc0, Bcd, A, b, mk = S("Bc0", n), S("Bcd", n), S("A", K, 2), S("b", K), S("margin")
        An, bn = S("A_next", K, 2), S("b_next", K)
        xk = ca.DM(Ah) @ xs + Bh0 + alpha * Bhd  # CPG state at the step's midpoint (exact ZOH)
        xn = ca.DM(Ad) @ xs + Bd0 + alpha * Bdd
        th, r, rd = xk[:n], xk[n : 2 * n], xk[2 * n :]
        thd = ca.DM(Ac[:n]) @ xk + Bc0 + alpha * Bcd
        q = r * ca.sin(th)  # eq. (8)
        qd = rd * ca.sin(th) + r * thd * ca.cos(th)
        # the links' motion over the whole step (body_expr ``step``): the joints at its two ends
        step = (xs[n : 2 * n] * ca.sin(xs[:n]), xn[n : 2 * n] * ca.sin(xn[:n]), h) if s.model.uses_step() else None
        tw, thp, half, _C, height, bc = body_expr(q, qd, self.desc, s.model, smooth=True, step=step)
        # the twist at the midpoint, integrated with the midpoint heading
        v, wz = tw[0:2], tw[2]
        pm = psi + 0.5 * h * wz
        Rm = ca.vertcat(ca.horzcat(ca.cos(pm), -ca.sin(pm)), ca.horzcat(ca.sin(pm), ca.cos(pm)))
        Pn = P + h * (Rm @ v)
        Pmid = 0.5 * (P + Pn)
        corners = _corners(Pmid, pm + thp, half, bc)
        cin = [A @ c - b + mk for c in corners]  # this step's margin
        cin.append(height - s.max_com_height_m)  # the body stays low (no standing on end)
        box = ca.vertcat(Pmid, pm + thp, half[0:2], bc)
        return ca.Function("nmpc_stage", [xs, P, psi, alpha, Bh0, Bhd, Bd0, Bdd, Bc0, Bcd, A, b, mk, An, bn],
                           [xn, Pn, psi + h * wz, ca.vertcat(*cin), box])

    def _build(self):
        s, n, N, h, K = self.s, self.n, self.N, self.h, self.K
        Ac, Bc = continuous_system(self.n, self.cs)
        X = ca.MX  # an MX graph of N calls to one SX stage function (compact VM and C code)
        g = X.sym("g", self.nd)  # the gait numbers
        x0 = X.sym("x_cpg0", 3 * n)
        c0 = X.sym("com0", 2)
        psi0 = X.sym("psi0")
        pdes = X.sym("p_des", 2, N)  # step k's tracked point (a look-ahead point repeated, or a reference path)
        A = X.sym("A", K, 2 * N)  # step k's corridor polygon: A[:, 2k:2k+2], b[:, k] (switch_polygon)
        b = X.sym("b", K, N)
        An = X.sym("A_next", K, 2)  # the next corridor polygon (the active one when there is none)
        bn = X.sym("b_next", K)
        psides = X.sym("psi_des", N)  # step k's reference heading of the box (period pi: the box is symmetric)
        rwpsi = X.sym("rw_psi", N)  # sqrt of its weight per step (0: no heading reference)
        gprev = X.sym("g_prev", N_GAIT)
        ucur = X.sym("u_cur", 3 * n - 1)
        margins = X.sym("margins", N)  # corridor margin per step (margin_schedule: tightening, recovery)
        # The new inputs reach the CPG as the rate-limited ramp of CPGSchedule.then (configs/cpg.yaml):
        # predicted as u_k = u_cur + min(1, t_k / T_ramp) (u - u_cur), T_ramp = max_i |du_i| / rate_i,
        # held over each 0.1 s step (exact ZOH steps of the CPG; the real ramp moves every 0.02 s).
        # An SX function: its derivative through the max (ties between joints) is SX's, as before.
        rp = self.cs.ramp
        rate = ca.DM(np.concatenate([np.full(n, rp.amplitude_rate), np.full(n, rp.frequency_rate),
                                     np.full(n - 1, rp.phase_rate)]))
        Ad, Bd, Ah, Bh = (ca.DM(M) for M in self._step_maps())
        gs, us = ca.SX.sym("g", N_GAIT), ca.SX.sym("u_cur", 3 * n - 1)
        dus = gait_vectors(gs, self.desc) - us
        # B u_k = B u_cur + alpha_k B du: the input products once, not per step (fewer instructions)
        inputs = ca.Function("nmpc_inputs", [gs, us], [
            ca.mmax(ca.sqrt(dus * dus + 1e-10) / rate),
            Bh @ us, Bh @ dus, Bd @ us, Bd @ dus, (ca.DM(Bc) @ us)[:n], (ca.DM(Bc) @ dus)[:n]])
        T_ramp, Bh0, Bhd, Bd0, Bdd, Bc0, Bcd = inputs(g, ucur)
        stage = self._stage_function(Ac, Ad, Ah)

        def chain(Pv=None, Sv=None):
            """Run the N stages; with Pv (2, N), Sv (1, N) (lifted), each stage starts from the decision
            variables and the gaps to the predictions are returned. -> (P list, psi list, cin, boxes, gaps)."""
            xs, Pk, psik = x0, c0, psi0
            Ps, Ss, cin, boxes, gaps = [], [], [], [], []
            for k in range(N):
                alpha = ca.fmin(1, (k + 0.5) * h / (T_ramp + 1e-6))  # u_k = u_cur + alpha_k du
                xs, Pn, psin, ck, bx = stage(xs, Pk, psik, alpha, Bh0, Bhd, Bd0, Bdd, Bc0, Bcd, A[:, 2 * k : 2 * k + 2],
                                          b[:, k], margins[k], An, bn)
                if Pv is not None:
                    gaps.append(ca.vertcat(Pv[:, k] - Pn, Sv[0, k] - psin))  # eq. (9) prediction, gap form
                    Pn, psin = Pv[:, k], Sv[0, k]
                Ps.append(Pn)
                Ss.append(psin)
                cin.append(ck)
                boxes.append(bx)
                Pk, psik = Pn, psin
            return Ps, Ss, cin, boxes, gaps

        lifted = s.formulation == "lifted"
        PS = X.sym("P_psi", 3, N)  # lifted: column k = (P_com,k+1, psi_k+1); w = [g; vec(PS)]
        Ps, Ss, cons_in, boxes, cons_eq = chain(PS[0:2, :], PS[2:3, :]) if lifted else chain()
        w_list = [g, ca.vec(PS)] if lifted else [g]
        J = 0
        res = []  # least-squares residuals: J = ||res||^2 (Gauss-Newton)
        for k in range(N):
            wk = s.w_track + (s.w_terminal if k == N - 1 else 0.0)
            J += wk * ca.sumsqr(Ps[k] - pdes[:, k])
            res.append(np.sqrt(wk) * (Ps[k] - pdes[:, k]))
            hres = rwpsi[k] * ca.sin(boxes[k][2] - psides[k])  # box heading to its reference, period pi
            J += hres**2
            res.append(hres)
        # Next-polygon fit: the terminal box's corners outside the NEXT corridor polygon, each row's excess
        # e = A_next c - b_next + margin through the smooth hinge (e + sqrt(e^2 + eps^2)) / 2 (-> max(e, 0)
        # as eps -> 0); zero when the box already fits (the next polygon is the active one at the end).
        eps = s.next_smoothing_m
        bx = boxes[N - 1]
        for cpt in _corners(bx[0:2], bx[2], bx[3:5], bx[5:7]):
            e = An @ cpt - bn + s.corridor_margin_m
            hinge = 0.5 * (e + ca.sqrt(e * e + eps * eps))
            res.append(np.sqrt(s.w_next) * hinge)
            J += s.w_next * ca.sumsqr(hinge)
        scale = ca.DM(self.gait_scale[:N_GAIT])
        res.append(np.sqrt(s.w_reg) * (g - gprev) / scale)  # toward the command in force
        res.append(np.sqrt(s.w_yaw_amp) * g[1])
        J += s.w_reg * ca.sumsqr((g - gprev) / scale) + s.w_yaw_amp * g[1] ** 2
        wv = ca.vertcat(*w_list)
        gcon = ca.vertcat(*(cons_eq + cons_in))
        self.n_eq = int(sum(c.numel() for c in cons_eq))
        self.n_in = int(sum(c.numel() for c in cons_in))
        pv = ca.vertcat(x0, c0, psi0, ca.vec(pdes), ca.vec(A), ca.vec(b), gprev, ucur, ca.vec(An), bn, psides, rwpsi, margins)
        nlp = {"x": wv, "f": J, "g": gcon, "p": pv}
        opts: dict = {}
        if s.solver == "ipopt":
            opts = {
                "expand": True,
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "max_iter": s.max_iter,
                    "tol": s.tolerance,
                    "acceptable_tol": 10 * s.tolerance,
                    "hessian_approximation": s.ipopt_hessian,
                    "warm_start_init_point": "yes",
                    "mu_init": 1e-3,
                    "sb": "yes",
                },
            }
        self.nw = wv.numel()
        self.pv_sym = pv
        mx: dict[str, ca.Function] = {}  # the functions the solve evaluates: compiled or expanded below
        if s.solver == "gauss-newton":
            if lifted:
                raise ValueError("solver gauss-newton needs formulation: condensed")
            r = ca.vertcat(*res)
            cin = ca.vertcat(*cons_in)
            seeds = ca.DM.eye(self.nd)  # forward mode, one direction per decision number
            rc = ca.vertcat(r, cin)
            Jrc = ca.jtimes(rc, g, seeds)  # one forward sweep for both blocks (two would repeat the shared part)
            nr = r.numel()
            mx["gn"] = ca.Function("gn", [g, pv], [r, Jrc[:nr, :], cin, Jrc[nr:, :]])
            mx["gn0"] = ca.Function("gn0", [g, pv], [r, cin])
            self.solver = None
        else:
            self.solver = ca.nlpsol("nmpc", s.solver, nlp, opts)
        # the problem as posed to nlpsol, so that another solver (or a compiled build) can be given it
        self.nlp, self.nlp_opts = nlp, opts
        # a condensed rollout for initial guesses and reporting
        Ps, Ss, cc, bxs, _ = (chain() if lifted else (Ps, Ss, cons_in, boxes, None))
        Ps, Ss = [c0, *Ps], [psi0, *Ss]
        mx["rollout"] = ca.Function("rollout", [g, pv], [ca.horzcat(*Ps), ca.horzcat(*Ss), ca.horzcat(*bxs)])
        # condensed inequality constraints of any g (max violation: feasibility of fallbacks)
        mx["violation"] = ca.Function("violation", [g, pv], [ca.mmax(ca.vertcat(*cc))])
        self.constraint_fun = ca.Function("cons", [wv, pv], [gcon]).expand()
        compiled = compile_functions(list(mx.values()), list(s.codegen_flags), "cobra_nmpc") if s.codegen else None
        self.compiled = compiled is not None
        fns = dict(zip(mx, compiled, strict=True)) if compiled else {k: f.expand() for k, f in mx.items()}
        self.rollout, self.violation_fun = fns["rollout"], fns["violation"]
        # the Gauss-Newton loop's functions on numpy buffers (no DM conversion, codegen.NumpyCall), one set
        # per start of the multi-start (_GNKit); the first one's are also self.gn_fun, self.gn_fun0
        self._gn_fns = (fns["gn"], fns["gn0"]) if "gn" in fns else None
        self._kits: list[_GNKit] = [_GNKit(*self._gn_fns, self.nd)] if self._gn_fns else []
        self._pool: ThreadPoolExecutor | None = None
        self.threads = solve_threads(s)
        self.gn_fun, self.gn_fun0 = (self._kits[0].gn, self._kits[0].gn0) if self._kits else (None, None)

    # ---- solve --------------------------------------------------------------------------------------
    def _padded(self, A, b):
        K = self.K
        A = np.asarray(A, float).reshape(-1, 2)
        b = np.asarray(b, float).ravel()
        if A.shape[0] > K:
            raise ValueError(f"corridor polygon has {A.shape[0]} sides, max_polygon_sides is {K}")
        Ap = np.zeros((K, 2))
        bp = np.full(K, PAD_B)
        Ap[: A.shape[0]], bp[: A.shape[0]] = A, b
        return Ap.ravel(order="F"), bp

    def _pack_params(self, x_cpg0, com0, psi0, p_des, A, b, g_prev, u_cur, A_next=None, b_next=None,
                     psi_des=None, v0=0.0, switch_step=None, margin_extra=0.0, w_heading=None):
        """The parameter vector; steps k >= switch_step (None: none) are constrained by the next polygon
        (A_next, b_next) instead of (A, b)."""
        Ap, bp = self._padded(A, b)
        Anp, bnp = (Ap, bp) if A_next is None else self._padded(A_next, b_next)
        N = self.N
        ks = N if switch_step is None else int(switch_step)
        Ak = [Anp if k >= ks else Ap for k in range(N)]  # each (2K,) column-major (K, 2)
        A_steps = np.concatenate(Ak)  # vec of (K, 2N): step k's two columns in turn
        b_steps = np.concatenate([bnp if k >= ks else bp for k in range(N)])
        pd, hd, rw = self.references(p_des, psi_des, w_heading)
        margins = self._margins(v0, margin_extra)
        return np.concatenate([x_cpg0, com0, [psi0], pd, A_steps, b_steps, g_prev, u_cur, Anp, bnp, hd, rw, margins])

    def references(self, p_des, psi_des=None, w_heading=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The references as parameters: p_des (2,) (one point for every step: the look-ahead point) or
        (N, 2) (step k's point: a reference trajectory along the horizon) -> (2N,) column-major; psi_des
        None (no heading term), a number (every step) or (N,) (NaN: none at that step) -> headings (N,)
        and the square roots of their weights (N,) (w_heading: default the setting, a number or (N,))."""
        N = self.N
        p = np.asarray(p_des, float)
        pd = np.tile(p.reshape(2, 1), (1, N)) if p.size == 2 else p.reshape(N, 2).T
        w = np.broadcast_to(np.asarray(self.s.w_heading if w_heading is None else w_heading, float), (N,))
        if psi_des is None:
            return pd.ravel(order="F"), np.zeros(N), np.zeros(N)
        h = np.broadcast_to(np.asarray(psi_des, float), (N,))
        on = np.isfinite(h)
        return pd.ravel(order="F"), np.where(on, h, 0.0), np.where(on, np.sqrt(np.maximum(w, 0.0)), 0.0)

    def _margins(self, v0: float = 0.0, margin_extra: float = 0.0) -> np.ndarray:
        """(N,) corridor margin per step (:func:`margin_schedule`; margin_extra added to corridor_margin_m)."""
        return margin_schedule(self.N, self.h, self.s.corridor_margin_m + margin_extra, self.s.margin_ramp_s, v0)

    def switch_step(self, g, p, A_next, b_next, margins) -> int | None:
        """The first step k at which the box predicted for gait numbers g lies inside (A_next, b_next) with
        that step's margin (margins (N,)), or None."""
        from cobra_cli.robot.rom import box_corners

        _, _, bx = self.rollout(self.decision(g), p)
        bx = np.asarray(bx)  # (7, N): midpoint CoM, heading, half extents, box centre
        corners = box_corners(bx[0:2].T, bx[2], bx[3:5].T, bx[5:7].T)  # (N, 4, 2)
        A_next, b_next = np.asarray(A_next, float), np.asarray(b_next, float)
        slack = np.min(b_next - corners @ A_next.T, axis=(1, 2))
        fits = np.nonzero(slack >= margins)[0]
        return int(fits[0]) if fits.size else None

    def decision(self, g) -> np.ndarray:
        """(nd,) decision numbers within the bounds from gait numbers g (6,)."""
        return np.clip(np.asarray(g, float).ravel()[: self.nd], self.lb, self.ub)

    def _initial_w(self, g0, p):
        if self.s.formulation == "condensed":
            return np.asarray(g0, float)
        P, S, _ = self.rollout(g0, p)
        P, S = np.asarray(P), np.asarray(S).ravel()
        w = [np.asarray(g0, float)]
        for k in range(self.N):
            w += [P[:, k + 1], [S[k + 1]]]
        return np.concatenate(w)

    def _gauss_newton_iterations(self, g, p, kit: _GNKit):
        """Condensed Gauss-Newton SQP with a Levenberg-Marquardt term and an elastic slack, as a generator:
        one yield per iteration (and one if max_iter is 0), (merit, (objective, g, max violation, status),
        done); :meth:`_gauss_newton_starts` runs it.

        Each iteration solves min ||r + Jr d||^2 + mu ||d / scale||^2 + rho s over (d, s), subject to
        c + Jc d <= s, s >= 0, lb <= g + d <= ub; the step is accepted if the merit ||r||^2 + rho max(c, 0)
        decreases, else mu grows. The status is "max_iter" until the loop ends otherwise. kit: the
        evaluators."""
        s = self.s
        rho = s.gn_penalty
        scale = self.gait_scale
        mu = 1e-3
        g = np.asarray(g, float).copy()

        def merit(gv, jacobian: bool):
            """(merit, ||r||^2, r, c, Jr, Jc) at gv; the Jacobians (None unless asked for) come from the
            same compiled evaluation as r and c (gn's r and c equal gn0's to the bit)."""
            if jacobian:
                r, Jr, c, Jc = kit.gn(gv, p)
            else:
                (r, c), Jr, Jc = kit.gn0(gv, p), None, None
            r, c = r.ravel(), c.ravel()
            return float(r @ r) + rho * max(float(np.max(c, initial=0.0)), 0.0), float(r @ r), r, c, Jr, Jc

        def result(status):
            return m0, (f0, g, float(np.max(c0, initial=0.0)), status)

        # the Jacobians at the present g are kept: a rejected step evaluates nothing again, and the trial
        # point's residual evaluation is also its Jacobian (needed if the step is accepted), but for the
        # last iteration's, which is never linearised
        m0, f0, r, c0, Jr, Jc = merit(g, s.max_iter > 0)
        if s.max_iter <= 0:
            yield *result("max_iter"), True
            return
        nd = self.nd
        # the QP's arrays, filled in place each iteration (the same numbers as building them anew)
        rows = np.flatnonzero(c0 > -0.5 * PAD_B)  # the padding rows (0 d <= 1e3) cannot bind: left out
        D = np.diag(1 / scale**2)
        H = np.zeros((nd + 1, nd + 1))
        H[nd, nd] = 1e-8
        q = np.empty(nd + 1)
        q[nd] = rho
        Aq = np.empty((rows.size, nd + 1))
        Aq[:, nd] = -1.0
        lbx, ubx = np.zeros(nd + 1), np.full(nd + 1, np.inf)
        qp = kit.qp(rows.size)
        for it in range(s.max_iter):
            H[:nd, :nd] = 2 * (Jr.T @ Jr) + 2 * mu * D
            q[:nd] = 2 * Jr.T @ r
            Aq[:, :nd] = Jc[rows]
            lbx[:nd], ubx[:nd] = self.lb - g, self.ub - g
            sol = qp(h=H, g=q, a=Aq, lba=-np.inf, uba=-c0[rows], lbx=lbx, ubx=ubx)
            d = sol[0].ravel()[:nd]  # output 0 of the conic: x
            if not np.all(np.isfinite(d)):
                yield *result("qp_failed"), True
                return
            gn = np.clip(g + d, self.lb, self.ub)
            m1, f1, r1, c1, Jr1, Jc1 = merit(gn, it + 1 < s.max_iter)
            if m1 < m0:
                small = np.max(np.abs(d) / scale) < 1e-4 or (m0 - m1) < s.tolerance * max(1.0, m0)
                g, m0, f0, r, c0, Jr, Jc = gn, m1, f1, r1, c1, Jr1, Jc1
                mu = max(mu / 3, 1e-6)
                if small:
                    yield *result("converged"), True
                    return
            else:
                mu *= 10
                if mu > 1e4:
                    yield *result("converged" if np.max(c0, initial=0) <= 1e-4 else "stalled"), True
                    return
            yield *result("max_iter"), it + 1 == s.max_iter

    def solve(self, x_cpg0, com0, psi0, p_des, A, b, g_prev, starts: list[np.ndarray], u_cur=None,
              A_next=None, b_next=None, psi_des=None, v0: float = 0.0, margin_extra: float = 0.0,
              w_heading=None, switch_polygon: bool = False) -> NMPCSolution:
        """Solve from each start (gait numbers (6,)); return the best feasible one. u_cur (3n-1,): the CPG
        input in force now (default: that of g_prev), from which the new one is ramped in. A_next (K', 2),
        b_next (K',): the next corridor polygon for the next-polygon fit term (default: the active one,
        which makes the term vanish). p_des: the tracked point (2,), or one per step (N, 2) (a reference
        trajectory over the horizon); psi_des: a reference heading for the box, one number or one per step
        (N,) (NaN: none at that step; weight w_heading, default the setting, or one per step; None: no
        heading term). v0: how far (m) the present box already lies outside the active polygon (<= 0:
        inside), which :func:`margin_schedule` allows at the first steps. margin_extra (m): added to
        corridor_margin_m (the closed loop's safety check re-solves with it). switch_polygon: the steps
        from the first one at which the first start's predicted box fits the next polygon are constrained
        by that polygon instead (the box may leave the active one once it is inside the next)."""
        u_cur = gait_vectors(np.asarray(g_prev, float), self.desc) if u_cur is None else np.asarray(u_cur, float)
        t0 = time.perf_counter()
        p = self._pack_params(x_cpg0, np.asarray(com0, float), float(psi0), np.asarray(p_des, float), A, b, g_prev,
                              u_cur, A_next, b_next, psi_des, v0, margin_extra=margin_extra, w_heading=w_heading)
        if switch_polygon and A_next is not None and len(starts):
            ks = self.switch_step(np.asarray(starts[0], float), p, A_next, b_next, self._margins(v0, margin_extra))
            if ks is not None:
                p = self._pack_params(x_cpg0, np.asarray(com0, float), float(psi0), np.asarray(p_des, float), A, b,
                                      g_prev, u_cur, A_next, b_next, psi_des, v0, switch_step=ks,
                                      margin_extra=margin_extra, w_heading=w_heading)
        lbw = np.full(self.nw, -np.inf)
        ubw = np.full(self.nw, np.inf)
        lbw[: self.nd], ubw[: self.nd] = self.lb, self.ub
        lbg = np.concatenate([np.zeros(self.n_eq), np.full(self.n_in, -np.inf)])
        ubg = np.zeros(self.n_eq + self.n_in)
        best = least = None
        statuses = []
        keep = int(self.s.multistart_keep)
        if self.solver is None and 0 < keep < len(starts):
            # screen: the first start (the warm start) plus the keep - 1 others of lowest merit at their start
            rho = self.s.gn_penalty

            def merit0(g0):
                r, c = (np.asarray(v).ravel() for v in self.gn_fun0(self.decision(g0), p))
                return float(r @ r) + rho * max(float(np.max(c, initial=0.0)), 0.0)

            rest = sorted(starts[1:], key=merit0)
            starts = [starts[0], *rest[: keep - 1]]
        if self.solver is None:
            results = self._gauss_newton_starts([self._initial_w(self.decision(g0), p) for g0 in starts], p)
        else:
            results = [self._nlp_start(self._initial_w(self.decision(g0), p), p, (lbw, ubw, lbg, ubg))
                       for g0 in starts]
        for f, w, viol, st in results:
            statuses.append(st)
            if np.all(np.isfinite(w)) and viol <= 1e-4 and (best is None or f < best[0]):
                best = (f, w)
            if np.all(np.isfinite(w)) and (least is None or viol < least[0]):
                least = (viol, w)
        ms = 1e3 * (time.perf_counter() - t0)
        self._n_solves += 1
        if best is None and least is not None:
            # Recovery: no start satisfies the constraints (typically the plant state is already outside
            # the model's feasible set). Accept the least-violating solution only if it violates them
            # less than the previous parameters would from this state; reported in the status.
            v_prev = float(self.violation_fun(self.decision(g_prev), p))
            v_new = float(self.violation_fun(least[1][: self.nd], p))
            if v_new < v_prev:
                return self._solution(least[1][: self.nd], p, float("nan"), True,
                                      f"recovery (violation {v_new:.3f} < {v_prev:.3f} m)", ms, len(starts))
        if best is None:
            return self._solution(self.decision(starts[0]), p, float("inf"), False, "; ".join(statuses), ms,
                                  len(starts))
        return self._solution(best[1][: self.nd], p, best[0], True, "; ".join(statuses), ms, len(starts))

    def _nlp_start(self, w0, p, bounds) -> tuple:
        """One start of the nlpsol solver (ipopt): (objective, w, max violation, status); an
        evaluation error (NaN) is a failed start (w all NaN)."""
        lbw, ubw, lbg, ubg = bounds
        try:
            res = self.solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        except RuntimeError as exc:
            return float("inf"), np.full(self.nw, np.nan), float("inf"), f"error: {exc}"
        w = np.asarray(res["x"]).ravel()
        gv = np.asarray(res["g"]).ravel()
        viol = max(
            float(np.max(np.abs(gv[: self.n_eq]), initial=0.0)),
            float(np.max(gv[self.n_eq :], initial=-1.0)),
        )
        return float(res["f"]), w, viol, str(self.solver.stats().get("return_status", ""))

    def _gauss_newton_starts(self, w0s: list[np.ndarray], p) -> list[tuple]:
        """:meth:`_gauss_newton_iterations` from each start in w0s, to the end; the results (objective, g,
        max violation, status) in start order.

        With ``multistart_prune_iter`` k > 0 and more than ``multistart_survivors`` m starts, every start
        runs k iterations, and only the m of lowest merit then (ties: the earlier start) run on to
        max_iter; the others' iterates after k iterations stay candidates. Start i always runs on
        evaluators i (_GNKit): qpOASES hot-starts each QP from the one its memory solved before, so a
        start's numbers depend on that history, and this keeps it the same whatever the thread count.
        With ``solve_threads`` > 1 the starts run in that many threads at once (the compiled functions
        and qpOASES release the GIL while they evaluate)."""
        while len(self._kits) < len(w0s):
            self._kits.append(_GNKit(*self._gn_fns, self.nd))
        runs = [self._gauss_newton_iterations(w0, p, kit) for w0, kit in zip(w0s, self._kits, strict=False)]
        last: list[tuple] = [(np.inf, None, False)] * len(runs)

        def advance(i: int, n: int) -> None:  # run i on by up to n iterations
            for _ in range(n):
                if last[i][2]:
                    return
                last[i] = next(runs[i])

        def run(idx: list[int], n: int) -> None:  # the runs idx on by up to n iterations, in threads
            if self.threads == 1 or len(idx) == 1:
                for i in idx:
                    advance(i, n)
                return
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="cobra-gn")
            list(self._pool.map(lambda i: advance(i, n), idx))

        k, m = int(self.s.multistart_prune_iter), int(self.s.multistart_survivors)
        idx = list(range(len(runs)))
        if 0 < k < self.s.max_iter and 0 < m < len(runs):
            run(idx, k)
            idx = sorted(sorted(idx, key=lambda i: last[i][0])[:m])  # the survivors
        run(idx, max(self.s.max_iter, 1))  # a run yields max_iter times (once if max_iter is 0)
        return [res for _merit, res, _done in last]

    def _solution(self, w, p, objective: float, ok: bool, status: str, ms: float, n_starts: int) -> NMPCSolution:
        """NMPCSolution of decision numbers w (nd,)."""
        g = np.asarray(w[:N_GAIT], float)
        P, S, _ = self.rollout(w, p)
        return NMPCSolution(g, gait_vectors(g, self.desc), np.asarray(P).T, np.asarray(S).ravel(), objective, ok,
                            status, ms, n_starts, np.asarray(w, float))
