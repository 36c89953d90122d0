# NMPC over CPG parameters (paper section "Nonlinear Model Predictive Control") and its closed loop.
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
horizon_steps: 25            # N prediction steps
step_s: 0.12                 # NMPC step; the CPG is discretised exactly over it (piecewise-constant inputs)
update_s: 0.5                # re-solve period in closed loop (receding horizon)
formulation: condensed       # lifted (the paper's: gait numbers + P_com, heading as variables) | condensed (CoM substituted out)
solver: gauss-newton         # gauss-newton (condensed only) | ipopt (lifted or condensed; then max_iter ~60)
ipopt_hessian: limited-memory   # ipopt: exact | limited-memory
max_iter: 10                 # solver iterations per start
tolerance: 1.0e-4            # solver convergence tolerance
gn_penalty: 1000.0           # gauss-newton: weight of the elastic slack (must exceed the constraints' multipliers)
# Gait numbers: [pitch amplitude rad, yaw amplitude rad, phase per joint rad, yaw-wave offset rad,
#  frequency Hz, offset gradient rad (head-to-tail change of the yaw offset: turns in place)]; equal bounds fix one
gait_lower: [0.2, 0.0, -1.0, -3.1416, 0.3, -3.1416]   # lower bounds (pitch amplitude > 0: a = 0 is a stationary point)
gait_upper: [0.6, 0.8, 1.0, 3.1416, 0.6, 3.1416]      # upper bounds (the joint limits bound the amplitudes too)
w_track: 1.0                 # weight of ||P_com,i - P_des||^2
w_terminal: 4.0              # extra weight on the last step
w_reg: 0.02                  # weight of the scaled change of the gait numbers between solves
w_yaw_amp: 0.01              # weight of the yaw amplitude^2 (a narrow footprint when it costs nothing)
w_next: 1.0                  # weight of the terminal box's corners outside the next corridor polygon
next_smoothing_m: 0.01       # width of that term's smooth hinge
w_heading: 1.0               # weight of sin^2(box heading - reference heading) when a reference is on
transition_heading: true     # pull the box toward the heading at which it fits the next polygon, when it fits there nowhere
safety_check_s: 3.0          # exact-model prediction of each command over this many s (control/safety.py); 0 = off
safety_resolves: 2           # re-solves with a raised margin when the prediction leaves the corridor (A* loop)
lookahead_m: 1.0             # P_des: point this far along the nominal path ahead of the CoM's projection
corridor_margin_m: 0.03      # box kept this far inside the polygon
margin_ramp_s: 1.0           # the margin grows from 0 (minus the box's present excess) to corridor_margin_m over this time; 0 = constant
max_com_height_m: 0.25       # CoM height bound at every step (no standing a folded body on its end)
servo_velocity_fraction: 0.8 # wave amplitudes scaled so the steady joint speed stays below this fraction of the servo limit
yaw_idle_rad: 0.0            # below this yaw amplitude the yaw phase numbers in force are kept; 0 = off
multistart_every: 2          # presets join the warm start every this many solves (and after a failure); 0 = first solve only
multistart_keep: 2           # gauss-newton: run the warm start and the keep - 1 presets of lowest merit; 0 = all
solve_threads: 2             # gauss-newton: starts run in this many threads (capped by CPUs and COBRA_SOLVE_THREADS)
multistart_prune_iter: 0     # gauss-newton: after this many iterations only multistart_survivors run on; 0 = no pruning
multistart_survivors: 2      # gauss-newton: starts kept by the pruning
presets:                     # multi-start gait numbers (configs/gaits.yaml presets as the six numbers)
  sidewind-left: [0.35, 0.7, -0.7, 1.5708, 0.5, 0.0]
  sidewind-right: [0.35, 0.7, -0.7, -1.5708, 0.5, 0.0]
  forward: [0.6, 0.0, 0.5, 0.0, 0.5, 0.0]
  backward: [0.6, 0.0, -0.5, 0.0, 0.5, 0.0]
  roll: [0.3, 0.3, 0.0, 1.5708, 0.5, 0.0]
  turn-left: [0.35, 0.7, 0.6, 1.5708, 0.5, -3.1416]
  turn-right: [0.35, 0.7, 0.6, -1.5708, 0.5, -3.1416]
hold: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0]     # safe hold gait (no motion) used if no good parameters exist yet
bridge_polygon: true         # constrain the box by a convex polygon inside the corridor's union grown toward P_des (planning/bridge.py)
bridge_max_sides: 8          # the NMPC's padded rows are at least this many with bridges on (larger bridges unused)
bridge_grow_m: 0.03          # grow the bridge around the box enlarged by this much where the union has room
time_limit_s: 150.0          # simulated-time budget of a run
time_limit_per_m_s: 10.0     # ... or this much per metre of the nominal path where that is more
max_failures: 5              # consecutive solver failures before the run stops with status failed
codegen: true                # compile the solver's functions to C once and cache them ($COBRA_CACHE_DIR)
codegen_flags: ["-O1"]       # C compiler flags of that build
model:
  ground_rule: plane           # plane (LS plane, lowness-weighted) | hull (LP facet); plane: as fast and as close to MuJoCo (docs/DESIGN.md)
  contact_epsilon_m: 0.015     # eq. (7) contact threshold (paper)
  contact_smoothing_m: 0.003   # sigmoid width of the optimiser's contacts
  softmin_m: 0.003             # softmin temperature of the optimiser's lowest link
  ground_weight_m: 0.05        # plane: lowness scale of the plane's second fit (pitch waves go the right way)
  plane_regularisation: 1.0e-3 # plane: m^2 per unit slope^2 in the plane fits
  ground_smoothing_m: 0.005    # hull: log-barrier weight of the optimiser's ground-plane LP (0 = the exact facet)
  ground_prior: 1.0            # hull: slope prior of the barrier LP (times its weight): free slopes -> 0
  ground_newton_steps: 8       # hull: damped Newton steps of the barrier LP, unrolled in the optimiser
  ground_passes: 1             # hull: barrier-LP solves, each in the frame levelled by the previous one
  wls_damping: 1.0e-4          # rotational damping of eq. (9)'s least squares (m^2)
  box_smoothing_m: 0.01        # log-sum-exp width of the optimiser's box extent
  tilt_rate: true              # hull: the link velocities include the ground tilt's rate (pitch waves propel by it)
  step_velocity: true          # hull: the NMPC takes each step's link motion as the levelled shapes' difference over it
