"""Shared fixtures: the default primitive table (built once and cached on disk, as `cobra plan` does)."""

from __future__ import annotations

import pytest

from cobra_cli.planning.lattice.settings import load_lattice_settings
from cobra_cli.planning.lattice.stage import default_table


@pytest.fixture(scope="session")
def lattice_settings():
    return load_lattice_settings()


@pytest.fixture(scope="session")
def table(lattice_settings):
    return default_table(lattice_settings)
