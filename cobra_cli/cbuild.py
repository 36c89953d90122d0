"""C sources built once per machine into cached shared libraries (the NMPC's CasADi functions,
cobra_cli/codegen.py, and the corridor kernel, planning/corridor_kernel.c).

    build_shared(source: bytes, flags, prefix, what) -> Path | None

The library is named by the hash of its source, the flags and ``salt`` and kept in ``$COBRA_CACHE_DIR``
(default ``$XDG_CACHE_HOME/cobra`` or ``~/.cache/cobra``). It is built under a temporary name and
renamed, so two processes building the same source at once never load a half-written file. The machine's
C compiler is ``$CC`` (default ``cc``). Without one, or if the build fails, the result is None and one
line is logged; the callers then run their pure-Python fallback.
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

log = logging.getLogger(__name__)


def cache_dir() -> Path:
    if os.environ.get("COBRA_CACHE_DIR"):
        return Path(os.environ["COBRA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cobra"


def build_shared(source: bytes, flags: list[str], prefix: str, what: str, salt: str = "",
                 announce: bool = True) -> Path | None:
    """The shared library built from the C ``source`` with ``flags`` (cached); None if it cannot be
    built. ``what`` names it in the messages; ``announce``: say on stderr that a one-off build runs."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        log.warning("%s: no C compiler (%s) found; using the slower fallback", what, cc)
        return None
    key = hashlib.sha256(source + repr(flags).encode() + salt.encode()).hexdigest()[:20]
    out_dir = cache_dir()
    lib = out_dir / f"{prefix}-{key}.so"
    if lib.exists():
        return lib
    part = out_dir / f".{lib.name}.{os.getpid()}.part"
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="cobra-build-") as tmp:
            src = Path(tmp) / f"{prefix}.c"
            src.write_bytes(source)
            if announce:  # a one-off wait: say so (stderr, the progress channel)
                print(f"compiling {what} to C, once for this configuration ({len(source) // 1024} kB; cached in "
                      f"{out_dir}) ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            subprocess.run([cc, *flags, "-fPIC", "-shared", str(src), "-o", str(part), "-lm"],
                           check=True, capture_output=True, text=True)
        os.replace(part, lib)
        log.info("%s: compiled in %.1f s into %s", what, time.perf_counter() - t0, lib)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = (getattr(exc, "stderr", "") or str(exc)).strip()
        log.warning("%s: compiling failed (%s); using the slower fallback", what,
                    detail.splitlines()[-1] if detail else exc)
        with contextlib.suppress(OSError):
            part.unlink(missing_ok=True)
        return None
    return lib
