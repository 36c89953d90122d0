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


def test_load_settings_override_section(tmp_path: Path):
    f = tmp_path / "over.yaml"
    f.write_text("mine:\n  steps: 3\nother:\n  x: 1\n")
    assert load_settings(_Settings, "mine", f).steps == 3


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
