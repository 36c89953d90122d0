"""CasADi functions compiled to C once and cached as a shared library (``codegen`` in configs/nmpc.yaml).

The NMPC's Gauss-Newton functions evaluate about 10x faster compiled than in CasADi's virtual machine
(measured: 0.67 against 7.0 ms for one residual + Jacobian evaluation, 25 steps). CasADi writes the C
(``CodeGenerator``), the machine's C compiler builds it (``$CC``, default ``cc``), and ``casadi.external``
loads it. The build and its cache are cobra_cli/cbuild.py's (named by the hash of the C source, the
flags and the CasADi version), so a given robot and NMPC configuration compiles once per machine.
Without a compiler, or if compiling fails, :func:`compile_functions` returns None and logs one line;
the caller then evaluates the functions in CasADi's virtual machine.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from cobra_cli.cbuild import build_shared


def compile_functions(funcs: list[ca.Function], flags: list[str], prefix: str = "cobra") -> list[ca.Function] | None:
    """The functions, same names and signatures, evaluated from compiled C; None if they cannot be compiled."""
    with tempfile.TemporaryDirectory(prefix="cobra-codegen-") as tmp:
        gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": False})
        for f in funcs:
            gen.add(f)
        gen.generate(tmp + os.sep)
        text = (Path(tmp) / f"{prefix}.c").read_bytes()
    lib = build_shared(text, list(flags), prefix, f"{prefix} (CasADi functions)", salt=ca.__version__)
    if lib is None:
        return None
    return [ca.external(f.name(), str(lib)) for f in funcs]


class NumpyCall:
    """A CasADi Function evaluated on numpy arrays through its buffer interface (``Function.buffer``).

    Calling a Function with numpy arguments converts every input to a DM and every output back, at about
    0.16 us per element: for the NMPC's Gauss-Newton Jacobian (825 x 6) the conversions took longer than
    the compiled evaluation itself (measured 3.1 ms per call against 1.2 ms here). The arguments are
    copied into preallocated float arrays, the Function writes its outputs' nonzeros into preallocated
    arrays, and each output is returned as a dense (rows, cols) numpy array, a fresh copy. Same numbers
    as the DM call: the same code runs on the same inputs.

    Positional or keyword arguments (the Function's input names); an omitted input is zero, a scalar
    fills its input; only inputs with a dense sparsity are accepted."""

    def __init__(self, f: ca.Function):
        self.f = f
        self.names = [f.name_in(i) for i in range(f.n_in())]
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"{f.name()}: input {self.names[i]} is not dense")
        self._ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._shapes = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        self._nz = []  # per output: None (dense, column-major) or (rows, cols) of its nonzeros
        for i in range(f.n_out()):
            sp = f.sparsity_out(i)
            self._nz.append(None if sp.is_dense() else (np.asarray(sp.row(), int), np.asarray(sp.get_col(), int)))
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self._ins):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self._outs):
            self._buf.set_res(i, memoryview(a))

    def __call__(self, *args, **kwargs) -> list[np.ndarray]:
        vals = dict(enumerate(args)) | {self.names.index(k): v for k, v in kwargs.items()}
        for i, a in enumerate(self._ins):
            a[:] = np.ravel(np.asarray(vals[i], float), order="F") if i in vals else 0.0
        self._eval()
        out = []
        for a, shape, nz in zip(self._outs, self._shapes, self._nz, strict=True):
            if nz is None:
                out.append(a.reshape(shape, order="F").copy())
            else:
                d = np.zeros(shape)
                d[nz] = a
                out.append(d)
        return out
