# Nominal CoM path planning (paper: "a high-level planner generates a nominal CoM trajectory via A*").
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
clearance_m: 0.10                     # CoM path to any obstacle, m (below half the 0.3 m corridor's width)

# ---- A* (cobra_cli/planning/astar.py) ----
grid_resolution_m: 0.02               # occupancy grid cell, m (blocked: centre within clearance_m + half a diagonal)
max_grid_cells: 4000000               # larger maps get the finest whole-millimetre cell that fits (refused if coarser than clearance_m)
astar_coarse_factor: 4                # 0: exact A* on the full grid; k >= 2: two-level A* on a k-times coarser grid first
astar_band_cells: 2                   # two-level A*: the fine search stays within this many coarse cells of the coarse path
astar_preferred_clearance_m: 0.0      # moves closer than this to obstacles cost more (clearance preference)
astar_clearance_weight: 0.0           # weight of that extra cost; 0 = off (the shortest path at clearance_m)
gait_fallback_paths: [[0.85, 3.0], [0.5, 3.0]]   # [preferred clearance, weight] pairs tried in turn when the gait stage fails; [] = off
gait_fallback_violation_m: 0.01       # a reached run with the box further out of the corridor also triggers the fallback

# ---- OMPL planners (cobra_cli/planning/ompl_planners.py) ----
ompl_time_limit_s: 1.0                # planning time budget when --time-limit is not given, s
ompl_cost_threshold_factor: 1.05      # optimising planners stop at a path this factor times the straight distance
ompl_check_resolution: 0.002          # edge collision checking resolution, fraction of the state space extent
ompl_max_iterations: 20000            # iteration budget (reproducible with a seed; the time limit is a safety net)

# ---- shortcutting (both planners) ----
shortcut_passes: 3                    # greedy line-of-sight shortcut passes against the exact inflated geometry

# ---- safety corridor (cobra_cli/planning/corridor.py, Liu et al. 2017) ----
corridor_max_segment_m: 1.0           # path segments longer than this are split (one polygon per piece), m
corridor_box_margin_m: 2.0            # a segment's polygon stays within this distance of the segment, m
corridor_keep_radius_m: 0.02          # capsule kept free around each segment (consecutive polygons overlap), m; < clearance_m
corridor_circle_sides: 64             # sides of the polygon circumscribing a circle obstacle (ellipse shrinking only)
corridor_contain_start_body: true     # keep the straight start body inside the first polygon where obstacles allow
corridor_native: true                 # the tangent half-plane stage in C (planning/corridor_kernel.c); false: numpy
corridor_goal_headings: 72            # headings (full turn) tried for a goal-pose polygon holding the body at the goal; 0 = off
