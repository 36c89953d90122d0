"""Library code loads no settings by itself: settings are built once at the CLI edge (cobra_cli/cli.py) or
at batch's entry point from configs/ and --config, and passed down as objects. This test reads every
module under cobra_cli (AST, not text) and fails on any call of a settings loader outside the places
listed in ALLOWED, so a hidden load added anywhere else is caught."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import cobra_cli

PKG = Path(cobra_cli.__file__).resolve().parent
#: the loaders: config.load_settings, every load_<section>_settings, the robot file and the gait presets
LOADER = re.compile(r"^(load_settings|load_\w+_settings|load_description|load_gaits)$")

#: (module, enclosing function) -> why it may call a loader. A loader's own definition
#: (``load_<section>_settings`` calling ``load_settings``) is allowed by rule, not listed.
ALLOWED = {
    # the edge: every command loads its settings once, from configs/ and its --config file
    ("cli.py", "*"): "the CLI edge",
    # batch is a top layer; run_batch is its entry point (each map then runs the CLI in a worker process)
    ("batch/evaluate.py", "run_batch"): "batch's entry point",
    # the gait stage's settings bundle, a loader itself, called only from cli.py (`cobra plan`)
    ("control/stage.py", "GaitSettings.load"): "the gait stage's settings loader, called by the CLI",
    # not converted yet: the body's head/tail extent (body_extent, cached per robot file) read from the
    # robot file by the map reader, check-map, plan and the map generator
    ("world/mapfile.py", "_body_extent_cached"): "not yet converted (the robot file for body_extent)",
}


def _loader_calls(path: Path):
    """(enclosing qualified function name or '<module>', loader name, line) of every loader call."""
    found = []

    def walk(node, stack):
        for ch in ast.iter_child_nodes(node):
            if isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                walk(ch, [*stack, ch.name])
                continue
            if isinstance(ch, ast.Call):
                f = ch.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
                if name is not None and LOADER.match(name):
                    found.append((".".join(stack) or "<module>", name, ch.lineno))
            walk(ch, stack)

    walk(ast.parse(path.read_text(encoding="utf-8"), str(path)), [])
    return found


def _is_allowed(module: str, func: str, name: str) -> bool:
    if (module, "*") in ALLOWED or (module, func) in ALLOWED:
        return True
    own = func.rsplit(".", 1)[-1]
    return name == "load_settings" and re.fullmatch(r"load_\w+_settings", own) is not None


def test_no_module_but_the_edges_loads_settings():
    hidden = [f"{p.relative_to(PKG).as_posix()}:{line}: {func} calls {name}"
              for p in sorted(PKG.rglob("*.py"))
              for func, name, line in _loader_calls(p)
              if not _is_allowed(p.relative_to(PKG).as_posix(), func, name)]
    assert not hidden, "settings loaded outside the CLI edge (pass them in as objects):\n" + "\n".join(hidden)


def test_every_allowed_entry_still_loads():
    """An entry of ALLOWED whose load has gone is removed from it (the list stays exact)."""
    calls = {(p.relative_to(PKG).as_posix(), func) for p in PKG.rglob("*.py") for func, _, _ in _loader_calls(p)}
    stale = [k for k in ALLOWED if k[1] != "*" and k not in calls]
    assert not stale, f"ALLOWED entries that no longer load anything: {stale}"


def test_the_check_catches_a_hidden_load(tmp_path):
    """The scanner sees a loader called inside a library function, by name or as an attribute."""
    f = tmp_path / "m.py"
    f.write_text("from cobra_cli.robot import cpg\n\n\nclass A:\n    def run(self, s=None):\n"
                 "        s = s or cpg.load_cpg_settings()\n        return load_description()\n")
    calls = _loader_calls(f)
    assert [(c[0], c[1]) for c in calls] == [("A.run", "load_cpg_settings"), ("A.run", "load_description")]
    assert not any(_is_allowed("planning/m.py", func, name) for func, name, _ in calls)
    assert _is_allowed("sim/mjcf.py", "load_mujoco_settings", "load_settings")
    assert not _is_allowed("sim/mjcf.py", "load_mujoco_settings", "load_description")
