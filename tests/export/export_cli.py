"""`cobra export-gait` run in-process for the export tests, with cobra_cli.cli.main()'s error handling
(a CobraError becomes one line `error: ...` on stderr and its exit code)."""

from __future__ import annotations

import dataclasses

from typer.testing import CliRunner

from cobra_cli.cli import app
from cobra_cli.errors import CobraError


@dataclasses.dataclass
class Result:
    exit_code: int
    stdout: str
    stderr: str

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


def run_export(*args) -> Result:
    """Invoke ``cobra export-gait ARGS``; see test_real_entry_point for the installed script."""
    res = CliRunner().invoke(app, ["export-gait", *map(str, args)])
    if isinstance(res.exception, CobraError):
        return Result(res.exception.exit_code, res.stdout, res.stderr + f"error: {res.exception}\n")
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return Result(res.exit_code, res.stdout, res.stderr)


def ok(res: Result) -> Result:
    assert res.exit_code == 0, (res.exit_code, res.output)
    return res


def err_line(res: Result, code: int) -> str:
    """The one stderr line of a failed run with exit ``code`` (no traceback)."""
    assert res.exit_code == code, (res.exit_code, res.output)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.stderr, res.stderr
    return lines[0]
