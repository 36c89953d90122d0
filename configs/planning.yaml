# Nominal CoM path planning (paper: "a high-level planner generates a nominal CoM trajectory via A*").
# Clearance between the CoM path and any obstacle, m. The corridor map is 0.3 m wide, so this must stay
# below 0.15 m; start and goal closer than this to an obstacle are refused by the map loader.
clearance_m: 0.10

# ---- A* (cobra_cli/planning/astar.py) ----
# Occupancy grid cell size, m. A cell is blocked when its centre is closer than clearance_m + half a cell
# diagonal to an obstacle or a map edge, so every grid move is collision free at the exact geometry.
grid_resolution_m: 0.02
# A map that would need more cells than this at grid_resolution_m gets the finest whole-millimetre cell that
# fits (with a warning); refused (exit 2) only if that cell would be coarser than clearance_m.
max_grid_cells: 4000000
# 0: exact A* on the full grid. k >= 2: two-level A* (A* on a k-times coarser grid, then exact A* on the
# full-resolution cells within astar_band_cells coarse cells of that path; optimal within the band, with
# the full-grid search as fallback). Much faster on large open grids; see benchmarks/bench_planning.py.
astar_coarse_factor: 4
astar_band_cells: 2
# Clearance preference (the 1.7 m body needs room beyond the CoM's clearance_m to sidewind and turn): each
# move costs its length times 1 + astar_clearance_weight ((p - d) / (p - clearance_m))^2 where the distance d
# to the obstacles and map edges is below p = astar_preferred_clearance_m, and the shortcut keeps the
# clearance (up to p) that the grid path had. 0 = off (the shortest path at clearance_m).
astar_preferred_clearance_m: 0.0
astar_clearance_weight: 0.0
# Gait-stage fallback (`cobra plan`, A* only): when the closed loop along the path fails, or reaches the goal
# with the box more than gait_fallback_violation_m out of the corridor, the path and corridor are planned
# again with each of these [astar_preferred_clearance_m, astar_clearance_weight] pairs in turn (a path equal
# to one already tried is skipped) and the closed loop is run along it; the first attempt that reaches the
# goal within the violation is kept, else the best one (reached first, then the smaller violation, then the
# smaller final distance). plan.json lists every attempt. [] = off.
gait_fallback_paths: [[0.85, 3.0], [0.5, 3.0]]
gait_fallback_violation_m: 0.01

# ---- OMPL planners (cobra_cli/planning/ompl_planners.py) ----
# Planning time budget when --time-limit is not given, s.
ompl_time_limit_s: 1.0
# RRT*, informed RRT*, BIT*, PRM*: stop as soon as the path is no longer than this factor times the
# straight start-goal distance; otherwise they use their whole time budget.
ompl_cost_threshold_factor: 1.05
# RRT/PRM edge collision checking resolution, as a fraction of the state space extent.
ompl_check_resolution: 0.002
# Planner iterations before giving up (with the time limit as a safety net); an iteration budget rather
# than a time budget is what makes a seeded run reproducible.
ompl_max_iterations: 20000

# ---- shortcutting (both planners) ----
# Greedy line-of-sight shortcut passes against the exact inflated geometry.
shortcut_passes: 3

# ---- safety corridor (cobra_cli/planning/corridor.py, Liu et al. 2017) ----
# Path segments longer than this are split before decomposition, m (one polygon per piece).
corridor_max_segment_m: 1.0
# Local box: the polygon of a segment stays within this distance of the segment (beyond both ends and to
# both sides), m. At least the robot's CoM-to-tail distance (0.93 m, configs/cobra.yaml) so that the
# 1.7 m body fits (and can turn about its CoM) wherever the obstacles leave room. The box is in the
# segment's frame: on maps/corridor_room_turn.yaml, whose path cuts the room diagonally, 1.0 cuts the
# room's polygons with diagonal edges ~1 m off the path and no polygon (nor overlap of two consecutive
# ones) can hold the body's box along the second corridor, so the closed loop can never hand the box
# over to it. 2.0 lets the walls bound the polygons there (the room's polygon covers the room, the last
# one is the second corridor's strip down to the room's floor: tests/planning/test_planning_corridor.py),
# 2.0 had broken narrow_corridor while the NMPC horizon was 2 s (the polygon reaching 1.5 m beyond
# the goal let it settle into a backward pitch wave). With the 3 s horizon (configs/nmpc.yaml), measured
# `cobra plan maps/X.yaml` 1.0 -> 2.0: open_field 12.2 -> 10.7 s, open_field_forward 10.5 -> 9.0 s,
# narrow_corridor 8.3 -> 7.1 s, scattered 24.2 -> 15.9 s (violation 0.003 -> 0), gap 40.0 -> 27.1 s, all
# reached with violation 0; corridor_room_turn failed (150 s, 1.75 m short) -> reaches the goal disc but
# with the box 0.20 m into the wall (it slides along the room's top wall instead of turning).
corridor_box_margin_m: 2.0
# Every polygon keeps a capsule of this radius around its segment free (must be < clearance_m): it makes
# consecutive polygons overlap with a non-empty interior around their shared waypoint, m.
corridor_keep_radius_m: 0.02
# Sides of the polygon circumscribing a circle obstacle, used only to shrink the ellipse and pick the
# half-plane direction; the half-plane offsets use the exact circle.
corridor_circle_sides: 64
# Try to keep the initial straight body (head to tail through the start, along start yaw) inside the
# first polygon when no obstacle is in the way.
corridor_contain_start_body: true
# Run the tangent half-plane stage in C (planning/corridor_kernel.c, built once per machine with the C
# compiler, 0.6 s, and cached, as the NMPC's functions are); false, or no compiler: the numpy code, the
# same algorithm and the same polygons to 1e-9 m (tests/planning/test_corridor_kernel.py), 2-4x slower
# on the maps with obstacles (scattered 0.95 against 0.25 ms per decomposition, 2026-12-22).
corridor_native: true
# Goal-pose polygon (cobra_cli/planning/goal_pose.py): when no polygon holds the straight body (buffered by
# clearance_m) with its CoM at the goal at any of this many headings over the full turn (the CoM is not the
# body's middle: head 0.77 m, tail 0.93 m from it, so h and h + 180 degrees differ), one more polygon
# is grown along the body at the sampled heading with the most room, so that the robot can end at the goal
# with its box inside the corridor. 0 = off. 50 generated moderate clutter maps (seeds 0-49): 23 goals had
# no polygon holding the body; 21 got one (the straight body at the other 2 goals is closer than clearance_m
# to an obstacle at every heading). On those 21, `cobra batch --workers 2`: 7 -> 8 reached, 4 -> 6 reached
# with the box inside throughout (the other 29 maps are unchanged). No bundled map gets one.
# Eighth session, 72 over the full turn instead of 36 over [0, 180): 22 goals with no polygon holding the
# body, 20 got one; the shortest-path corridors of 10 of the 50 maps changed, of no bundled or family map;
# the 50-map batch kept its totals (42 reached / 32 inside / 36 within 0.01 m, only unreached maps moved).
corridor_goal_headings: 72            # 5 degrees apart (36 over [0, 180) before: see the issue-7 report)
