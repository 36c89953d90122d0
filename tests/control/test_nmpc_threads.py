"""The Gauss-Newton multi-start in threads (nmpc.solve_threads) and the loop's reuse of its Jacobians:
the same numbers whatever the thread count, and the same iterates as the plain loop that evaluates the
merit and the Jacobian separately."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cobra_cli.control.nmpc import NMPC, PAD_B, gait_params, gait_vectors, load_nmpc_settings
from cobra_cli.robot.cpg import CPG, load_cpg_settings
from cobra_cli.robot.description import load_description

DESC = load_description()
CS = load_cpg_settings()
OPEN = (np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]]), np.array([3.0, 3.0, 3.0, 3.0]))
CORRIDOR = (np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]]), np.array([2.0, 1.5, 0.15, 0.15]))


def _problems(s):
    """(x_cpg, com, psi, goal, A, b, g) from settled presets, in open space and in a 0.3 m corridor."""
    cpg = CPG(DESC.n_joints, CS)
    out = []
    for name in ("forward", "sidewind-left", "roll"):
        g = np.asarray(s.presets[name], float)
        x = cpg.initial_state(gait_params(g, DESC), settled=True)
        for goal, (A, b) in (((0.0, 1.5), OPEN), ((0.6, 0.0), CORRIDOR)):
            out.append((x, np.zeros(2), 0.0, np.array(goal), A, b, g))
    return out


@pytest.fixture(scope="module")
def settings():
    return replace(load_nmpc_settings(), max_polygon_sides=4)


def _multistart_runs(mpc, s):
    """Every problem solved twice from the warm start plus all presets (the second time the evaluators'
    QPs hot-start from the first), then once from the warm start alone."""
    out = []
    probs = _problems(s)
    for _ in range(2):
        for x, c0, psi0, goal, A, b, g in probs:
            starts = [g] + [np.asarray(v, float) for v in s.presets.values()]
            sol = mpc.solve(x, c0, psi0, goal, A, b, g, starts)
            out.append((sol.g, sol.status, sol.ok))
    for x, c0, psi0, goal, A, b, g in probs:
        sol = mpc.solve(x, c0, psi0, goal, A, b, g, [g])
        out.append((sol.g, sol.status, sol.ok))
    return out


def test_multistart_gives_the_same_numbers_in_one_or_two_threads(settings):
    one = NMPC(DESC, CS, replace(settings, solve_threads=1))
    two = NMPC(DESC, CS, replace(settings, solve_threads=2))
    assert one.threads == 1 and two.threads == min(2, __import__("os").cpu_count() or 1)
    a, b = _multistart_runs(one, settings), _multistart_runs(two, settings)
    assert len(a) == len(b) == 18
    for (ga, sa, oka), (gb, sb, okb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(ga, gb)
        assert sa == sb and oka == okb
    assert sum(ok for _, _, ok in a) >= 12  # not a comparison of failures: most solves succeed
    assert len(two._kits) == settings.multistart_keep  # one set of evaluators per start kept


def _reference_gauss_newton(mpc, g, p, kit):
    """The loop as it was written first: the merit at every trial point from the residual function gn0,
    the Jacobian evaluated afresh at the start of every iteration."""
    s = mpc.s
    rho, scale, mu, nd = s.gn_penalty, mpc.gait_scale, 1e-3, mpc.nd
    g = np.asarray(g, float).copy()

    def merit(gv):
        r, c = kit.gn0(gv, p)
        r, c = r.ravel(), c.ravel()
        return float(r @ r) + rho * max(float(np.max(c, initial=0.0)), 0.0), float(r @ r), c

    m0, f0, c0 = merit(g)
    status = "max_iter"
    for _ in range(s.max_iter):
        r, Jr, c, Jc = kit.gn(g, p)
        r, c = r.ravel(), c.ravel()
        H = np.zeros((nd + 1, nd + 1))
        H[:nd, :nd] = 2 * (Jr.T @ Jr) + 2 * mu * np.diag(1 / scale**2)
        H[nd, nd] = 1e-8
        q = np.concatenate([2 * Jr.T @ r, [rho]])
        rows = c > -0.5 * PAD_B
        Aq = np.hstack([Jc[rows], -np.ones((int(rows.sum()), 1))])
        lbx = np.concatenate([mpc.lb - g, [0.0]])
        ubx = np.concatenate([mpc.ub - g, [np.inf]])
        d = kit.qp(Aq.shape[0])(h=H, g=q, a=Aq, lba=-np.inf, uba=-c[rows], lbx=lbx, ubx=ubx)[0].ravel()[:nd]
        if not np.all(np.isfinite(d)):
            status = "qp_failed"
            break
        gn = np.clip(g + d, mpc.lb, mpc.ub)
        m1, f1, c1 = merit(gn)
        if m1 < m0:
            small = np.max(np.abs(d) / scale) < 1e-4 or (m0 - m1) < s.tolerance * max(1.0, m0)
            g, m0, f0, c0 = gn, m1, f1, c1
            mu = max(mu / 3, 1e-6)
            if small:
                status = "converged"
                break
        else:
            mu *= 10
            if mu > 1e4:
                status = "converged" if np.max(c0, initial=0) <= 1e-4 else "stalled"
                break
    return f0, g, float(np.max(c0, initial=0.0)), status


def test_gauss_newton_reuses_its_evaluations_without_changing_the_iterates(settings):
    mpc = NMPC(DESC, CS, replace(settings, solve_threads=1))
    # a second set of evaluators for the reference: the same QP history as the solver's start 0
    ref = type(mpc._kits[0])(*mpc._gn_fns, mpc.nd)
    statuses = set()
    for x, c0, psi0, goal, A, b, g in _problems(settings):
        p = mpc._pack_params(x, c0, psi0, goal, A, b, g, gait_vectors(g, DESC))
        for g0 in [g, *(np.asarray(v, float) for v in settings.presets.values())]:
            w0 = mpc.decision(g0)
            (f, w, viol, st), = mpc._gauss_newton_starts([w0], p)  # on the solver's evaluators 0
            fr, wr, violr, str_ = _reference_gauss_newton(mpc, w0, p, ref)
            np.testing.assert_array_equal(w, wr)
            assert (f, viol, st) == (fr, violr, str_)
            statuses.add(st)
    assert "max_iter" in statuses and len(statuses) >= 2  # both ways out of the loop were taken


@pytest.mark.parametrize("threads", [1, 2])
def test_pruned_multistart_runs_on_only_the_best_starts(settings, threads):
    """multistart_prune_iter k, multistart_survivors m: the m starts of lowest merit after k iterations
    end where an unpruned run from them ends; the others where a run of k iterations ends."""
    k, m = 2, 2
    rho = settings.gn_penalty
    for x, c0, psi0, goal, A, b, g in _problems(settings)[2:4]:
        # fresh solvers for each problem: their QPs' hot-start histories are then the same
        pruned = NMPC(DESC, CS, replace(settings, solve_threads=threads, multistart_prune_iter=k,
                                        multistart_survivors=m))
        full = NMPC(DESC, CS, replace(settings, solve_threads=1))
        short = NMPC(DESC, CS, replace(settings, solve_threads=1, max_iter=k))
        p = pruned._pack_params(x, c0, psi0, goal, A, b, g, gait_vectors(g, DESC))
        w0s = [pruned.decision(v) for v in [g, *settings.presets.values()]][:5]
        got, want_full, want_short = (mpc._gauss_newton_starts(w0s, p) for mpc in (pruned, full, short))
        merits = [f + rho * max(v, 0.0) for f, _, v, _ in want_short]
        survivors = sorted(sorted(range(len(w0s)), key=lambda i: merits[i])[:m])
        for i, res in enumerate(got):
            want = want_full[i] if i in survivors else want_short[i]
            np.testing.assert_array_equal(res[1], want[1])
            assert res[0] == want[0] and res[2] == want[2] and res[3] == want[3]
        assert any(not np.array_equal(want_full[i][1], want_short[i][1]) for i in survivors)  # k < the iterations run


def test_solve_threads_are_capped_by_the_cpus_and_the_environment(settings, monkeypatch):
    from cobra_cli.batch.runner import Job, _env
    from cobra_cli.control.nmpc import solve_threads

    cpus = __import__("os").cpu_count() or 1
    monkeypatch.delenv("COBRA_SOLVE_THREADS", raising=False)
    assert solve_threads(replace(settings, solve_threads=64)) == cpus
    assert solve_threads(replace(settings, solve_threads=0)) == 1
    monkeypatch.setenv("COBRA_SOLVE_THREADS", "1")
    assert solve_threads(replace(settings, solve_threads=2)) == 1
    monkeypatch.setenv("COBRA_SOLVE_THREADS", "junk")  # ignored
    assert solve_threads(replace(settings, solve_threads=1)) == 1
    job = Job(name="m", map_path="/m.yaml", run_dir="/r", threads=1)
    assert _env(job)["COBRA_SOLVE_THREADS"] == "1"  # batch jobs run their starts one after another
