# Executing a lattice plan (cobra plan --planner lattice; cobra_cli/control/lattice_loop.py).
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
lattice_tracker: nmpc            # nmpc (the NMPC tracks the plan's poses) | primitives (plays the gaits, no feedback)
budget_factor: 1.5               # time budget: max(the A* loop's rule, this x the plan's predicted traverse time)
replan_distance_m: 0.3           # replan when the robot is further than this from the plan's pose at its progress
replan_heading_rad: 0.6          # ... or its box heading further than this from the plan's
heading_min_aspect: 2.0          # ... the heading only while the box is at least this many times longer than wide
replan_failures: 3               # ... or this many NMPC solves failed in a row
stall_s: 15.0                    # ... or the progress stood still this long
max_replans: 8                   # replans per run at most
replan_retry_s: 3.0              # after a replan that found no plan, wait this long (plant time) before the next
progress_heading_m: 0.3          # progress: pose distance counts this many m per unit |sin| of the heading difference
progress_window_s: 3.0           # progress: searched this far ahead of the last one
w_heading: 1.0                   # weight of the per-step heading reference (the NMPC's sin^2 term)
multistart_keep: 3               # the tracker's multi-start screen (configs/nmpc.yaml multistart_keep)
widen_gait_bounds: true          # widen the NMPC's gait bounds to hold every gait of the primitive table
reference_rate: 1.5              # the horizon's reference runs at this multiple of the plan's pace
finish_distance_m: 0.5           # final approach: within this of the goal (m; 0 = off) and after a stall of ...
finish_stall_s: 5.0              # ... this long, replan and play that plan's primitives open loop while the box stays inside
replan_fewer_sides: false        # true: cut a replanned polygon with too many sides down to the NMPC's rows; false: drop the replan
replan_start_shift_m: 0.0        # a replan with no free start at the robot's pose starts at the nearest free pose up to this far off, m (0 with the turn 0 = off)
replan_start_turn_rad: 0.0       # ... and its heading turned by up to this, rad
replan_start_searches: 4         # ... searching at most this many such poses
