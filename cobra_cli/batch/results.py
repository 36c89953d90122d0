"""results.csv: one row per run of a map (columns :data:`~cobra_cli.batch.runner.COLUMNS`), sorted by
(map, run).

Empty cells are metrics the plan did not produce; ``reached`` is ``true``/``false``; numbers keep 10
significant digits, so equal plans give byte-identical deterministic columns.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path

from cobra_cli.batch.runner import COLUMNS, TIMING_COLUMNS, Row
from cobra_cli.io import write_text


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def results_csv(rows: Sequence[Row]) -> str:
    """The CSV text of the rows (sorted by map, then run)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in sorted(rows, key=lambda r: (r.map, r.run)):
        vals = r.csv_values()
        w.writerow([_cell(vals[c]) for c in COLUMNS])
    return buf.getvalue()


def write_results(path: str | os.PathLike[str], rows: Sequence[Row]) -> Path:
    """Write results.csv atomically."""
    return write_text(path, results_csv(rows))


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """results.csv as a list of {column: cell text}."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def rows_from_results(path: str | os.PathLike[str]) -> list[Row]:
    """results.csv read back into rows (``map_name`` = ``map``; the bookkeeping fields left at their
    defaults), e.g. to summarise a finished batch again."""
    import dataclasses

    types = {f.name: f.type for f in dataclasses.fields(Row)}
    out = []
    for rec in read_results(path):
        kw: dict[str, object] = {}
        for c in COLUMNS:
            v = rec.get(c, "")
            t = str(types[c])
            if c in ("map", "status", "error"):
                kw[c] = v
            elif v == "":
                kw[c] = 0 if c == "run" else None
            elif "bool" in t:
                kw[c] = v == "true"
            elif "int" in t:
                kw[c] = int(v)
            else:
                kw[c] = float(v)
        out.append(Row(**kw, map_name=str(kw["map"])))
    return out


def deterministic_columns(rows: list[dict[str, str]]) -> list[tuple[str, ...]]:
    """The cells that must not depend on the executor (all but the timing columns), row by row."""
    keep = [c for c in COLUMNS if c not in TIMING_COLUMNS]
    return [tuple(r[c] for c in keep) for r in rows]


__all__ = ["deterministic_columns", "read_results", "results_csv", "rows_from_results", "write_results"]
