# NMPC over CPG parameters (paper section "Nonlinear Model Predictive Control") and its closed loop.
# shared/NOTES.md: the paper's 0.1 s horizon fails closed loop (CPG lag); about one gait cycle works.
horizon_steps: 20            # N prediction steps
step_s: 0.1                  # NMPC step; the CPG is discretised exactly over it (piecewise-constant inputs)
update_s: 0.5                # re-solve period in closed loop (receding horizon)
# Formulation: "lifted" = the paper's decision vector (gait numbers + P_com,1..N and heading with the
# motion model as equality constraints); "condensed" = the CoM eliminated by forward substitution.
formulation: condensed
# Solver: gauss-newton (condensed only: Gauss-Newton SQP with AD Jacobians), ipopt (lifted or
# condensed; the paper's NLP with IPOPT) or sqpmethod (qrqp QP solver). Default gauss-newton, because
# it measured 5x faster with no failures (`python -m benchmarks.run --only nmpc`, 6 problems, one
# warm-started solve each: gauss-newton 208 / 218 ms median / p95, 0 of 6 failed; ipopt L-BFGS on the
# lifted form 1009 / 1063 ms, 2 of 6 failed; sqpmethod + qrqp 3801 / 5182 ms). For IPOPT set
# formulation: lifted, solver: ipopt, max_iter: 60.
solver: gauss-newton
ipopt_hessian: limited-memory   # exact | limited-memory
max_iter: 10
tolerance: 1.0e-4
# Gait numbers chosen by the optimiser, mapped to the full CPG vectors (a 11, omega 11, phi 10):
# [pitch amplitude rad, yaw amplitude rad, phase per joint rad, yaw-wave offset rad, frequency Hz]
gait_lower: [0.0, 0.0, -1.0, -3.1416, 0.3]
gait_upper: [0.6, 0.8, 1.0, 3.1416, 0.6]
# Cost: sum_i w_track ||P_com,i - P_des||^2 + w_reg ||g - g_prev||^2_S (S scales each gait number)
#       + w_yaw_amp * A_yaw^2 (a narrow footprint is preferred when it costs nothing).
w_track: 1.0
w_terminal: 4.0              # extra weight on the last step
w_reg: 0.02
w_yaw_amp: 0.01
lookahead_m: 1.0             # P_des: point this far along the nominal path ahead of the CoM's projection
corridor_margin_m: 0.03      # box kept this far inside the polygon (the optimiser checks 0.1 s samples)
# CoM height bound at every step: the smooth ground rule can otherwise stand a folded body on its end
# (a closed loop in the 0.3 m corridor reached the goal with the CoM 0.61 m high).
max_com_height_m: 0.25
# Servo velocity limit (configs/cobra.yaml): before a command is sent, each wave's amplitude is scaled
# so that its steady joint speed a * 2 pi f stays below this fraction of the limit; the rest is headroom
# for the CPG's ramp transients (an unsaturated open_field plan at a * 2 pi f = 3.02 rad/s peaked at
# 3.52 rad/s against the 3.1 rad/s limit, and `cobra export-gait` refused it).
servo_velocity_fraction: 0.8
# Multi-start: warm start from the previous solution, plus these presets (gait numbers) on the first
# solve, after a failure, and every `multistart_every` solves (0 = never again after the first).
multistart_every: 4
presets:
  sidewind-left: [0.35, 0.7, -0.7, 1.5708, 0.5]
  sidewind-right: [0.35, 0.7, -0.7, -1.5708, 0.5]
  forward: [0.6, 0.0, 0.5, 0.0, 0.5]
  backward: [0.6, 0.0, -0.5, 0.0, 0.5]
  roll: [0.3, 0.3, 0.0, 1.5708, 0.5]
hold: [0.0, 0.0, 0.0, 0.0, 0.5]     # safe hold gait (no motion) used if no good parameters exist yet
# Closed loop
time_limit_s: 60.0
max_failures: 5              # consecutive solver failures before the run stops with status failed
plant_rate_hz: 200.0
model:
  contact_epsilon_m: 0.015
  contact_smoothing_m: 0.003
  softmin_m: 0.003
  ground_weight_m: 0.01
  plane_regularisation: 1.0e-3
  wls_damping: 1.0e-4
  box_smoothing_m: 0.01
  tilt_rate: false
