"""Every bundled map: `cobra plan MAP --until gait`, then `cobra export-gait --format rosbag` (MCAP and
SQLite 3) and the CSV export, and the checks of test_export_rosbag.check_bag (rosbags and mcap readers).

    python tests/export/check_bundled_bags.py OUT_DIR [MAP ...]

A plan already in OUT_DIR/<map>/plan.json is reused. Prints one line per map and storage; exits 1 on
the first failure. (Not a pytest module: planning every map takes minutes.)
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _checks():
    spec = importlib.util.spec_from_file_location("rosbag_checks", Path(__file__).with_name("test_export_rosbag.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules["rosbag_checks"] = mod
    spec.loader.exec_module(mod)
    return mod


def _cobra(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cobra_cli", *args], capture_output=True, text=True, cwd=ROOT)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(argv[0]).resolve()
    maps = [Path(m) for m in argv[1:]] or sorted((ROOT / "maps").glob("*.yaml"))
    t = _checks()
    for m in maps:
        d = out / m.stem
        plan = d / "plan.json"
        if not plan.exists():
            r = _cobra("plan", str(m), "--out", str(d), "--until", "gait")
            if r.returncode != 0:
                print(f"{m.stem}: cobra plan failed: {r.stderr.strip()}")
                return 1
        data = json.loads(plan.read_text())
        csv = d / "g.csv"
        r = _cobra("export-gait", str(plan), "-o", str(csv))
        if r.returncode != 0:
            print(f"{m.stem}: csv export failed: {r.stderr.strip()}")
            return 1
        _, q = t._csv(csv)
        for storage in ("mcap", "sqlite3"):
            bag = d / f"bag_{storage}"
            shutil.rmtree(bag, ignore_errors=True)
            r = _cobra("export-gait", str(plan), "--format", "rosbag", "-o", str(bag), "--storage", storage)
            if r.returncode != 0:
                print(f"{m.stem}: rosbag export failed: {r.stderr.strip()}")
                return 1
            counts = t.check_bag(bag, csv, data, storage=storage)
            _, msgs = t.read_rosbags(bag)
            err = np.abs(np.array([x.position for _, x in msgs["/joint_states"]]) - q).max()
            line = f"{m.stem:20s} {storage:7s} {sum(counts.values()):6d} messages ({counts['/joint_states']} joint states, "
            line += f"{counts.get('/tf', 0)} tf); rosbags max |q - csv| = {err:.1e} rad"
            if storage == "mcap":
                _, _, mm = t.read_mcap(bag)
                merr = np.abs(np.array([x.position for _, x in mm["/joint_states"]]) - q).max()
                line += f", mcap {merr:.1e} rad"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
