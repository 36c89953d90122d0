"""benchmarks/bench_nmpc.py's helpers: the compiled nlpsol (CasADi code generation for nlpsol) and the
loop's polygon rows."""

from __future__ import annotations

import shutil
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from benchmarks import bench_nmpc  # pyproject's pytest pythonpath puts the repo root on sys.path
from cobra_cli.control.nmpc import load_nmpc_settings


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_compiled_nlpsol_solves_as_the_virtual_machine(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("COBRA_CACHE_DIR", str(tmp_path))
    x = ca.MX.sym("x", 2)
    p = ca.MX.sym("p")
    nlp = {"x": x, "p": p, "f": (x[0] - p) ** 2 + (x[1] - 2) ** 2 + ca.sin(x[0] * x[1]), "g": x[0] + x[1]}
    opts = {"expand": True, "print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}}
    compiled = bench_nmpc.compiled_nlpsol("ipopt", nlp, opts, ["-O1"])
    assert compiled is not None and list(tmp_path.glob("cobra_nmpc_ipopt-*.so"))
    vm = ca.nlpsol("vm", "ipopt", nlp, opts)
    args = {"x0": [0.0, 0.0], "p": 1.5, "lbg": -np.inf, "ubg": 2.0}
    a, b = compiled(**args), vm(**args)
    np.testing.assert_allclose(np.asarray(a["x"]), np.asarray(b["x"]), atol=1e-7)
    assert float(a["g"]) <= 2.0 + 1e-7


def test_loop_polygon_rows() -> None:
    s = load_nmpc_settings()
    assert bench_nmpc.loop_polygon_rows(s, 4) == (max(4, s.bridge_max_sides) if s.bridge_polygon else 4)
    assert bench_nmpc.loop_polygon_rows(replace(s, bridge_polygon=False), 5) == 5
    assert bench_nmpc.loop_polygon_rows(replace(s, bridge_polygon=True, bridge_max_sides=8), 11) == 11
    assert len(bench_nmpc.OPEN[0]) == 8 and len(bench_nmpc.CORRIDOR[0]) == 4
