# NMPC over CPG parameters (paper section "Nonlinear Model Predictive Control") and its closed loop.
# shared/NOTES.md: the paper's 0.1 s horizon fails closed loop (CPG lag); about one gait cycle works.
# Horizon 3 s (25 x 0.12 s). With the model calibrated (the model section below) the 2 s horizon
# (20 x 0.1 s) failed narrow_corridor: a switch between pitch-wave directions is a ~2-3 s ramp
# (configs/cpg.yaml phase_rate 0.5 rad/s), so a 2 s horizon preferred to keep a backward wave and the
# tail left the corridor (5 consecutive failures, 0.70 m short); 25 x 0.12 s reached every bundled map
# but corridor_room_turn (issue-5 note; solve time +25 %).
horizon_steps: 25            # N prediction steps
step_s: 0.12                 # NMPC step; the CPG is discretised exactly over it (piecewise-constant inputs)
update_s: 0.5                # re-solve period in closed loop (receding horizon)
# Formulation: "lifted" = the paper's decision vector (gait numbers + P_com,1..N and heading with the
# motion model as equality constraints); "condensed" = the CoM eliminated by forward substitution.
formulation: condensed
# Solver: gauss-newton (condensed only: Gauss-Newton SQP with AD Jacobians), ipopt (lifted or
# condensed; the paper's NLP with IPOPT) or sqpmethod (qrqp QP solver). Default gauss-newton, because
# it measured 7-14x faster with no failures (`python -m benchmarks.run --only nmpc`, 6 problems, one
# warm-started solve each, functions compiled (codegen below), three runs: gauss-newton 12-26 / 15-29 ms
# median / p95, 0 of 6 failed; ipopt L-BFGS on the lifted form 169-195 / 187-217 ms with max_iter 10,
# 1 of 6 failed; sqpmethod + qrqp 261 / 493 s). For IPOPT set formulation: lifted, solver: ipopt, max_iter: 60.
solver: gauss-newton
ipopt_hessian: limited-memory   # exact | limited-memory
max_iter: 10
tolerance: 1.0e-4
# gauss-newton: weight rho of the elastic slack (merit ||r||^2 + rho max(violation, 0)); it must exceed the
# constraints' multipliers, or a large cost term (w_next) is traded against corridor violation.
gn_penalty: 1000.0
# Gait numbers chosen by the optimiser, mapped to the full CPG vectors (a 11, omega 11, phi 10):
# [pitch amplitude rad, yaw amplitude rad, phase per joint rad, yaw-wave offset rad, frequency Hz,
#  offset gradient rad (the yaw offset changes by this much from head to tail: the two halves sidewind
#  in opposite directions and the body turns in place, configs/gaits.yaml turn-left/turn-right)]
# Pitch amplitude: a = 0 is a stationary point of the prediction (the motion is even in a: a sign flip
# is a half-period phase shift), and from rest the amplitude ramp (configs/cpg.yaml, 0.5 rad/s) and the
# CPG lag leave a 2 s horizon too short to see any gait move the body, so a loop whose amplitude has
# decayed to 0 may never restart (measured on corridor_room_turn: stuck 0.48 m from the goal for 75 s);
# a lower bound of 0.2 avoided that there, and is the default (narrow_corridor sat at a = 0 for 10 s
# with the calibrated model before it failed).
# Offset gradient (the sixth number; equal bounds would fix it): free, with the turn-left / turn-right
# presets in the multi-start, so that the optimiser can turn the body in place. Fixed at 0 it cannot
# turn the body 90 degrees into the second corridor of maps/corridor_room_turn.yaml (measured with
# corridor_box_margin_m 2.0: the goal disc reached with the box 0.20 m into the wall, or with w_next 1,
# 0.48 m). Free, with w_heading and w_next below, all six bundled maps are reached with the box inside
# the corridor (`cobra plan maps/X.yaml`, issue-5 report). Fixing it again only while no heading
# reference is active was tried too: narrow_corridor then failed (5 consecutive infeasible solves) and
# corridor_room_turn left the corridor by 0.23 m.
gait_lower: [0.2, 0.0, -1.0, -3.1416, 0.3, -3.1416]
gait_upper: [0.6, 0.8, 1.0, 3.1416, 0.6, 3.1416]
# Cost: sum_i w_track ||P_com,i - P_des||^2 + w_reg ||g - g_prev||^2_S (S scales each gait number)
#       + w_yaw_amp * A_yaw^2 (a narrow footprint is preferred when it costs nothing).
w_track: 1.0
w_terminal: 4.0              # extra weight on the last step
w_reg: 0.02
w_yaw_amp: 0.01
# Next-polygon fit: + w_next sum_corners sum_rows hinge(A_next c_N - b_next + corridor_margin_m)^2, the
# terminal box's corners c_N outside the NEXT corridor polygon (smooth hinge of width next_smoothing_m).
# Tracking a look-ahead point alone gives a 2 s horizon no reason to turn the body 90 degrees before a
# corridor that leaves a room at a right angle (turning first makes tracking worse for a while): this
# term rewards moving the box into the polygon it must enter next. 1.0 with the heading reference below
# (without it: corridor_room_turn's box 0.43 m out of the corridor; with both: 0.006 m).
w_next: 1.0
next_smoothing_m: 0.01
# Heading reference: + w_heading sum_i sin^2(psi_box,i - psi_des), on only when the box at its present
# heading would not fit any corridor polygon with the CoM at the goal (closed_loop.reference_heading;
# psi_des = the heading at which it fits best there, or the map's goal heading when it gives one). On
# corridor_room_turn the goal lies 0.15 m inside the second corridor: only a body turned into it fits.
w_heading: 1.0
# Transition heading (closed_loop.transition_heading): also pull the box toward the heading at which it
# fits the corridor polygon after the active one (with the CoM on the nominal path inside it), when at
# its present heading it fits there nowhere: the loop switches polygon only once the whole box is in
# the next one, so a body wider than a passage between obstacles has to turn first (the 1.7 m body
# lying across a 1.2 m gap between two discs waited 80 s against the polygon's edge without it).
transition_heading: true
# Safety check (closed_loop.predicted_excess): before a command is sent, the box's motion over the next
# safety_check_s seconds is predicted with the exact motion model (the plant's eq. 7 threshold, not the
# optimiser's smoothed contacts); if it would leave the corridor (the union of its polygons) further
# than the box is out now, the NMPC is re-solved up to safety_resolves times with the margin raised by
# the predicted excess (+ corridor_margin_m each time), and if that does not help the schedule in force
# is kept when it is predicted to do better. 0 = off. For the kinematic plant the prediction is exact;
# for MuJoCo it is the model's.
# Measured (kinematic plant), 50 generated clutter maps seeds 0-49 (`cobra batch --workers 2`):
#   off:   32 reached, 15 of them with the box inside throughout; 31 maps with a violation; 808 s
#   3.0 s: 24 reached, 19 inside (20 within 0.01 m, against 15); 19 maps with a violation; 2138 s
#   (another 12-map run shared the machine for 17 of its 36 min)
# (a run that is not reached stops at time_limit_s, so the batch takes longer). Seeds 0-11 alone: off
# 10 / 6, 1.0 s 9 / 6, 3.0 s 7 / 6 (12 maps decide little: the loop is chaotic). Bundled maps with
# 3.0 s: all reached, zero violation, wall / traverse 0.35-0.44 (gap 25.9 s traverse instead of 11.0);
# --plant mujoco open_field, narrow_corridor, open_field_forward: nothing flagged, unchanged. The
# violations left come from states from which no constant gait keeps the box inside over the
# horizon (on clutter-5, 3000 random gait vectors at the solves before an exit: none feasible).
safety_check_s: 3.0
safety_resolves: 2
# The plants (--plant) the check is used with. MuJoCo too since its servo follows the XM540 (configs/
# mujoco.yaml actuator; `cobra plan MAP --plant mujoco`, one run each): with the check gap was reached
# in 18.1 s without wall contact (without it 49.6 s, 52 contact samples), scattered in 10.9 s (9.0 s),
# open_field, narrow_corridor and open_field_forward flagged nothing and are unchanged, and
# corridor_room_turn failed either way (0.74 / 0.73 m short). With the former servo (kp 30) the model's
# 3 s prediction was too far from MuJoCo's motion: the check flagged 171 and 202 commands on scattered
# and gap, whose runs failed 0.73 m and 4.29 m from the goal with the box 1.37 and 2.87 m out.
safety_check_plants: [kinematic, mujoco]
# Piecewise gait over the horizon (nmpc.py, gait_pieces): 1 = the paper's gait numbers held over the
# whole horizon; 2 = a second set of gait numbers from piece_split_s on, ramped in from the first (only the
# first is ever sent; the loop re-solves every update_s), the warm start carries the second on. Measured on
# the bundled maps (`cobra plan maps/X.yaml --config FILE` with gait_pieces 2): split 1.5 s failed
# narrow_corridor (5 consecutive "stalled" solves: 12 numbers do not converge in max_iter 10); split 2.4 s
# reached all six with violation 0, traverse open_field 4.5 s (4.9 with 1 piece), open_field_forward 6.5
# (4.0), narrow_corridor 10.6 (8.7), scattered 8.5 (10.5), gap 9.1 (25.9), corridor_room_turn 94.6 (41.4),
# solves about 2x longer. The CPG ramps (configs/cpg.yaml: amplitudes and phases 0.5 rad/s) leave a second
# piece little to change within the horizon: stopping (the hold gait) from 1.2 s on changes the end of a
# 3 s sidewinding prediction by only 0.036 m. Not run on the 50-map batch; 1 stays the default.
gait_pieces: 1
piece_split_s: 1.5
lookahead_m: 1.0             # P_des: point this far along the nominal path ahead of the CoM's projection
corridor_margin_m: 0.03      # box kept this far inside the polygon (the optimiser checks 0.1 s samples)
# (0.06 on the clutter seeds 0-11: 7 reached / 4 with the box inside, against 10 / 6 with 0.03. The box
# does peak between the optimiser's 0.12 s samples, when the body passes straight and its ROM box is
# longest, by up to ~0.05 m; a wider margin cost more runs than those peaks did.)
# Constraint tightening (nmpc.margin_schedule): the margin grows from 0 at the first step to
# corridor_margin_m at margin_ramp_s; a box already outside the active polygon by v0 is allowed v0 at
# first, shrinking to 0 at margin_ramp_s. 0 = the constant margin at every step. With the constant
# margin a box the plant had brought closer to a wall than the margin (the plant is not the smoothed
# model) made every start infeasible, and the "recovery" solves that followed took the box out: on
# generated clutter maps seeds 0-11 (`cobra generate-map --kind clutter --difficulty moderate`) 8 of 12
# were reached, 3 with the box inside throughout; with this ramp and transition_heading below 10 and 6
# (issue-7 report).
margin_ramp_s: 1.0
# CoM height bound at every step: the smooth ground rule can otherwise stand a folded body on its end
# (a closed loop in the 0.3 m corridor reached the goal with the CoM 0.61 m high).
max_com_height_m: 0.25
# Servo velocity limit (configs/cobra.yaml): before a command is sent, each wave's amplitude is scaled
# so that its steady joint speed a * 2 pi f stays below this fraction of the limit; the rest is headroom
# for the CPG's ramp transients (an unsaturated open_field plan at a * 2 pi f = 3.02 rad/s peaked at
# 3.52 rad/s against the 3.1 rad/s limit, and `cobra export-gait` refused it).
servo_velocity_fraction: 0.8
# Below this yaw amplitude (rad) the yaw wave is idle and its phase numbers (yaw offset, offset gradient)
# move no joint: the loop keeps the values in force instead of sending the optimiser's arbitrary ones
# (changing them still drives a CPG phase transient that disturbs the pitch wave; closed_loop.py).
yaw_idle_rad: 0.0             # 0 = off (0.02 was tried: see the issue-5 report)
# Multi-start: warm start from the previous solution, plus these presets (gait numbers) on the first
# solve, after a failure, and every `multistart_every` solves (0 = never again after the first).
# 2 since the solver functions are compiled (codegen below): with 4, corridor_room_turn failed 0.91 m
# short of the goal after 150 s (box 0.023 m out); with 2 all six bundled maps were reached with the box
# inside the corridor (issue-5 report). The room turn stays sensitive to the settings: with 2 and one
# other number changed (w_reg 0.03, lookahead_m 1.1, multistart_keep 3, max_iter 12) it was reached 4 of
# 4 times, but with the box 0.008, 0.11, 0.22 and 0.30 m out of the corridor.
multistart_every: 2
# Gauss-Newton only: of the multi-start candidates run the warm start and the multistart_keep - 1 presets
# of lowest merit at their starting point (0 = all). 3 cut the p95 solve time from ~930 to ~530 ms on the
# bundled maps, all still reached (scattered's violation went 0.012 -> 0.003).
# 4 with the two turning presets (measured with 4). 2 (this session): the warm start and the one preset
# of lowest merit, run side by side in the two solve_threads, so that a multi-start costs about one
# single solve: bundled maps all reached inside, loop solve medians 14-26 ms (with 4: 31-72 ms); 50
# clutter maps 42 reached / 32 inside / 36 within 0.01 m (with 4: 38 / 35 / 36), batch 1024 s
# (docs/MEASUREMENTS.md, closed-loop and batch sections).
multistart_keep: 2
# Gauss-Newton only: the multi-start's starts run in this many threads at once (capped at the number of
# CPUs), each on its own copy of the compiled functions' buffers; the compiled evaluations release the
# GIL. 1 = one after another. The numbers are the same either way (tests/control/test_nmpc_threads.py).
# A multi-start took 59 ms in 2 threads against 99 ms in 1 (benchmark, one run). `cobra batch` caps it
# at its threads per job (COBRA_SOLVE_THREADS).
solve_threads: 2
# Gauss-Newton only: with more than multistart_survivors starts, all of them run multistart_prune_iter
# iterations, and only the multistart_survivors of lowest merit then run on to max_iter (0 = no pruning).
# (5, 2) made a multi-start 72 -> 56 ms and kept the bundled maps reached inside, but gave 40 reached /
# 33 inside of the 50 clutter maps (without: 38 / 35) and 13 / 12 of the 15 family maps (14 / 13);
# (3, 2) left corridor_room_turn 0.097 m out. Off.
multistart_prune_iter: 0
multistart_survivors: 2
presets:
  sidewind-left: [0.35, 0.7, -0.7, 1.5708, 0.5, 0.0]
  sidewind-right: [0.35, 0.7, -0.7, -1.5708, 0.5, 0.0]
  forward: [0.6, 0.0, 0.5, 0.0, 0.5, 0.0]
  backward: [0.6, 0.0, -0.5, 0.0, 0.5, 0.0]
  roll: [0.3, 0.3, 0.0, 1.5708, 0.5, 0.0]
  # configs/gaits.yaml turn-left / turn-right (kinematic plant: 5.7 rad in 10 s, CoM moves 3 cm)
  turn-left: [0.35, 0.7, 0.6, 1.5708, 0.5, -3.1416]
  turn-right: [0.35, 0.7, 0.6, -1.5708, 0.5, -3.1416]
