# Body-aware planning: a lattice of gait primitives in (x, y, heading) (cobra_cli/planning/lattice/).
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
# ---- primitive table (primitives.py) ----
gaits: [forward, backward, sidewind-left, sidewind-right, turn-left, turn-right, compact]   # presets used as primitives (one cycle and half a cycle each)
reduced_gaits: [turn-left, turn-right, sidewind-left, sidewind-right]   # these also at reduced amplitudes ("<gait>@<fraction>")
reduced_amplitudes: [0.5, 0.25]    # the amplitude fractions of the reduced gaits
switch_settle_s: 0.5               # a gait change: the CPG ramp (configs/cpg.yaml) plus this time to follow, s
multi_cycle_min_m: 0.15            # a gait moving less than this per cycle also gets a multi-cycle primitive (at most 4), m; 0 = none
multi_cycle_extra: []              # longer chains of those straight crawls, cycles in a row (e.g. [6, 12])
warmup_cycles: 3                   # cycles run before the measured one, from a settled CPG state
footprint_sample_step_m: 0.03      # swept footprint: a new body sample wherever a capsule end moved this far, m
footprint_simplify_m: 0.01         # footprint polygon simplification (after an equal outward buffer)
# ---- collision (collision.py) ----
margin_m: 0.02                     # margin between the swept footprint and obstacles / map edges, m
collision: hybrid                  # shapely (exact) | sdf (distance grid, conservative) | hybrid (grid for clear cases, exact otherwise)
sdf_resolution_m: 0.02             # distance grid resolution, m
# ---- search (search.py) ----
xy_bin_m: 0.1                      # closed-set position bin, m
heading_bins: 32                   # closed-set heading bins
refine_heading_bins: 64            # when the space is exhausted, search once more with these finer bins
refine_xy_bin_m: 0.05              # ... and this position bin, m
closed_set_gait: false             # true: the closed set tells all gaits apart; false: only the crawl from the wide gaits
shot_range_m: 0.0                  # from nodes this close to the goal, try a straight shot to it, m; 0 = off
goal_heading_tolerance_rad: 0.3    # used only when the map gives goal_heading
heuristic_resolution_m: 0.05       # grid of the obstacle-aware 2-D cost-to-go field
heuristic_weight: 1.5              # 1 = admissible A*; > 1 = weighted A* (faster, up to that factor longer)
body_heuristic: true               # add the body-aware field (heuristics.py BodyCostToGo; not admissible)
body_heuristic_resolution_m: 0.1   # its grid, m
body_heuristic_headings: 16        # over pi (11.25 degrees)
body_heuristic_slack_m: 0.03       # added to the clearance at the cell centre (the pose is off the centre)
body_heuristic_weight: 4.0         # weight of what the body field adds to the unweighted 2-D field
max_expansions: 20000              # node budget: the limit that decides (the same plan on any machine)
time_budget_s: 60.0                # wall-time safety net, s
