"""Lattice search on the body-aware map families (gap-wall, corridor-entry, l-corridor, slalom).

One search per map, one at a time, timed as search_lattice reports it (checker and cost-to-go field built
inside, the primitive table loaded once before). ``make bench`` runs the first 10 held-out seeds
(configs/generate.yaml seeds.held_out; 3 with BENCH_QUICK=1); seeds 0-9 are the tuning seeds.

    PYTHONPATH=$PWD python -m benchmarks.bench_lattice_families [--seeds 0-9] [--kinds gap-wall,slalom]
        [--set heuristic_weight=3 ...]
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import os
import statistics

import numpy as np

from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.planning.lattice.settings import load_lattice_settings
from cobra_cli.world.generate import BODY_KINDS, generate_map, load_generate_settings
from cobra_cli.world.mapfile import load_world_settings

TITLE = "lattice search on the body-aware families (held-out seeds)"
NOTES = (
    "family/<kind>: one lattice search per generated map (moderate, the first held-out seeds of "
    "configs/generate.yaml), timed as search_lattice reports it (collision checker and cost-to-go fields "
    "built inside, the cached primitive table loaded once before); found = plans found; median_s / p95_s "
    "over the maps; predicted_median_s = the found plans' predicted traverse time. "
    "Target (issue): median <= 0.5 s, p95 <= 2 s."
)


def default_table(ls):
    """The primitive table of configs/ (cobra.yaml, gaits.yaml, cpg.yaml, rom.yaml) for the lattice settings
    ``ls``, built from settings loaded here (as `cobra plan` does at its edge)."""
    from cobra_cli.planning.lattice.table import load_primitive_table
    from cobra_cli.robot.cpg import load_cpg_settings
    from cobra_cli.robot.description import load_description
    from cobra_cli.robot.gaits import load_gaits
    from cobra_cli.robot.rom import load_rom_settings

    desc = load_description()
    return load_primitive_table(desc, load_gaits(desc=desc), load_cpg_settings(), load_rom_settings(), ls)


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def _value(v: str):
    try:
        return ast.literal_eval({"true": "True", "false": "False"}.get(v.lower(), v))
    except (ValueError, SyntaxError):
        return v


def run(kinds=None, seeds=None, overrides=None, verbose=False) -> dict:
    """{"family/<kind>": row} over ``seeds`` (default: the first 10 held-out seeds, 3 when quick)."""
    kinds = list(kinds or BODY_KINDS)
    if seeds is None:
        held = list(load_generate_settings().seeds.seeds("held_out"))
        seeds = held[: 3 if os.environ.get("BENCH_QUICK") == "1" else 10]
    ls = load_lattice_settings()
    if overrides:
        ls = dataclasses.replace(ls, **overrides)
    table = default_table(ls)
    rows = {}
    for kind in kinds:
        times, found, preds = [], 0, []
        for s in seeds:
            gm = generate_map(kind, s, settings=load_generate_settings(), world_settings=load_world_settings())
            out = search_lattice(gm.world, table, ls)
            ok = out.plan is not None
            found += ok
            times.append(out.search_s)
            if ok:
                preds.append(out.plan.predicted_time_s)
            if verbose:
                pred = f"{out.plan.predicted_time_s:6.1f}" if ok else "     -"
                print(f"{gm.name:34s} {'found' if ok else 'NONE ':5s} {out.search_s:6.2f} s  "
                      f"exp {out.expansions:6d}  pred {pred} s  {out.reason[:60]}", flush=True)
        med, p95 = statistics.median(times), float(np.percentile(times, 95))
        rows[f"family/{kind}"] = {"maps": len(seeds), "found": found, "median_s": med, "p95_s": p95,
                                  "predicted_median_s": statistics.median(preds) if preds else float("nan"),
                                  "target": "median <= 0.5, p95 <= 2",
                                  "met": bool(found == len(seeds) and med <= 0.5 and p95 <= 2.0)}
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--kinds", default=",".join(BODY_KINDS))
    ap.add_argument("--set", action="append", default=[], help="lattice setting override NAME=VALUE")
    a = ap.parse_args()
    over = {k: _value(v) for k, _, v in (s.partition("=") for s in a.set)}
    rows = run(a.kinds.split(","), _seeds(a.seeds), over, verbose=True)
    print(f"{'family':22s} found  median_s  p95_s  predicted_median_s")
    for k, r in rows.items():
        print(f"{k:22s} {r['found']:2d}/{r['maps']:<2d} {r['median_s']:8.2f} {r['p95_s']:6.2f} {r['predicted_median_s']:8.1f}")
    print(f"{'all':22s} {sum(r['found'] for r in rows.values()):2d}/{sum(r['maps'] for r in rows.values()):<2d}")


if __name__ == "__main__":
    main()