hold: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0]     # safe hold gait (no motion) used if no good parameters exist yet
# Closed loop
# Active polygon: the furthest one holding the box; with polygon_fallback, if no start is feasible in it,
# the previous one holding the box too (closed_loop.py). Used by the room-turn set-up of the issue-5
# report; off by default because it changed scattered.yaml's run (box violation 0.048 m).
polygon_fallback: false
# Per-step polygons (nmpc.NMPC.switch_step): the horizon's steps from the first one at which the warm
# start's predicted box fits the next polygon are constrained by that polygon instead of the active one.
# Off: on the clutter seeds 0-11 it reached 11 (5 inside) against 10 (6 inside) without, and on the
# bundled maps it took corridor_room_turn's box 0.22 m out of the corridor (0 without).
polygon_switch: false
# Corridor union (nmpc.union_row): each box corner must lie in the active polygon OR the next one (a
# smooth min over the two of a smooth max over the rows, log-sum-exp of temperature union_smoothing_m,
# offset to be conservative); the active polygon is then the furthest whose union with the next holds
# the box (closed_loop.union_polygons). Off: on the clutter seeds 0-11 it reached 10, 6 with the box
# inside, the same as without (the violations left come from the solves with no feasible start).
# On the 50 clutter maps (with the goal-pose polygon) it reached 31 against 25 and 26 against 21 "inside"
# by the corner measure, but only 14 keep the whole box inside: four corners in the union of two convex
# polygons do not put the box in it, and the box's middle crossed obstacles (containment.py). Off.
corridor_union: false
union_smoothing_m: 0.003
# Bridge polygon (planning/bridge.py, closed_loop.bridge_for): at every solve, a convex polygon inside the
# union of the corridor polygons that holds the box now, grown from the box toward P_des by the corridor's
# decomposition with the outside of the corridor as the obstacles; the box is constrained by it instead
# of by the active polygon (which still names the next polygon for w_next and the transition heading).
# The box can then lie partly in one polygon and partly in the next: switching polygon no longer needs
# the overlap of the two to hold the whole box (on 8 of 26 failed clutter runs it held none).
# A static polygon is tried after it only if it holds the box. bridge_max_sides: the NMPC's padded rows
# are at least this many when it is on (bridges with more sides are not used).
# Measured, 50 clutter maps seeds 0-49 (`cobra batch --workers 2`): on: 32 reached, 28 with the box
# inside throughout, 17 maps with a violation, 1526 s; off: 28 / 18 / 23, 1755 s. Bundled maps: all
# reached with violation 0 either way; gap 7.4 s (off 25.9), corridor_room_turn 135.0 s (off 35.4).
# Only while the box or P_des is outside the active polygon: corridor_room_turn failed (150 s, 0.051 m).
bridge_polygon: true
bridge_max_sides: 8
# Grow the bridge around the box grown by this much on every side, where the union covers that (0 = the
# box itself): the decomposition otherwise may press a half-plane to within 1 mm of the box's corners
# (41 of 596 bridges at the waypoints of generated maps left less than the 0.03 m corridor margin that
# the NMPC must keep from margin_ramp_s on, so those solves started infeasible). Measured with 0.03
# against 0: 50 clutter maps 31 reached / 30 with the box inside throughout / 15 maps with a violation
# (0: 32 / 29 / 16); generated corridor, gap and room-turn maps seeds 0-4: 14 of 15 reached, 13 within
# 0.01 m (0: 12, all inside); bundled maps all reached with violation 0, corridor_room_turn in 61.5 s
# (0: 135.0 s). The loop is chaotic: maps flip both ways (clutter-39, 42 no longer reached; 41, 49 now).
bridge_grow_m: 0.03
# The kinematic model's pitch waves move the body along its axis at ~0.02-0.03 m/s: corridor_room_turn
# needs ~0.9 m forward out of the first corridor, a 90 degree turn and ~0.9 m forward into the second
# (measured traverse 112 s), so 60 s was too short.
time_limit_s: 150.0
# ... or this much per metre of the nominal path where that is more (a map 20 m x 20 m with a 16.3 m
# path was reached in 117 s; the bundled and generated maps' paths are under 4 m, so their limit stays
# 150 s).
time_limit_per_m_s: 10.0
max_failures: 5              # consecutive solver failures before the run stops with status failed
plant_rate_hz: 200.0
# Compile the solver's functions to C (CasADi CodeGenerator + the machine's C compiler, $CC or cc) once
# per configuration and cache the library in $COBRA_CACHE_DIR (default ~/.cache/cobra): one Gauss-Newton
# residual + Jacobian evaluation then takes 0.67 ms instead of 7.0 ms in CasADi's virtual machine; the
# first build compiles for about 10 s (-O1; -O2 took 15 s and ran 3 % faster). Without a compiler the
# virtual machine is used (cobra_cli/codegen.py).
codegen: true
codegen_flags: ["-O1"]
model:
  contact_epsilon_m: 0.015
  contact_smoothing_m: 0.003
  softmin_m: 0.003
  # Ground plane: the LP "plane below all links highest at the CoM" (robot/motion_model.py) with a log
  # barrier of this weight; 0 would be robot/motion.py's exact facet (the plants use that).
  ground_smoothing_m: 0.005
  ground_prior: 1.0            # slope prior of the barrier LP (times its weight): free slopes -> 0
  ground_newton_steps: 8       # damped Newton steps of the barrier LP, unrolled in the optimiser
  ground_passes: 1             # barrier-LP solves, each in the frame levelled by the previous one
  wls_damping: 1.0e-4
  box_smoothing_m: 0.01
  tilt_rate: true              # the link velocities include the ground tilt's rate (pitch waves propel by it)
  step_velocity: true          # the NMPC takes each step's link motion as the levelled shapes' difference over it
