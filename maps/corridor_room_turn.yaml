# A 0.5 m corridor (y = -0.25 .. 0.25, x = -1.4 .. 0) opens into a 2.6 m x 2.6 m room (x = 0 .. 2.6,
# y = -1.3 .. 1.3), large enough to turn the 1.7 m body (it sweeps a 1.96 m circle about its CoM);
# a second 0.5 m corridor (x = 1.55 .. 2.05) leaves the room's upper wall at 90 degrees.
# The robot starts in the mouth of the first corridor, tail (0.83 m behind the CoM) inside it, head in
# the room; the goal is the mouth of the second corridor. CoM path about 2.3 m.
name: corridor-room-turn
bounds: [-1.6, -1.7, 3.0, 3.0]
start: [0.1, 0.0, 0.0]
goal: [1.8, 1.45]
goal_tolerance: 0.15
obstacles:
  # first corridor
  - box: {center: [-0.7, 0.35], size: [1.4, 0.2]}
  - box: {center: [-0.7, -0.35], size: [1.4, 0.2]}
  # room: left wall (with the first corridor's opening), bottom, right, top (with the second's opening)
  - box: {center: [-0.1, 0.875], size: [0.2, 1.25]}
  - box: {center: [-0.1, -0.875], size: [0.2, 1.25]}
  - box: {center: [1.3, -1.4], size: [3.0, 0.2]}
  - box: {center: [2.7, 0.0], size: [0.2, 3.0]}
  - box: {center: [0.675, 1.4], size: [1.75, 0.2]}
  - box: {center: [2.425, 1.4], size: [0.75, 0.2]}
  # second corridor
  - box: {center: [1.45, 2.15], size: [0.2, 1.3]}
  - box: {center: [2.15, 2.15], size: [0.2, 1.3]}
