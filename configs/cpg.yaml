# Coupled CPG of the paper's section "Low-level Joint Control" (after Bing et al. 2017).
rate_hz: 200.0        # [paper] the CPG runs at 200 Hz
# Phase coupling gain mu: the slowest relative-phase mode decays with rate mu * (2 - 2 cos(pi/11))
# = 0.081 mu, i.e. a time constant of 1.2 s at mu = 10 (NOTES measured 2.5 s at mu = 5).
mu: 10.0
# Amplitude gain gamma: r'' = gamma^2 (a - r) - gamma r', damping ratio 0.5; settles in about 8/gamma s.
gamma: 20.0
