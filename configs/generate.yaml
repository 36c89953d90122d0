# Generated map families (cobra_cli/world/generate.py, `cobra generate-map`). Every map is drawn from
# numpy default_rng([seed, attempt]) and validated with the map loader before it is written; an invalid
# draw (start body touching an obstacle, goal unreachable, ...) is retried with the next attempt number.
max_attempts: 25
# Coordinates are rounded to this many decimals in the written YAML (the rounded map is what is validated).
decimals: 3
# Thickness of the walls of the structured families (corridor, room-turn, gap), m.
wall_thickness_m: 0.15

# Randomly scattered discs and boxes on flat ground (the paper's setting). The robot (12 links, 1.7 m)
# sidewinds at ~0.2 m/s sideways but crawls only ~0.01-0.03 m/s along its body, so start-goal distances are
# modest and the start is left open enough for the body to turn.
clutter:
  size_m: 5.0                          # square map side (--size), m
  start_goal_distance_m: [1.5, 3.0]    # CoM start -> goal, m
  start_clear_radius_m: 1.0            # no obstacle within this distance of the start CoM (body half length ~0.9 m)
  start_body_margin_m: 0.3             # ... nor within this of the straight start body
  goal_clear_radius_m: 0.4             # no obstacle within this distance of the goal
  boundary_margin_m: 0.3               # goal at least this far inside the bounds
  connect_clearance_m: 0.25            # start and goal must be joined by free space of this clearance
  # Keep a draw only when the rigid box of body_check can make the trip (as the families below do).
  check_body: false
  # Room for the body at the goal (m; null = not asked): the straight body with its CoM on the goal keeps
  # this distance from every obstacle and the map edges at one of goal_body_headings headings at least.
  goal_body_margin_m: null
  goal_body_headings: 72
  # count: obstacles drawn; size_m: disc radius / box half side; on_line_fraction: share drawn near the
  # start-goal segment; min_gap_m: free distance between obstacles; goal_bearing_spread_deg: the goal lies
  # within this angle of the start body's sideways axis (the fast sidewinding direction; 90 = anywhere).
  levels:
    easy:     {count: 6,  size_m: [0.10, 0.25], on_line_fraction: 0.2, min_gap_m: 0.6, goal_bearing_spread_deg: 30}
    moderate: {count: 12, size_m: [0.10, 0.30], on_line_fraction: 0.35, min_gap_m: 0.5, goal_bearing_spread_deg: 45}
    hard:     {count: 20, size_m: [0.12, 0.35], on_line_fraction: 0.5, min_gap_m: 0.4, goal_bearing_spread_deg: 90}

# A straight walled corridor (the paper's experiment: 0.3 m wide, robot 1.7 m long); the goal lies ahead of
# the start along the body, so the robot must crawl forward (pitch wave).
corridor:
  size_m: 0.0                          # corridor length (--size), m; 0 = just long enough for start, travel, goal
  end_margin_m: 0.2                    # free length behind the tail and ahead of the goal body, m
  connect_clearance_m: 0.1
  levels:
    easy:     {width_m: [0.50, 0.60], travel_m: [0.3, 0.5]}
    moderate: {width_m: [0.35, 0.45], travel_m: [0.5, 1.0]}
    hard:     {width_m: [0.30, 0.32], travel_m: [1.0, 1.5]}

# A corridor opening into a square room large enough to turn the body, and a second corridor leaving the
# room at 90 degrees; the goal is in the second corridor's mouth.
room_turn:
  size_m: 0.0                          # room side (--size), m; 0 = drawn from the level's room_m
  connect_clearance_m: 0.1
  tail_margin_m: 0.2                   # free length behind the tail in the first corridor, m
  entry_fraction: [0.3, 0.6]           # first corridor's axis above the room bottom, share of the room side
  wall_margin_m: 0.2                   # corridor mouths at least this far from the room's corners, m
  exit_offset_m: [0.2, 0.6]            # second corridor's wall from the room's far wall, m
  exit_length_m: 0.8                   # second corridor's length beyond the goal, m
  levels:
    easy:     {width_m: [0.55, 0.65], room_m: [2.6, 3.0], approach_m: [0.0, 0.1], goal_depth_m: [0.0, 0.05]}
    moderate: {width_m: [0.45, 0.55], room_m: [2.3, 2.7], approach_m: [0.0, 0.3], goal_depth_m: [0.0, 0.2]}
    hard:     {width_m: [0.35, 0.45], room_m: [2.1, 2.3], approach_m: [0.3, 0.6], goal_depth_m: [0.2, 0.5]}

# A wall across the field with one gap; the start body lies parallel to the wall so that it can sidewind
# through a gap a little longer than the body (gap width = body length + extra).
gap:
  size_m: 5.0                          # square map side (--size), m
  connect_clearance_m: 0.1
  wall_min_m: 0.4                      # shortest wall piece beside the gap, m
  edge_margin_m: 0.3                   # start and goal at least this far inside the bounds, m
  levels:
    easy:     {gap_extra_m: [0.7, 0.9], approach_m: [0.6, 0.8], beyond_m: [0.5, 0.7], offset_m: [0.0, 0.1]}
    moderate: {gap_extra_m: [0.45, 0.6], approach_m: [0.6, 1.0], beyond_m: [0.6, 1.0], offset_m: [0.0, 0.2]}
    hard:     {gap_extra_m: [0.3, 0.4], approach_m: [0.8, 1.2], beyond_m: [0.8, 1.2], offset_m: [0.1, 0.3]}

# ---- families to measure body-aware planning on ----------------------------------------------------------
# Each of these keeps a draw only when the straight body, as the rigid box of body_check, can make the
# trip from the start pose to the goal (check_body; the families above keep their maps as they were).

