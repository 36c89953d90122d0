"""Compiled CasADi functions (cobra_cli/codegen.py): same values as CasADi's virtual machine, cached by
source, and a clean fall-back without a compiler; NumpyCall returns the DM call's numbers."""

from __future__ import annotations

import os
import shutil

import casadi as ca
import numpy as np
import pytest

from cobra_cli import codegen
from cobra_cli.codegen import NumpyCall

needs_cc = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler on this machine")


def _fun():
    x = ca.SX.sym("x", 3)
    return ca.Function("cg_test_f", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(x[2]) - x[0] ** 2)])


@needs_cc
def test_compiled_function_matches_the_virtual_machine_and_is_cached(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    f = _fun()
    (fc,) = codegen.compile_functions([f], ["-O1"], "cgtest")
    x = np.array([0.3, -1.2, 0.7])
    assert np.allclose(np.asarray(fc(x)).ravel(), np.asarray(f(x)).ravel(), rtol=0, atol=1e-14)
    libs = list(tmp_path.glob("cgtest-*.so"))
    assert len(libs) == 1 and not list(tmp_path.glob(".*part"))
    assert "compiling" in capsys.readouterr().err
    mtime = libs[0].stat().st_mtime_ns
    (fc2,) = codegen.compile_functions([f], ["-O1"], "cgtest")  # same source: the cached library
    assert libs[0].stat().st_mtime_ns == mtime and "compiling" not in capsys.readouterr().err
    assert float(fc2(x)[0]) == float(fc(x)[0])
    codegen.compile_functions([f], ["-O0"], "cgtest")  # other flags: another library
    assert len(list(tmp_path.glob("cgtest-*.so"))) == 2


def test_without_a_compiler_the_caller_is_told_to_use_the_virtual_machine(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert codegen.compile_functions([_fun()], ["-O1"], "cgtest") is None
    assert "no C compiler" in caplog.text
    assert not list(tmp_path.iterdir())


@needs_cc
def test_a_failing_compile_leaves_no_library(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    assert codegen.compile_functions([_fun()], ["-fno-such-flag-for-cobra"], "cgtest") is None
    assert "compiling failed" in caplog.text
    assert not list(tmp_path.glob("cgtest*")) and not list(tmp_path.glob(".*part"))


@needs_cc
@pytest.mark.slow
def test_nmpc_compiled_and_virtual_machine_agree():
    """The NMPC's Gauss-Newton functions compiled (default) and expanded into the VM (codegen: false)
    give the same residuals, Jacobians and constraints, and the same solve."""
    from dataclasses import replace

    from cobra_cli.control.nmpc import NMPC, gait_params, gait_vectors, load_nmpc_settings
    from cobra_cli.robot.cpg import CPG, load_cpg_settings
    from cobra_cli.robot.description import load_description

    desc, cs, s = load_description(), load_cpg_settings(), load_nmpc_settings()
    a, b = NMPC(desc, cs, s), NMPC(desc, cs, replace(s, codegen=False))
    assert a.compiled and not b.compiled
    g = np.asarray(s.presets["sidewind-left"], float)
    x = CPG(desc.n_joints, cs).initial_state(gait_params(g, desc), settled=True)
    A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    bb = np.array([3.0, 3.0, 3.0, 3.0])
    p = a._pack_params(x, np.zeros(2), 0.0, np.array([0.0, 1.5]), A, bb, g, gait_vectors(g, desc))
    for u, v in zip(a.gn_fun(g + 0.05, p), b.gn_fun(g + 0.05, p), strict=True):
        assert np.allclose(np.asarray(u), np.asarray(v), rtol=1e-9, atol=1e-9)
    sa = a.solve(x, np.zeros(2), 0.0, np.array([0.0, 1.5]), A, bb, g, [g])
    sb = b.solve(x, np.zeros(2), 0.0, np.array([0.0, 1.5]), A, bb, g, [g])
    assert sa.ok and sb.ok
    assert np.allclose(sa.g, sb.g, atol=1e-6)


def test_numpy_call_returns_what_the_dm_call_returns():
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2)
    # a dense matrix output, a sparse one (Jacobian with structural zeros) and a scalar
    f = ca.Function("f", [x, y], [ca.mtimes(y, x[:2]) * x[2], ca.jacobian(ca.vertcat(x[0] ** 2, x[1] * x[2]), x),
                                  ca.sum1(x)], ["x", "y"], ["a", "J", "s"])
    assert not f.sparsity_out(1).is_dense()
    fast = NumpyCall(f)
    rng = np.random.default_rng(3)
    for _ in range(3):  # buffers are reused between calls
        xv, yv = rng.normal(size=3), rng.normal(size=(2, 2))
        want = [np.asarray(v) for v in f(xv, yv)]
        for got in (fast(xv, yv), fast(y=yv, x=xv)):
            assert [g.shape for g in got] == [w.shape for w in want]
            for g, w in zip(got, want, strict=True):
                np.testing.assert_array_equal(g, w)
    first = fast(np.ones(3), np.eye(2))
    fast(np.zeros(3), np.zeros((2, 2)))
    np.testing.assert_array_equal(first[0], np.ones((2, 1)))  # a returned array is a copy
    # an omitted input is zero, a scalar fills its input
    np.testing.assert_array_equal(fast(x=2.0)[2], [[6.0]])
    np.testing.assert_array_equal(fast(x=2.0)[0], np.zeros((2, 1)))
    with pytest.raises(ValueError, match="not dense"):
        NumpyCall(ca.Function("g", [ca.SX.sym("s", ca.Sparsity.diag(2))], [ca.SX(1)]))


@needs_cc
@pytest.mark.parametrize("rule", ["plane", "hull"])
def test_compiled_smooth_body_model_gives_the_virtual_machine_numbers(tmp_path, monkeypatch, rule):
    import dataclasses

    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.robot.body_model import BodyModel
    from cobra_cli.robot.description import load_description

    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    desc = load_description()
    m = dataclasses.replace(load_nmpc_settings().model, ground_rule=rule)
    vm, cc = BodyModel(desc, m), BodyModel(desc, m, ["-O1"])
    assert cc._smooth_base is not cc.smooth_fun  # compiled (an external function)
    rng = np.random.default_rng(5)
    Q, Qd = rng.normal(0, 0.3, (desc.n_joints, 7)), rng.normal(0, 1.0, (desc.n_joints, 7))
    for a, b in zip(vm.smooth_map(7)(Q, Qd), cc.smooth_map(7)(Q, Qd), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


@needs_cc
def test_compiled_plant_body_model_gives_the_virtual_machine_numbers(tmp_path, monkeypatch):
    """Rule plane: the plants' exact form is a CasADi function too, compiled to the same numbers."""
    from cobra_cli.control.nmpc import load_nmpc_settings
    from cobra_cli.robot.body_model import BodyModel
    from cobra_cli.robot.description import load_description

    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    desc, s = load_description(), load_nmpc_settings()
    assert s.model.ground_rule == "plane"
    vm, cc = BodyModel(desc, s.model), BodyModel(desc, s.model, ["-O1"])
    assert cc._hard_base is not cc.hard_fun  # compiled (an external function)
    rng = np.random.default_rng(5)
    Q, Qd = rng.normal(0, 0.5, (desc.n_joints, 7)), rng.normal(0, 1.0, (desc.n_joints, 7))
    for a, b in zip(vm.hard_map(7)(Q, Qd), cc.hard_map(7)(Q, Qd), strict=True):
        np.testing.assert_array_equal(a, b)
