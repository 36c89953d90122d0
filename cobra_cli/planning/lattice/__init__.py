"""Body-aware planning: a lattice of gait primitives in (x, y, heading).

primitives.py (the primitive table), table.py (the table measured and cached), mujoco_table.py (measured
in MuJoCo), footprint.py (swept footprints), collision.py (footprint against the map), heuristics.py
(cost-to-go), search.py (the Hybrid-A* search); settings in configs/lattice.yaml.
"""

from cobra_cli.planning.lattice.primitives import Primitive, PrimitiveTable, compare_tables
from cobra_cli.planning.lattice.search import LatticePlan, SearchOutcome, plan_lattice, search_lattice
from cobra_cli.planning.lattice.settings import LatticeSettings, load_lattice_settings
from cobra_cli.planning.lattice.table import load_primitive_table

__all__ = ["LatticePlan", "LatticeSettings", "Primitive", "PrimitiveTable", "SearchOutcome", "compare_tables",
           "load_lattice_settings", "load_primitive_table", "plan_lattice", "search_lattice"]
