"""Lattice search on the body-aware map families (gap-wall, corridor-entry, l-corridor, slalom).

One search per map, one at a time, timed as search_lattice reports it (checker and cost-to-go field built
inside, the primitive table loaded once before). Seeds 0-9 are the tuning seeds; pass --seeds 1000-1019
for the held-out report.

    PYTHONPATH=$PWD python -m benchmarks.bench_lattice_families [--seeds 0-9] [--kinds gap-wall,slalom]
        [--set heuristic_weight=3 ...]
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import statistics

import numpy as np

from cobra_cli.planning.lattice.search import search_lattice
from cobra_cli.planning.lattice.settings import load_lattice_settings
from cobra_cli.planning.lattice.stage import default_table
from cobra_cli.world.generate import BODY_KINDS, generate_map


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


def run(kinds, seeds, overrides=None, verbose=True) -> dict:
    ls = load_lattice_settings()
    if overrides:
        ls = dataclasses.replace(ls, **overrides)
    table = default_table(ls)
    rows = {}
    for kind in kinds:
        times, found, preds = [], 0, []
        for s in seeds:
            gm = generate_map(kind, s)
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
        rows[kind] = {"maps": len(seeds), "found": found, "median_s": statistics.median(times),
                      "p95_s": float(np.percentile(times, 95)),
                      "predicted_median_s": statistics.median(preds) if preds else float("nan")}
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--kinds", default=",".join(BODY_KINDS))
    ap.add_argument("--set", action="append", default=[], help="lattice setting override NAME=VALUE")
    a = ap.parse_args()
    over = {k: _value(v) for k, _, v in (s.partition("=") for s in a.set)}
    rows = run(a.kinds.split(","), _seeds(a.seeds), over)
    print(f"{'family':16s} found  median_s  p95_s  predicted_median_s")
    all_t = []
    for k, r in rows.items():
        print(f"{k:16s} {r['found']:2d}/{r['maps']:<2d} {r['median_s']:8.2f} {r['p95_s']:6.2f} {r['predicted_median_s']:8.1f}")
        all_t.append(r)
    print(f"{'all':16s} {sum(r['found'] for r in all_t):2d}/{sum(r['maps'] for r in all_t):<2d}")


if __name__ == "__main__":
    main()