# A wall across the field with a gap narrower than the body (it must pass lengthwise), the start body
# turned to the wall by start_angle_deg (not parallel), either end toward it; the goal beyond the wall.
gap_wall:
  size_m: 5.0                          # square map side (--size), m
  connect_clearance_m: 0.15
  check_body: true
  wall_min_m: 0.4                      # shortest wall piece beside the gap, m
  start_angle_deg: [30.0, 90.0]        # start body's angle to the wall, degrees (either sign)
  start_clearance_m: [0.15, 0.5]       # start box's nearest point from the wall, m
  goal_dx_m: 0.3                       # goal within this of the gap centre along the wall, m
  levels:
    easy:     {gap_m: [0.65, 0.80], beyond_m: [0.8, 1.2], offset_m: [0.0, 0.3]}
    moderate: {gap_m: [0.55, 0.70], beyond_m: [0.8, 1.4], offset_m: [0.2, 0.6]}
    hard:     {gap_m: [0.45, 0.55], beyond_m: [1.0, 1.6], offset_m: [0.4, 1.0]}

# A narrow corridor entered from a room or from open ground (room_fraction of the seeds from a room), then
# a second, wide leg at turn_deg to it where the body can turn (a draw where the box cannot leave the
# corridor straight into it is drawn again); the goal in the second leg. The walls are
# the map minus the free region, as polygons. The box check is told two passage poses (the box on the
# corridor's axis just before its mouth, and just past its narrow part), as random sampling alone rarely
# threads a box 0.3 m wide into a corridor a few cm wider.
corridor_entry:
  connect_clearance_m: 0.15
  check_body: true
  room_fraction: 0.5
  room_m: [2.3, 2.7]                   # room side, m
  entry_fraction: [0.3, 0.7]           # corridor axis above the room bottom, share of the room side
  open_depth_m: [2.6, 3.2]             # open ground before the mouth, along the corridor, m
  open_width_m: [3.0, 4.0]             # open ground across the corridor, m
  goal_beyond_m: 1.2                   # second leg beyond the goal, m
  start_tries: 100
  levels:
    easy:     {width_m: [0.45, 0.50], length_m: [1.0, 1.4], turn_deg: [30, 60], turn_width_m: [2.2, 2.4], goal_depth_m: [1.0, 1.3]}
    moderate: {width_m: [0.38, 0.48], length_m: [1.2, 1.8], turn_deg: [30, 90], turn_width_m: [2.0, 2.3], goal_depth_m: [1.0, 1.5]}
    hard:     {width_m: [0.34, 0.40], length_m: [1.5, 2.2], turn_deg: [60, 90], turn_width_m: [2.0, 2.2], goal_depth_m: [1.2, 1.6]}

# An L-shaped corridor: the start in the first leg near its closed end, along it (either end first), the
# goal in the second leg after a 90-degree corner the box must turn in.
l_corridor:
  connect_clearance_m: 0.15
  check_body: true
  tail_room_m: [0.05, 0.3]             # free length behind the start box, m
  goal_beyond_m: 1.2                   # second leg beyond the goal, m
  levels:
    easy:     {width_m: [1.15, 1.20], first_m: [2.5, 3.0], goal_depth_m: [0.8, 1.2], heading_dev_deg: 5}
    moderate: {width_m: [1.00, 1.20], first_m: [2.5, 3.5], goal_depth_m: [1.0, 1.5], heading_dev_deg: 10}
    hard:     {width_m: [1.00, 1.05], first_m: [3.0, 4.0], goal_depth_m: [1.2, 1.8], heading_dev_deg: 10}

# Walls across a field, each with an opening at one side, alternating sides; the start before the first
# wall at a random heading, the goal after the last.
slalom:
  connect_clearance_m: 0.15
  check_body: true
  walls: 3
  start_m: [1.2, 1.6]                  # start CoM before the first wall, m
  goal_m: [0.8, 1.2]                   # goal after the last wall, m
  end_room_m: 1.1                      # field beyond the start and the goal, m
  start_tries: 100
  levels:
    easy:     {opening_m: [0.95, 1.00], width_m: [3.0, 3.4], spacing_m: [2.0, 2.4]}
    moderate: {opening_m: [0.80, 1.00], width_m: [2.8, 3.2], spacing_m: [1.8, 2.2]}
    hard:     {opening_m: [0.80, 0.85], width_m: [2.6, 3.0], spacing_m: [1.6, 2.0]}

# The rigid-box check (cobra_cli/world/feasibility.py): the straight body with end_margin_m beyond head and
# tail and half_width_m to each side (1.7 m body -> 1.9 m x 0.3 m), planned in SE(2) with OMPL's RRTConnect
# (seeded: the same map, the same answer). An edge is checked at states step_m apart in the motion of any
# box point, each with the box grown by step_m / 2. The search stops after max_iterations steps (OMPL
# termination-condition evaluations, about one per tree extension; summed over the legs); time_limit_s is
# a safety net only.
body_check:
  end_margin_m: 0.1
  half_width_m: 0.15
  step_m: 0.02
  max_iterations: 20000
  time_limit_s: 30.0
  seed: 1
  range_m: 0.5                         # RRTConnect's longest edge (~ box-point motion), m; 0 = OMPL's default (fewest iterations of 0.25-1.0 and 0 on 14 maps)
  goal_positions: 9                    # the goal and a ring of 8 at 0.6 x the goal tolerance
  goal_headings: 72                    # goal headings tried (full turn) when the map gives none

# Seeds of the benchmark maps (`cobra generate-map --seed`, inclusive ranges; the sets are disjoint).
seeds:
  tuning: [0, 49]          # the maps settings are chosen on
  held_out: [1000, 1049]   # used only to report results (make bench, make bench-batch), never to tune
