"""The ``cobra`` command line: a thin typer shell that loads, calls a pipeline stage, and writes.

Errors go through one handler (:func:`main`): a :class:`~cobra_cli.errors.CobraError` becomes one
line ``error: ...`` on stderr and its exit code (2 invalid input, 1 could not plan); nothing else
is printed, and outputs are only ever written atomically.
"""

from __future__ import annotations

import logging
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from cobra_cli.errors import CobraError

app = typer.Typer(
    help="COBRA snake-robot gait planner: map -> path -> corridor -> NMPC gait plan -> simulation -> export.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
log = logging.getLogger("cobra")


class Planner(StrEnum):
    astar = "astar"
    rrtconnect = "rrtconnect"
    rrtstar = "rrtstar"
    informedrrtstar = "informedrrtstar"
    bitstar = "bitstar"
    prmstar = "prmstar"


class Until(StrEnum):
    path = "path"
    corridor = "corridor"
    gait = "gait"


class Engine(StrEnum):
    kinematic = "kinematic"
    mujoco = "mujoco"


class ExportFormat(StrEnum):
    csv = "csv"
    json = "json"
    ros2 = "ros2"


class Units(StrEnum):
    rad = "rad"
    deg = "deg"
    ticks = "ticks"


ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="YAML file overriding configs/ sections (same keys).")
]


@app.callback()
def _root(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log progress details to stderr.")] = False,
) -> None:
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )


# ---- world commands (check-map, generate-map) -----------------------------------------------------
# ---- end world commands ------------------------------------------------------------------------------

# ---- planning commands (plan) ---------------------------------------------------------------------------
# ---- end planning commands -------------------------------------------------------------------------------

# ---- robot-model commands (gaits, simulate) ------------------------------------------------------------
# ---- end robot-model commands ----------------------------------------------------------------------------

# ---- mujoco commands (mjcf, validate-rom) --------------------------------------------------------------
# ---- end mujoco commands ---------------------------------------------------------------------------------

# ---- export commands (export-gait) ---------------------------------------------------------------------
# ---- end export commands ---------------------------------------------------------------------------------

# ---- batch commands (batch) ------------------------------------------------------------------------------
# ---- end batch commands ----------------------------------------------------------------------------------


def main() -> None:
    """Console entry point: run the app, turning project errors into one line and an exit code.

    Usage errors (unknown option, bad choice) are typer's own: a short usage message and exit 2.
    """
    try:
        app()
    except CobraError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        typer.echo("error: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
