# The paper's experiment: a straight corridor 0.3 m wide (inner faces at y = +-0.15) between two walls,
# 3.5 m long. The 1.7 m robot starts inside it, aligned with its axis (CoM 0.77 m behind the head,
# 0.93 m ahead of the tail), and must advance 0.6 m along the axis without leaving the corridor.
name: narrow-corridor
bounds: [-2.0, -1.0, 2.5, 1.0]
start: [0.0, 0.0, 0.0]        # head along +x, the body spans x = -0.93 .. 0.77
goal: [0.6, 0.0]
goal_tolerance: 0.15
obstacles:
  - box: {center: [0.25, 0.25], size: [3.5, 0.2], yaw: 0.0}    # upper wall, y = 0.15 .. 0.35
  - box: {center: [0.25, -0.25], size: [3.5, 0.2], yaw: 0.0}   # lower wall, y = -0.35 .. -0.15
