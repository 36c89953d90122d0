"""Shared fixtures: the default primitive table (built once and cached on disk, as `cobra plan` does)."""

from __future__ import annotations

import pytest

from cobra_cli.planning.lattice.settings import load_lattice_settings


@pytest.fixture(scope="session")
def lattice_settings():
    return load_lattice_settings()


@pytest.fixture(scope="session")
def table(lattice_settings):
    from cobra_cli.planning.lattice.table import load_primitive_table
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.rom import load_rom_settings

    desc = load_description()
    return load_primitive_table(desc, load_gaits(desc=desc), load_cpg_settings(), load_rom_settings(),
                                lattice_settings)
