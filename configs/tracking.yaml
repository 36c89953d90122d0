# Executing a lattice plan (cobra plan --planner lattice; cobra_cli/control/lattice_loop.py).
# Executor: nmpc = the NMPC tracks the plan's poses (a position and heading reference per horizon step,
# indexed by the progress along the plan) with the paper's box-in-polygon constraint; primitives = a
# labelled alternative that plays the plan's gaits one primitive at a time with no feedback inside a
# primitive (the box is measured against the corridor, not constrained).
lattice_tracker: nmpc
# Time budget: max(the A* loop's rule (configs/nmpc.yaml time_limit_s, time_limit_per_m_s along the
# plan), budget_factor x the plan's predicted traverse time).
budget_factor: 1.5
# Replan from the present pose when the robot is further than this from the plan's pose at its
# progress, or its box heading further than this from the plan's, or this many NMPC solves failed in a
# row, or the progress stood still for stall_s; at most max_replans times per run.
replan_distance_m: 0.3
replan_heading_rad: 0.6
# ... the heading only while the box is at least this many times longer than wide: a curled body
# (compact) has a nearly square box whose principal axis (eq. 4) spins, and its heading error is
# meaningless: maps/gap's plan of compact cycles replanned at 2.5 s, "59 deg off", with the box
# 0.52 x 0.33 m; with 2.0, maps/gap 28.4 s, 2 replans (with 1.5: 57.2 s, 5 replans; gap-moderate-s0001
# 13.5 s either way).
heading_min_aspect: 2.0
replan_failures: 3
stall_s: 15.0
max_replans: 8
# After a replan that found no plan, the next try waits this long (s of plant time): each failed search
# runs to configs/lattice.yaml time_budget_s.
replan_retry_s: 3.0
# Progress along the plan: the plan time in [progress, progress + progress_window_s] whose pose is
# nearest the robot's (position + progress_heading_m per unit |sin| of the heading difference).
progress_heading_m: 0.3
progress_window_s: 3.0
# Weight of the per-step heading reference (the NMPC's sin^2 term, nmpc.py).
w_heading: 1.0
# Gauss-Newton multi-start screen (configs/nmpc.yaml multistart_keep) for the tracker: the warm start
# plus the best two of the plan's two gaits and the presets.
multistart_keep: 3
# Widen the NMPC's gait-number bounds (configs/nmpc.yaml gait_lower/gait_upper) to hold the numbers of
# every gait of the lattice's primitive table (compact: yaw amplitude 1.3 rad, above the 0.8 bound), so
# that the tracker can run what the plan was made of. Measured (kinematic plant, reference_rate 1.5,
# lattice time_budget_s 20, one run each), traverse s widened / not: maps/gap 20.1 / 14.3,
# narrow_corridor 13.4 / 12.5, gap-moderate-s0001 13.5 / 20.5, s0002 13.6 / 11.2, corridor-moderate-
# s0001 19.6 / 19.2, l-corridor-moderate-s0101 78.3 / failed 0.21 m short at the 164 s budget; all
# others reached with the box inside throughout. (--plant mujoco maps/gap failed either way: 10.2 /
# 1.3 m short.)
widen_gait_bounds: true
# Pace of the horizon's reference: step k tracks the plan's pose at progress + reference_rate x the
# step's time (1 = the plan's predicted pace; more asks the robot to go faster where it can, the
# progress then follows it). Measured (kinematic plant, lattice time_budget_s 20, one run each),
# traverse s at 1.0 / 1.5 / 2.0, all reached with the box inside throughout unless noted:
# maps/gap 22.9 / 20.1 / 74.3 (8 replans), maps/narrow_corridor 16.0 / 13.4 / -, gap-moderate-s0001
# 13.0 / 13.5 / -, s0002 14.1 / 13.6 / -, corridor-moderate-s0001 24.7 / 19.6 / 17.3,
# l-corridor-moderate-s0101 91.3 / 78.3 / - (the plans' predicted times 12.5, 14.9, 16.9, 15.2, 26.9,
# 109.5 s).
reference_rate: 1.5
# Final approach: when the robot is within finish_distance_m of the goal and its progress has stood
# still for finish_stall_s, plan again from the present pose and play that plan's primitives open loop
# (the NMPC from the straight body at rest does not start the last short sidestep), m / s; 0 = off.
finish_distance_m: 0.5
finish_stall_s: 5.0
# A replanned corridor with a polygon of more sides than the NMPC's rows (configs/nmpc.yaml
# max_polygon_sides, at least the first corridor's): true = cut such polygons down to that many (an
# inscribed polygon, lattice_loop.fewer_sides), false = the replan is not used. Measured (families
# gap-wall, corridor-entry, l-corridor, slalom, 3 maps x 2 runs each, docs/MEASUREMENTS.md): seeds
# 1003-1005 reached 24 -> 22 of 24, inside 22 -> 19 with true; seeds 1000-1002 reached 20 -> 23, inside
# 15 -> 16 (with the final approach on), so false.
replan_fewer_sides: false
