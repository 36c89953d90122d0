"""Typed settings loader (cobra_cli.config) and the atomic writers (cobra_cli.io)."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from cobra_cli.config import from_mapping, load_settings, read_yaml
from cobra_cli.errors import InvalidInput
from cobra_cli.io import atomic_path, write_json


@dataclass(frozen=True)
class _Inner:
    gain: float = 1.0


@dataclass(frozen=True)
class _Settings:
    rate_hz: float = 200.0
    steps: int = 10
    solver: str = "ipopt"
    flags: list[bool] = field(default_factory=list)
    inner: _Inner = field(default_factory=_Inner)


def test_from_mapping_coerces_and_defaults():
    s = from_mapping(_Settings, {"rate_hz": 100, "inner": {"gain": 2}}, "x.yaml")
    assert s.rate_hz == 100.0 and isinstance(s.rate_hz, float)
    assert s.inner.gain == 2.0 and s.steps == 10


@pytest.mark.parametrize(
    "data, message",
    [
        ({"rate_hzz": 1.0}, "unknown key 'rate_hzz' (did you mean 'rate_hz'?)"),
        ({"steps": 1.5}, "expected an integer"),
        ({"steps": True}, "expected an integer"),
        ({"rate_hz": float("nan")}, "must be finite"),
        ({"solver": 3}, "expected a string"),
        ({"inner": {"gian": 1}}, "did you mean 'gain'"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_from_mapping_refuses(data, message):
    with pytest.raises(InvalidInput, match=re.escape(message)):
        from_mapping(_Settings, data, "x.yaml")


def test_read_yaml_errors(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\nb: 3\n")
    with pytest.raises(InvalidInput, match=r"bad\.yaml:\d+: not valid YAML"):
        read_yaml(bad)
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"\x00\x01\x02")
    with pytest.raises(InvalidInput, match="binary data"):
        read_yaml(binary)
    with pytest.raises(InvalidInput, match="not found"):
        read_yaml(tmp_path / "missing.yaml")
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(InvalidInput, match="not valid YAML"):
        read_yaml(unsafe)


def test_load_settings_override_section(tmp_path: Path, monkeypatch):
    import cobra_cli.config as config

    (tmp_path / "mine.yaml").write_text("steps: 7\nsolver: qrqp\nflags: [true, true]\ninner:\n  gain: 5\n")
    monkeypatch.setattr(config, "CONFIG_DIR", tmp_path)
    f = tmp_path / "over.yaml"
    f.write_text("mine:\n  steps: 3\nother:\n  x: 1\n")
    s = load_settings(_Settings, "mine", f)
    assert s.steps == 3 and s.solver == "qrqp" and s.inner.gain == 5.0  # the rest from configs/mine.yaml


def test_load_settings_override_merges_nested_sections_key_by_key(tmp_path: Path, monkeypatch):
    """--config names only what changes: a nested section keeps the configs/ values of the keys it does
    not name (before, those came from the dataclass defaults, which may lag behind configs/), while a
    list is replaced whole."""
    import cobra_cli.config as config

    (tmp_path / "mine.yaml").write_text("rate_hz: 50\nflags: [true, true]\ninner:\n  gain: 5\n")
    monkeypatch.setattr(config, "CONFIG_DIR", tmp_path)
    f = tmp_path / "over.yaml"
    f.write_text("flags: [false]\ninner: {}\n")
    s = load_settings(_Settings, "mine", f)
    assert s.rate_hz == 50.0 and s.flags == [False] and s.inner.gain == 5.0
    f.write_text("inner:\n  gian: 2\n")
    with pytest.raises(InvalidInput, match=r"over.yaml.inner: unknown key 'gian' \(did you mean 'gain'\?\)"):
        load_settings(_Settings, "mine", f)
    f.write_text("inner:\n  gain: fast\n")
    with pytest.raises(InvalidInput, match="inner.gain: expected a number"):
        load_settings(_Settings, "mine", f)


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path):
    target = tmp_path / "out" / "plan.json"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("boom")
    assert not target.exists()
    assert list(target.parent.iterdir()) == []


def test_write_json_numpy_and_nan(tmp_path: Path):
    p = write_json(tmp_path / "a.json", {"x": np.arange(3), "y": np.float64("nan"), "z": np.bool_(True)})
    assert json.loads(p.read_text()) == {"x": [0, 1, 2], "y": None, "z": True}


@pytest.mark.parametrize("text", ["mu: !!float\n", "a: 2001-02-30\n"])
def test_read_yaml_constructor_errors_are_invalid_input(tmp_path: Path, text: str):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(InvalidInput, match="not valid YAML"):
        read_yaml(f)


def test_atomic_write_uses_the_usual_file_mode(tmp_path: Path):
    import os

    p = write_json(tmp_path / "m.json", {"a": 1})
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_load_settings_file_of_other_sections_keeps_defaults(tmp_path: Path, monkeypatch):
    import cobra_cli.config as config

    (tmp_path / "mine.yaml").write_text("steps: 7\n")
    monkeypatch.setattr(config, "CONFIG_DIR", tmp_path)
    f = tmp_path / "over.yaml"
    f.write_text("other:\n  x: 1\n")
    assert load_settings(_Settings, "mine", f).steps == 7
    f.write_text("other:\n  x: 1\nstepz: 3\n")  # a stray key is still refused
    with pytest.raises(InvalidInput, match="unknown key 'other'"):
        load_settings(_Settings, "mine", f)


def _scalar_differences(a, b, prefix=""):
    import dataclasses

    out = []
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            out += _scalar_differences(x, y, f"{prefix}{f.name}.")
        elif isinstance(x, (bool, int, float, str)) and x != y:
            out.append(f"{prefix}{f.name}: dataclass {x!r}, configs {y!r}")
    return out


def test_dataclass_defaults_agree_with_configs():
    """Every scalar default in a settings dataclass is the value configs/<name>.yaml gives (tables such
    as presets or difficulty levels live in configs/ only): code that builds settings without the file,
    and the docstrings, then tell the same story."""
    from cobra_cli.batch.runner import BatchSettings
    from cobra_cli.control.nmpc import NMPCSettings
    from cobra_cli.export.trajectory import ExportSettings
    from cobra_cli.planning.settings import PlanningSettings
    from cobra_cli.robot.cpg import CPGSettings
    from cobra_cli.robot.rom import ROMSettings
    from cobra_cli.sim.kinematic import SimSettings
    from cobra_cli.sim.mjcf import MujocoSettings
    from cobra_cli.world.generate import GenerateSettings
    from cobra_cli.world.mapfile import WorldSettings

    pairs = [(PlanningSettings, "planning"), (ROMSettings, "rom"), (CPGSettings, "cpg"), (WorldSettings, "world"),
             (GenerateSettings, "generate"), (ExportSettings, "export"), (SimSettings, "sim"),
             (MujocoSettings, "mujoco"), (NMPCSettings, "nmpc"), (BatchSettings, "batch")]
    diffs = [f"{name}: {d}" for cls, name in pairs
             for d in _scalar_differences(from_mapping(cls, {}, name), load_settings(cls, name))]
    assert diffs == []
