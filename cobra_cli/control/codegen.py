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
                print(f"compiling the NMPC to C, once for this configuration ({len(text) // 1024} kB; cached in "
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
