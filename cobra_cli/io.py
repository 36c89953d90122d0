"""Atomic output: every file is written to a temporary sibling and renamed into place,
so an interrupted or failed run never leaves a partial file behind."""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` only if the block succeeds."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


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


def stderr_progress(*columns, transient: bool = True):  # noqa: ANN201
    """A rich progress bar on stderr (stdout stays for results), with the given columns or rich's
    defaults."""
    from rich.console import Console
    from rich.progress import Progress

    return Progress(*columns, console=Console(stderr=True), transient=transient)
