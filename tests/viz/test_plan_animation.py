"""`cobra plan --gif`: an animation of the gait plan (body, box, corridor)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cobra_cli.cli import app

MAP = str(Path(__file__).resolve().parents[2] / "maps" / "open_field.yaml")


@pytest.mark.slow
def test_plan_gif_shows_the_whole_run(tmp_path):
    from PIL import Image

    out, gif = tmp_path / "out", tmp_path / "plan.gif"
    res = CliRunner().invoke(app, ["plan", MAP, "--out", str(out), "--gif", str(gif)])
    assert res.exit_code == 0, res.output
    assert str(gif) in res.output
    im = Image.open(gif)
    assert im.n_frames >= 10  # 10 frames/s over the run (several seconds)
    assert im.size[0] >= 300 and im.size[1] >= 300
    assert not list(tmp_path.glob("*.tmp*")) and not list(tmp_path.glob(".*"))  # atomic write


def test_plan_gif_needs_the_gait_stage(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "cobra_cli", "plan", MAP, "--out", str(tmp_path / "o"),
                        "--until", "corridor", "--gif", str(tmp_path / "p.gif")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith("error: --gif") and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p.gif").exists() and not (tmp_path / "o").exists()
