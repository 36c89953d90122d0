# Map loading and validation (cobra_cli/world/mapfile.py). The robot's planning clearance is read from
# configs/planning.yaml (clearance_m); the body's length and CoM come from configs/cobra.yaml.
# goal_tolerance used when a map does not give one, m.
default_goal_tolerance_m: 0.15
# Half-width of the initial straight body's footprint: the head-to-tail segment (1.7 m) buffered by this,
# m. It must not touch any obstacle and must stay inside the bounds (links are 0.035 m capsules).
body_margin_m: 0.05
# Segments per quarter circle of the polygon that stands for a circle obstacle (the polygon circumscribes
# the circle, so it is conservative; the exact centre and radius stay in Obstacle.params).
circle_quad_segs: 32
# Largest coordinate magnitude accepted, m (guards the geometry against overflow).
max_abs_coordinate_m: 10000.0
