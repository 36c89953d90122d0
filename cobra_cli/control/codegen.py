"""CasADi functions compiled to C once and cached as a shared library (``codegen`` in configs/nmpc.yaml).

The NMPC's Gauss-Newton functions evaluate about 10x faster compiled than in CasADi's virtual machine
(measured: 0.67 against 7.0 ms for one residual + Jacobian evaluation, 25 steps). CasADi writes the C
(``CodeGenerator``), the machine's C compiler builds it (``$CC``, default ``cc``), and ``casadi.external``
loads it. The library is named by the hash of its C source, the flags and the CasADi version, and kept
in ``$COBRA_CACHE_DIR`` (default ``$XDG_CACHE_HOME/cobra`` or ``~/.cache/cobra``), so a given robot and
NMPC configuration compiles once per machine. The library is built under a temporary name and renamed,
so two processes compiling the same functions at once do not see a half-written file. Without a
compiler, or if compiling fails, :func:`compile_functions` returns None and logs one line; the caller
then evaluates the functions in CasADi's virtual machine.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)


def cache_dir() -> Path:
    if os.environ.get("COBRA_CACHE_DIR"):
        return Path(os.environ["COBRA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cobra"


def compile_functions(funcs: list[ca.Function], flags: list[str], prefix: str = "cobra") -> list[ca.Function] | None:
    """The functions, same names and signatures, evaluated from compiled C; None if they cannot be compiled."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        log.warning("codegen: no C compiler (%s) found; the NMPC runs in CasADi's virtual machine (slower)", cc)
        return None
    with tempfile.TemporaryDirectory(prefix="cobra-codegen-") as tmp:
        gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": False})
        for f in funcs:
            gen.add(f)
        gen.generate(tmp + os.sep)
        src = Path(tmp) / f"{prefix}.c"
        text = src.read_bytes()
        key = hashlib.sha256(text + repr(flags).encode() + ca.__version__.encode()).hexdigest()[:20]
        out_dir = cache_dir()
        lib = out_dir / f"{prefix}-{key}.so"
        part = out_dir / f".{lib.name}.{os.getpid()}.part"
        if not lib.exists():
            try:
                out_dir.mkdir(parents=True, exist_ok=True)
                # a one-off wait of ~10 s: say so (stderr, the progress channel)
                print(f"compiling {prefix} (CasADi functions) to C, once for this configuration ({len(text) // 1024} kB; cached in "
                      f"{out_dir}) ...", file=sys.stderr, flush=True)
                t0 = time.perf_counter()
                subprocess.run([cc, *flags, "-fPIC", "-shared", str(src), "-o", str(part), "-lm"],
                               check=True, capture_output=True, text=True)
                os.replace(part, lib)
                log.info("codegen: compiled in %.1f s into %s", time.perf_counter() - t0, lib)
            except (OSError, subprocess.CalledProcessError) as exc:
                detail = getattr(exc, "stderr", "") or str(exc)
                log.warning("codegen: compiling failed (%s); the NMPC runs in CasADi's virtual machine",
                            detail.strip().splitlines()[-1] if detail.strip() else exc)
                with contextlib.suppress(OSError):
                    part.unlink(missing_ok=True)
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
