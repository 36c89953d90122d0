"""Typed settings loaded from ``configs/*.yaml``.

Each stage declares its own frozen settings dataclass next to the code that uses it (for example
``planning.settings.PlanningSettings``) and loads it with :func:`load_settings`. Defaults live in the
YAML files under ``configs/``, not scattered through the code; a ``--config FILE`` option may point to
another file with the same keys. Unknown keys, wrong types and non-finite numbers are refused with
one clear line (:class:`~cobra_cli.errors.InvalidInput`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from cobra_cli.errors import InvalidInput, yaml_number_hint

T = TypeVar("T")

#: Folder with the default configuration files; ``COBRA_CONFIG_DIR`` overrides it.
CONFIG_DIR = Path(os.environ.get("COBRA_CONFIG_DIR", Path(__file__).resolve().parent.parent / "configs"))


def config_path(name: str) -> Path:
    """Path of ``configs/<name>.yaml``."""
    return CONFIG_DIR / f"{name}.yaml"


def read_yaml(path: str | os.PathLike[str], what: str = "file") -> Any:
    """Read a YAML file with ``yaml.safe_load`` semantics; any failure becomes one InvalidInput line."""
    from cobra_cli.io import read_input_bytes

    p = Path(path)
    raw = read_input_bytes(p, what, f"a YAML {what}")
    if b"\x00" in raw:
        raise InvalidInput(f"{p}: binary data, expected a YAML {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidInput(f"{p}: not UTF-8 text, expected a YAML {what}") from None
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        line = f":{exc.problem_mark.line + 1}" if exc.problem_mark is not None else ""
        raise InvalidInput(f"{p}{line}: not valid YAML: {exc.problem}") from None
    except yaml.YAMLError as exc:
        raise InvalidInput(f"{p}: not valid YAML: {exc}") from None
    except (ValueError, TypeError, IndexError, OverflowError, RecursionError) as exc:
        # PyYAML's constructors raise plain Python errors on some malformed scalars
        # (``!!float`` with no value, ``2001-02-30``): still one line, still invalid input.
        raise InvalidInput(f"{p}: not valid YAML: {type(exc).__name__}: {exc}") from None


def suggest(key: str, valid: typing.Iterable[str]) -> str:
    """' (did you mean 'x'?)' for the nearest valid key, or ''."""
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except InvalidInput as exc:
                errors.append(str(exc))
        raise InvalidInput(errors[0] if errors else f"{where}: invalid value {value!r}")
    if typing.get_origin(tp) is typing.Literal:
        if value not in args:
            raise InvalidInput(f"{where}: must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, where)
    if tp is bool:
        if not isinstance(value, bool):
            raise InvalidInput(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidInput(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidInput(f"{where}: expected a number, got {value!r}{yaml_number_hint(value)}")
        if not math.isfinite(float(value)):
            raise InvalidInput(f"{where}: must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise InvalidInput(f"{where}: expected a string, got {value!r}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise InvalidInput(f"{where}: expected a list, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise InvalidInput(f"{where}: expected {len(args)} values, got {len(value)}")
            return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
        item = args[0] if args else Any
        out = [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise InvalidInput(f"{where}: expected a mapping, got {value!r}")
        kt, vt = args if args else (Any, Any)
        return {_coerce(k, kt, where): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    return value


def from_mapping(cls: type[T], data: Any, where: str) -> T:
    """Build dataclass ``cls`` from a mapping, refusing unknown keys and wrong types."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InvalidInput(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise InvalidInput(f"{where}: unknown key '{key}'{suggest(key, fields)}")
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _coerce(data[name], hints[name], f"{where}.{name}" if where else name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise InvalidInput(f"{where}: missing key '{name}'")
    return cls(**kwargs)


def override(obj: T, data: Any, where: str) -> T:
    """Settings ``obj`` with the keys of mapping ``data`` replaced: a nested settings section key by key,
    any other value whole (lists and mappings such as presets are replaced, not merged); unknown keys
    and wrong types are refused as in :func:`from_mapping`."""
    if data is None:
        return obj
    if not isinstance(data, dict):
        raise InvalidInput(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(type(obj))
    fields = {f.name for f in dataclasses.fields(obj)}
    changes = {}
    for key, value in data.items():
        if key not in fields:
            raise InvalidInput(f"{where}: unknown key '{key}'{suggest(key, fields)}")
        w = f"{where}.{key}" if where else key
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current) and isinstance(value, dict):
            changes[key] = override(current, value, w)
        else:
            changes[key] = _coerce(value, hints[key], w)
    return dataclasses.replace(obj, **changes)


def load_settings(cls: type[T], name: str, path: str | os.PathLike[str] | None = None) -> T:
    """Load settings dataclass ``cls`` from ``configs/<name>.yaml``, overridden by ``path`` (--config).

    The override file may hold several sections; if it has a top-level key ``name`` that section is
    used, otherwise the whole file (a file of other stages' sections only leaves this stage as it is).
    It overrides configs/<name>.yaml key by key (:func:`override`): keys it does not name keep the
    configs/ value.
    """
    base_path = config_path(name)
    base = from_mapping(cls, read_yaml(base_path, what="config file"), str(base_path))
    if path is None:
        return base
    p = Path(path)
    data = read_yaml(p, what="config file")
    if isinstance(data, dict):
        fields = {f.name for f in dataclasses.fields(cls)}
        if name in data and name not in fields:
            data = data[name]
        elif data and not (set(data) & fields) and all(isinstance(v, dict) for v in data.values()):
            return base  # a file of other stages' sections only
    return override(base, data, str(p))


# ---- a --config file of several sections ------------------------------------------------------------------
#: Sections a --config file may hold: the configs/ files that commands read through --config (each command
#: reads the ones its stages use; a section for another command is left to that one).
SECTIONS = ("batch", "cpg", "export", "generate", "lattice", "mujoco", "nmpc", "planning", "rom", "sim", "world")
#: configs/ files given with their own option, not --config
_OWN_OPTION = {"cobra": "the robot description: --robot", "gaits": "the gait presets: --gaits"}
#: the settings class of each section (module:class), to tell a file without sections from a misspelt one
_SECTION_CLASS = {
    "batch": "cobra_cli.batch.runner:BatchSettings", "cpg": "cobra_cli.robot.cpg:CPGSettings",
    "export": "cobra_cli.export.trajectory:ExportSettings", "generate": "cobra_cli.world.generate:GenerateSettings",
    "mujoco": "cobra_cli.sim.mjcf:MujocoSettings", "nmpc": "cobra_cli.control.nmpc:NMPCSettings",
    "planning": "cobra_cli.planning.settings:PlanningSettings", "rom": "cobra_cli.robot.rom:ROMSettings",
    "sim": "cobra_cli.sim.kinematic:SimSettings", "world": "cobra_cli.world.mapfile:WorldSettings",
    "lattice": "cobra_cli.planning.lattice.settings:LatticeSettings",
}


def section_fields(name: str) -> set[str]:
    """The keys of section ``name``'s settings."""
    import importlib

    mod, cls = _SECTION_CLASS[name].split(":")
    return {f.name for f in dataclasses.fields(getattr(importlib.import_module(mod), cls))}


@dataclasses.dataclass(frozen=True)
class ConfigFile:
    """A checked --config file: ``path`` (None: no file), ``sectioned`` (top-level keys are SECTIONS) and
    ``flat``: the section a file without sections overrides (the command's main one)."""

    path: Path | None = None
    sectioned: bool = False
    flat: str | None = None

    def path_for(self, name: str) -> Path | None:
        """The file to pass to the loader of section ``name`` (``load_settings(cls, name, ...)``): the file
        when it has sections (the loader takes its section, or the defaults without one) or when it is
        the flat file of that section; else None (the configs/ defaults)."""
        if self.path is None or not (self.sectioned or name == self.flat):
            return None
        return self.path


def config_file(path: str | os.PathLike[str] | None, command: str, reads: typing.Iterable[str],
                flat: str | None = None) -> ConfigFile:
    """Check a --config file for ``command`` (whose stages read the sections ``reads``) before any work.

    A file of sections may hold any of SECTIONS (those ``command`` does not read are left to the commands
    that do); an unknown section, or one of configs/cobra.yaml or gaits.yaml (given with --robot and
    --gaits), is refused with one line (InvalidInput). A file without sections overrides ``flat`` (refused
    when ``command`` has no such section). Every stage of ``command`` that reads a section must get
    :meth:`ConfigFile.path_for` of it (or settings loaded from it)."""
    if path is None:
        return ConfigFile(None, False, flat)
    p = Path(path)
    data = read_yaml(p, what="config file")
    reads = tuple(reads)
    if data is None:
        return ConfigFile(p, True, flat)
    if not isinstance(data, dict):
        raise InvalidInput(f"{p}: expected a mapping of sections ({', '.join(reads)}), got {type(data).__name__}")
    sectioned = any(k in SECTIONS or k in _OWN_OPTION for k in data)
    if not sectioned and flat is not None and set(map(str, data)) & section_fields(flat):
        return ConfigFile(p, False, flat)  # the flat section's keys (its loader refuses any others)
    if not sectioned:
        key = next(iter(data))
        what = f"; or {flat} settings without a section" if flat is not None else ""
        raise InvalidInput(f"{p}: {key}: unknown section{suggest(str(key), SECTIONS)} (sections: "
                           f"{', '.join(SECTIONS)}{what}; `{command}` reads {', '.join(reads)})")
    for key, value in data.items():
        if key in _OWN_OPTION:
            raise InvalidInput(f"{p}: {key}: not read from --config ({_OWN_OPTION[key]})")
        if key not in SECTIONS:
            raise InvalidInput(f"{p}: {key}: unknown section{suggest(str(key), SECTIONS)} (sections: "
                               f"{', '.join(SECTIONS)}; `{command}` reads {', '.join(reads)})")
        if value is not None and not isinstance(value, dict):
            raise InvalidInput(f"{p}: {key}: expected a mapping of settings, got {type(value).__name__}")
    return ConfigFile(p, True, flat)
