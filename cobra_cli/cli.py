"""The ``cobra`` command line: a thin typer shell that loads, calls a pipeline stage, and writes.

Errors go through one handler (:func:`main`): a :class:`~cobra_cli.errors.CobraError` becomes one
line ``error: ...`` on stderr and its exit code (2 invalid input, 1 could not plan); nothing else
is printed, and outputs are only ever written atomically.
"""

from __future__ import annotations

import logging
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from cobra_cli.errors import CobraError, InvalidInput

app = typer.Typer(
    help="COBRA snake-robot gait planner: map -> path -> corridor -> NMPC gait plan -> simulation -> export.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
log = logging.getLogger("cobra")


class Planner(str, Enum):
    astar = "astar"
    rrtconnect = "rrtconnect"
    rrtstar = "rrtstar"
    informedrrtstar = "informedrrtstar"
    bitstar = "bitstar"
    prmstar = "prmstar"


class Until(str, Enum):
    path = "path"
    corridor = "corridor"
    gait = "gait"


class Engine(str, Enum):
    kinematic = "kinematic"
    mujoco = "mujoco"


class ExportFormat(str, Enum):
    csv = "csv"
    json = "json"
    ros2 = "ros2"


class Units(str, Enum):
    rad = "rad"
    deg = "deg"
    ticks = "ticks"


ConfigOpt = Annotated[
    Optional[Path], typer.Option("--config", help="YAML file overriding configs/ sections (same keys).")
]


@app.callback()
def _root(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log progress details to stderr.")] = False,
) -> None:
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )


@app.command("check-map")
def check_map(maps: Annotated[list[Path], typer.Argument(help="Map files to validate.")]) -> None:
    """Validate obstacle maps and print a short summary of each (obstacles, free area, clearances)."""
    raise InvalidInput("check-map: not implemented yet")


@app.command()
def plan(
    map_file: Annotated[Path, typer.Argument(metavar="MAP", help="YAML obstacle map.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder for plan.json and plan.png.")] = Path(
        "out"
    ),
    until: Annotated[Until, typer.Option(help="Last pipeline stage to run.")] = Until.corridor,
    planner: Annotated[Planner, typer.Option(help="Nominal CoM path planner.")] = Planner.astar,
    seed: Annotated[int, typer.Option(help="Random seed (OMPL planners).")] = 1,
    time_limit: Annotated[float, typer.Option(help="OMPL planning time limit, seconds.")] = 1.0,
    config: ConfigOpt = None,
) -> None:
    """Plan a nominal CoM path, the convex safety corridor and (with --until gait) the NMPC gait."""
    raise InvalidInput("plan: not implemented yet")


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
