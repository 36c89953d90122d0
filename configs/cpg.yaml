# Coupled CPG of the paper's section "Low-level Joint Control" (after Bing et al. 2017).
rate_hz: 200.0        # [paper] the CPG runs at 200 Hz
# Phase coupling gain mu: the slowest relative-phase mode decays with rate mu * (2 - 2 cos(pi/11))
# = 0.081 mu, i.e. a time constant of 1.2 s at mu = 10 (NOTES measured 2.5 s at mu = 5).
mu: 10.0
# Amplitude gain gamma: r'' = gamma^2 (a - r) - gamma r', damping ratio 0.5; settles in about 8/gamma s.
gamma: 20.0
# Rate limits on the commanded inputs: every change (the start from a straight body, each NMPC update)
# is sent as a ramp of small steps, one row every row_period_s, so that the CPG's own transients stay
# within the servo's velocity limit (configs/cobra.yaml servo.velocity_limit_rad_s, 3.1 rad/s).
ramp:
  amplitude_rate: 0.5     # rad/s
  frequency_rate: 1.0     # rad/s^2
  phase_rate: 0.5         # rad/s
  row_period_s: 0.02      # s, a whole number of CPG steps
