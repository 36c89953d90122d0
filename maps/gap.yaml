# A wall across the field (y = -0.1 .. 0.1) with one 2.4 m gap (x = -0.3 .. 2.1). The CoM alone could
# cross anywhere in the gap, but the straight 1.7 m body sidewinding with its heading held (along x,
# 0.93 m behind and 0.77 m ahead of the CoM, plus 0.05 m margins) fits only if the CoM crosses between
# x = 0.68 and 1.28: the safety corridor, not the CoM path, is the binding constraint here. The straight
# start-goal line crosses at x = 1.0.
name: gap
bounds: [-3.0, -3.0, 3.0, 3.0]
start: [0.4, -1.2, 0.0]       # body along x, sidewinding moves it along y
goal: [1.6, 1.2]
goal_tolerance: 0.15
obstacles:
  - box: {center: [-1.65, 0.0], size: [2.7, 0.2]}    # wall x = -3.0 .. -0.3
  - box: {center: [2.55, 0.0], size: [0.9, 0.2]}     # wall x = 2.1 .. 3.0
