# Body-aware planning: a lattice of gait primitives in (x, y, heading) (cobra_cli/planning/lattice/).
# ---- primitive table (primitives.py) ----
# Gait presets of configs/gaits.yaml used as primitives (each over one cycle and half a cycle).
gaits: [forward, backward, sidewind-left, sidewind-right, turn-left, turn-right, compact]
# These gaits also at these amplitude fractions (finer steps: turn-left@0.5 turns 0.39 rad per cycle,
# sidewind-left@0.5 moves 0.24 m): gaits of their own named "<gait>@<fraction>", all amplitudes scaled.
reduced_gaits: [turn-left, turn-right, sidewind-left, sidewind-right]
reduced_amplitudes: [0.5]
# A gait change is the rate-limited CPG ramp (configs/cpg.yaml ramp) plus this time for the CPG to follow, s.
switch_settle_s: 0.5
warmup_cycles: 3                   # cycles run before the measured one, from a settled CPG state
# Body shapes for the swept footprint: a new sample wherever a capsule end has moved this far since the
# last one, m (the motion between samples is covered: footprint.py).
footprint_sample_step_m: 0.03
footprint_simplify_m: 0.01         # footprint polygon simplification (after an equal outward buffer)
# ---- collision (collision.py) ----
# Margin between the swept footprint (links with their capsule radius) and obstacles / map edges, m.
margin_m: 0.02
# "shapely" (exact: STRtree of the inflated obstacles, bulk intersects) or "sdf" (signed distance grid
# sampled at the footprints' boundary and cover points; conservative by about one cell)
collision: hybrid
sdf_resolution_m: 0.02
# ---- search (search.py) ----
xy_bin_m: 0.05
heading_bins: 32
# true: the closed set also tells the gaits apart (complete over the bins, but up to one bin per gait, and
# measured 1.5-3x more expansions on the bundled and generated maps); false: one bin per (x, y, heading),
# the first gait to reach it (the cheapest) keeps it, the start at rest apart.
closed_set_gait: false
# Shots: from nodes this close to the goal, try "change gait, then repeat its cycle" straight to the goal
# (search.py), m; 0 = off. Measured at 3.0 on the maps of benchmarks/bench_lattice.py: no map more solved,
# about half the expansions per second (scattered 0.65 -> 1.25 s), so off.
shot_range_m: 0.0
goal_heading_tolerance_rad: 0.3    # used only when the map gives goal_heading
heuristic_resolution_m: 0.05       # grid of the obstacle-aware 2-D cost-to-go field
heuristic_weight: 1.5              # 1 = admissible A*; > 1 = weighted A* (faster, up to that factor longer)
max_expansions: 60000
time_budget_s: 5.0
