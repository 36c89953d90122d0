"""The primitive table as the planner loads it: measured by the kinematic motion model (primitives.py) or
in MuJoCo (mujoco_table.py), cached on disk (pickle in cbuild.cache_dir(), keyed by a hash of everything
the table depends on, written atomically).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import pickle

from cobra_cli.cbuild import cache_dir
from cobra_cli.errors import InvalidInput
from cobra_cli.io import to_jsonable
from cobra_cli.planning.lattice.primitives import (
    COVER_CELL_M,
    TABLE_VERSION,
    PrimitiveTable,
    measure_model_table,
    table_gaits,
)
from cobra_cli.planning.lattice.settings import LatticeSettings
from cobra_cli.robot.cpg import CPGParams, CPGSettings
from cobra_cli.robot.description import RobotDescription
from cobra_cli.robot.rom import ROMSettings

log = logging.getLogger("cobra.lattice")


def table_key(desc: RobotDescription, params: dict[str, CPGParams], cpg_settings: CPGSettings,
              rom_settings: ROMSettings, settings: LatticeSettings, engine: str, extra=None) -> str:
    """Hash of everything the table depends on (robot, gait parameters, CPG, ROM, table settings, engine)."""
    table_fields = ("gaits", "reduced_gaits", "reduced_amplitudes", "warmup_cycles", "footprint_sample_step_m",
                    "footprint_simplify_m", "switch_settle_s", "multi_cycle_min_m", "multi_cycle_extra")
    blob = {
        "version": TABLE_VERSION,
        "engine": engine,
        "robot": to_jsonable(dataclasses.replace(desc, source="")),
        "gaits": {k: to_jsonable(v) for k, v in params.items()},
        "cpg": to_jsonable(cpg_settings),
        "rom": to_jsonable(rom_settings),
        "table": {k: to_jsonable(getattr(settings, k)) for k in table_fields},
        "extra": to_jsonable(extra),
    }
    return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:20]


def _read_cache(path) -> PrimitiveTable | None:
    try:
        with open(path, "rb") as fh:
            t = pickle.load(fh)
        return t if isinstance(t, PrimitiveTable) else None
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
        return None


def _write_cache(path, table: PrimitiveTable) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(f".{path.name}.{os.getpid()}.part")
        with open(part, "wb") as fh:
            pickle.dump(table, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(part, path)
    except OSError as exc:  # a read-only cache is not an error: the table is recomputed next time
        log.warning("lattice primitive table: cannot write the cache %s (%s)", path, exc)


def load_primitive_table(desc: RobotDescription, gaits: dict, cpg_settings: CPGSettings, rom_settings: ROMSettings,
                         settings: LatticeSettings, engine: str = "model", mujoco_settings=None) -> PrimitiveTable:
    """The primitive table (module docstring), from the disk cache when it holds this configuration.

    ``gaits``: {name: Gait} (robot/gaits.py load_gaits); engine "model" (kinematic motion model) or
    "mujoco" (the MuJoCo simulation with ``mujoco_settings``, MujocoSettings, required there)."""
    if engine not in ("model", "mujoco"):
        raise InvalidInput(f"lattice: engine: 'model' or 'mujoco', got {engine!r}")
    params = table_gaits(gaits, settings)
    extra = None
    if engine == "mujoco":
        if mujoco_settings is None:
            raise ValueError("load_primitive_table: engine 'mujoco' needs its mujoco_settings")
        extra = mujoco_settings
    key = table_key(desc, params, cpg_settings, rom_settings, settings, engine, extra)
    path = cache_dir() / f"lattice-{engine}-{key}.pkl"
    cached = _read_cache(path) if path.exists() else None
    if cached is not None and cached.key == key:
        return cached
    if engine == "model":
        prims = measure_model_table(desc, params, cpg_settings, rom_settings, settings)
    else:
        from cobra_cli.planning.lattice.mujoco_table import measure_mujoco_table

        prims = measure_mujoco_table(desc, params, cpg_settings, rom_settings, settings, mujoco_settings)
    from cobra_cli.planning.lattice.collision import disc_cover

    covers = tuple(disc_cover(p.footprint, COVER_CELL_M) for p in prims)
    table = PrimitiveTable(tuple(prims), tuple(params), dict(params), engine, key, covers=covers)
    _write_cache(path, table)
    return table
