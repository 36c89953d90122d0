# A 0.15 m wall across the map (x = -0.075 .. 0.075) with one 0.40 m gap (y = -0.925 .. -0.525). The
# robot starts east of it with its body 45 degrees off the gap's axis, head to the north-west, so the
# 1.7 m body has to turn and line up with the gap before it can crawl through (no gait but the axial
# crawl fits it); the goal lies 0.55 m west of the wall, in line with the gap.
name: gap-wall-turn
bounds: [-1.6, -1.8, 2.0, 1.6]
start: [0.9, -0.3, 2.4]
goal: [-0.55, -0.7]
goal_tolerance: 0.15
obstacles:
  - box: {center: [0.0, 0.5375], size: [0.15, 2.125]}
  - box: {center: [0.0, -1.3625], size: [0.15, 0.875]}
