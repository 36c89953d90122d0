# Body-aware planning: a lattice of gait primitives in (x, y, heading) (cobra_cli/planning/lattice/).
# ---- primitive table (primitives.py) ----
# Gait presets of configs/gaits.yaml used as primitives (each over one cycle and half a cycle).
gaits: [forward, backward, sidewind-left, sidewind-right, turn-left, turn-right, compact]
# These gaits also at these amplitude fractions (finer steps: turn-left@0.5 turns 0.39 rad per cycle,
# sidewind-left@0.5 moves 0.24 m): gaits of their own named "<gait>@<fraction>", all amplitudes scaled.
# 0.25: turn-left@0.25 turns 0.07 rad per cycle inside +-0.22 m, the only turn narrow enough for a 1.1 m
# corridor (l-corridor family: 0 -> 5 of seeds 0-9 found with 32 heading bins; benchmarks/bench_lattice_families.py).
reduced_gaits: [turn-left, turn-right, sidewind-left, sidewind-right]
reduced_amplitudes: [0.5, 0.25]
# A gait change is the rate-limited CPG ramp (configs/cpg.yaml ramp) plus this time for the CPG to follow, s.
switch_settle_s: 0.5
# A gait whose cycle moves less than this (the crawl: 6 cm) also gets a primitive of that many cycles in a
# row (at most 4), so that search bins larger than one crawl step do not swallow it, m; 0 = none.
multi_cycle_min_m: 0.15
# Longer chains of those straight crawls, cycles in a row (e.g. [6, 12]); measured on seeds 0-9 with
# [6, 12]: slalom 10 -> 9 found, median 2.0 -> 1.8 s, corridor-entry alike, so none.
multi_cycle_extra: []
warmup_cycles: 3                   # cycles run before the measured one, from a settled CPG state
# Body shapes for the swept footprint: a new sample wherever a capsule end has moved this far since the
# last one, m (the motion between samples is covered: footprint.py).
footprint_sample_step_m: 0.03
footprint_simplify_m: 0.01         # footprint polygon simplification (after an equal outward buffer)
# ---- collision (collision.py) ----
# Margin between the swept footprint (links with their capsule radius) and obstacles / map edges, m.
margin_m: 0.02
# "shapely" (exact: STRtree of the inflated obstacles, bulk intersects), "sdf" (distance grid read at the
# footprints' boundary and cover points; conservative by a few cm) or "hybrid" (exact: the distance grid
# decides the clear cases, shapely the rest). benchmarks/bench_lattice.py, 12 successors at 200 random
# poses on scattered: shapely 0.16 ms per node, hybrid 0.09 ms (0.02 s to build), sdf 0.48 ms (0.4 s to
# build; 4 % of the footprints falsely colliding), so hybrid.
collision: hybrid
sdf_resolution_m: 0.02
# ---- search (search.py) ----
# Bins, measured on the 18 maps of benchmarks/bench_lattice.py: 0.05 m x 32 headings (no crawl primitives), 12 found, median
# 0.53 s; 0.1 m x 16: 16 found, median 0.27 s; 0.15 m x 16 (crawl primitives of 0.22 m): 16 found, median
# 0.19 s, but one room-turn map wrongly exhausted (its bins merge paths), so 0.1.
xy_bin_m: 0.1
heading_bins: 32                   # 16 merges the small turns of a narrow corner (l-corridor: 0 of 10 found)
# When the search space is exhausted (no plan at these bins), search once more in the time left with
# these finer bins (a narrow corner's small turns can be merged by coarse bins; 64 x 0.05 everywhere
# costs slalom 1 of 10 seeds): l-corridor seeds 0-9 found 6 -> 10 of 10, median 0.4 s, p95 1.4 s.
refine_heading_bins: 64
refine_xy_bin_m: 0.05
# true: the closed set tells all gaits apart (up to one bin per gait: measured 1.5-3x more expansions on
# the bundled and generated maps); false: it tells apart only the narrow crawl (forward, backward) from the
# wide gaits, and the start at rest: the cheapest of the wide gaits keeps a bin. (Not telling the crawl
# apart loses paths: a wide sidewind start closes the bin of the crawl start in a corridor and dead-ends.)
closed_set_gait: false
# Shots: from nodes this close to the goal, try "change gait, then repeat its cycle" straight to the goal
# (search.py), m; 0 = off. Measured at 3.0 on the maps of benchmarks/bench_lattice.py: no map more solved,
# about half the expansions per second (scattered 0.65 -> 1.25 s), so off.
shot_range_m: 0.0
goal_heading_tolerance_rad: 0.3    # used only when the map gives goal_heading
heuristic_resolution_m: 0.05       # grid of the obstacle-aware 2-D cost-to-go field
heuristic_weight: 1.5              # 1 = admissible A*; > 1 = weighted A* (faster, up to that factor longer)
# The body-aware field (heuristics.py BodyCostToGo): the straight body's time to the goal in (x, y,
# heading mod pi), crawling where only the crawl has room. Not admissible (the class docstring says why). Seeds 0-9 of gap-wall / corridor-entry: 7 / 6 of
# 10 found in 5 s without it, 10 / 10 with it (median 0.23 / 0.47 s).
body_heuristic: true
body_heuristic_resolution_m: 0.1
body_heuristic_headings: 16        # over pi (11.25 degrees)
body_heuristic_slack_m: 0.03       # added to the clearance at the cell centre (the pose is off the centre)
# The heuristic is the 2-D field times heuristic_weight plus what the body field adds to the unweighted
# 2-D field (the crawl's time where only the crawl has room) times body_heuristic_weight (search.py).
# The body field leaves out the gait changes' ramps and the lining up (about 1/3 of the planned time on
# slalom), hence its own weight. Seeds 0-9 (found; search median / p95 s; planned median s): 4: slalom
# 10/10, 2.0 / 4.5, 464; corridor-entry 10/10, 0.47 / 1.5, 182; 6: slalom 10/10, 1.4 / 3.3, 573.
# (max(2-D, 4 x body field) instead: slalom 1.0 / 1.9 s, but open_field planned 9.4 -> 16.8 s.)
body_heuristic_weight: 4.0
# The node budget is the limit that decides (the same plan on any machine, under any load); the wall-time
# budget is only a safety net, s.
max_expansions: 20000
time_budget_s: 60.0
