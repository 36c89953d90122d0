# Randomly scattered obstacles on flat ground (the paper's setting), 8 m x 8 m: 22 circles, boxes and
# convex-ish polygons placed at random (numpy default_rng(7); each at least 0.25 m from the others),
# none within the 2.2 m wide band the straight body sweeps when it sidewinds from start to goal, so the
# goal is reachable with the body's heading held; the obstacles around the band bound the corridor.
name: scattered
bounds: [-4.0, -4.0, 4.0, 4.0]
start: [-1.5, 0.0, 1.5708]    # body along +y; sidewinding moves it along x
goal: [1.5, 0.0]              # 3 m lateral
goal_tolerance: 0.15
obstacles:
  - box: {center: [0.93, 2.94], size: [0.31, 0.35], yaw: 2.74}
  - polygon: [[2.49, 0.98], [2.47, 0.99], [2.4, 1.27], [2.24, 1.25], [1.92, 0.69]]
  - polygon: [[0.22, -1.86], [0.07, -1.62], [0.11, -1.47], [-0.25, -1.63], [-0.17, -2.25], [0.15, -2.18]]
  - circle: {center: [1.79, -3.02], radius: 0.29}
  - polygon: [[0.43, 2.89], [0.23, 2.99], [-0.14, 3.15], [-0.21, 2.97], [-0.23, 2.54]]
  - polygon: [[1.38, 1.56], [1.04, 1.56], [0.72, 1.52], [0.77, 1.41]]
  - circle: {center: [0.52, -2.62], radius: 0.2}
  - circle: {center: [3.17, 0.39], radius: 0.37}
  - polygon: [[-0.83, -1.58], [-0.86, -1.89], [-0.94, -2.01], [-0.51, -2.07]]
  - circle: {center: [-2.79, 3.46], radius: 0.26}
  - polygon: [[-3.33, 1.9], [-3.41, 2.16], [-3.89, 2.0], [-3.83, 1.69], [-3.58, 1.59], [-3.56, 1.65]]
  - polygon: [[-1.18, 3.64], [-1.37, 3.67], [-1.5, 3.45], [-1.48, 3.28], [-0.85, 3.23], [-0.72, 3.26]]
  - polygon: [[3.21, -1.62], [3.17, -1.72], [3.16, -2.03], [3.15, -2.23], [3.25, -2.24], [3.56, -1.88]]
  - polygon: [[-2.04, -2.98], [-2.39, -3.66], [-2.31, -3.57], [-2.17, -3.64], [-2.16, -3.35]]
  - circle: {center: [-3.48, -3.55], radius: 0.21}
  - circle: {center: [-2.31, 0.50], radius: 0.16}
  - circle: {center: [2.72, 2.91], radius: 0.16}
  - circle: {center: [1.12, -2.11], radius: 0.29}
  - circle: {center: [3.29, -0.89], radius: 0.26}
  - box: {center: [-0.92, 1.56], size: [0.25, 0.56], yaw: 2.44}
  - box: {center: [-2.29, -1.73], size: [0.47, 0.57], yaw: 2.82}
  - polygon: [[-0.89, -3.18], [-0.92, -3.17], [-0.88, -3.53], [-0.82, -3.52], [-0.66, -3.84]]
