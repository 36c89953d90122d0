"""Atomic output: every file is written to a temporary sibling and renamed into place,
so an interrupted or failed run never leaves a partial file behind."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM}


def _cannot_write(target: Path, exc: OSError):  # noqa: ANN202
    from cobra_cli.errors import InvalidInput

    return InvalidInput(f"{target}: cannot write: {exc.strerror or exc}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` only if the block succeeds.
    A folder that cannot be made or written, a full disk or a read-only file system becomes one
    InvalidInput line (``FILE: cannot write: ...``), with no temporary file left behind."""
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp", dir=target.parent)
    except OSError as exc:
        raise _cannot_write(target, exc) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp_path, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if isinstance(exc, OSError) and (exc.errno in _WRITE_ERRNOS or exc.filename in (str(tmp_path), str(target))):
            raise _cannot_write(target, exc) from None
        raise



@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a path, not yet existing, inside a temporary folder beside ``path``: the folder the block
    makes there is renamed onto ``path`` (absent, or an empty folder) only if the block succeeds; on any
    failure the temporary folder and everything in it are removed. Write errors become one InvalidInput
    line (``FOLDER: cannot write: ...``), as for :func:`atomic_path`."""
    import shutil

    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    except OSError as exc:
        raise _cannot_write(target, exc) from None
    inner = tmp / target.name
    try:
        yield inner
        os.replace(inner, target)  # replaces an empty folder; a non-empty one is an error (ENOTEMPTY)
        tmp.rmdir()
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise _cannot_write(target, exc) from None
        raise

def check_output(path: str | os.PathLike[str], folder: bool) -> Path:
    """Refuse, before any work starts, an output that cannot be written (InvalidInput, one line
    ``PATH: cannot write: ...``): an existing path of the wrong kind (a folder where a file goes, or the
    other way round), or a nearest existing parent that is not a folder or where no file can be made
    (probed with a temporary file, deleted at once). folder: the path is an output folder (else a
    file). Creates nothing else."""
    from cobra_cli.errors import InvalidInput

    p = Path(path)
    if p.exists() and folder != p.is_dir():
        raise InvalidInput(f"{p}: cannot write: {'exists and is not a folder' if folder else 'is a folder'}")
    anc = p if folder else p.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise InvalidInput(f"{p}: cannot write: {anc} is not a folder")
    try:  # a real probe: permission bits do not tell root, nor about read-only or virtual file systems
        with tempfile.TemporaryFile(dir=anc):
            pass
    except OSError as exc:
        raise InvalidInput(f"{p}: cannot write in {anc}: {exc.strerror or exc}") from None
    return p


def read_input_bytes(path: str | os.PathLike[str], what: str, expected: str) -> bytes:
    """The bytes of an input file; missing, unreadable files and folders become one InvalidInput line:
    ``FILE: <what> not found`` / ``FILE: is a directory, expected <expected>`` / ``FILE: cannot read``."""
    from cobra_cli.errors import InvalidInput

    p = Path(path)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise InvalidInput(f"{p}: {what} not found") from None
    except IsADirectoryError:
        raise InvalidInput(f"{p}: is a directory, expected {expected}") from None
    except OSError as exc:
        raise InvalidInput(f"{p}: cannot read: {exc.strerror}") from None


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def to_jsonable(obj: Any) -> Any:
    """Convert numpy arrays/scalars, dataclasses, tuples and paths to JSON types; NaN/inf become None."""
    import dataclasses

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: str | os.PathLike[str], obj: Any, indent: int | None = 1) -> Path:
    return write_text(path, json.dumps(to_jsonable(obj), indent=indent) + "\n")


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=dpi, format=target.suffix.lstrip(".") or "png", bbox_inches="tight")
    plt.close(fig)
    return target


@contextlib.contextmanager
def silence_c_stdout() -> Iterator[None]:
    """Send what C libraries print to file descriptor 1 inside the block to /dev/null (for example the
    copyright banner qpOASES prints when a solver is built), keeping the user's stdout clean."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


@contextlib.contextmanager
def captured_c_output() -> Iterator[list[str]]:
    """Capture what C and C++ libraries print to file descriptors 1 and 2 inside the block (OMPL's console
    handler prints there); the yielded list holds the non-empty lines once the block has ended."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    lines: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        for fd in saved:
            os.dup2(tmp.fileno(), fd)
        try:
            yield lines
        finally:
            for fd, keep in saved.items():
                os.dup2(keep, fd)
                os.close(keep)
            tmp.seek(0)
            lines.extend(ln.strip() for ln in tmp.read().decode("utf-8", "replace").splitlines() if ln.strip())


def stderr_progress(*columns, transient: bool = True):  # noqa: ANN201
    """A rich progress bar on stderr (stdout stays for results), with the given columns or rich's
    defaults."""
    from rich.console import Console
    from rich.progress import Progress

    return Progress(*columns, console=Console(stderr=True), transient=transient)
