# The open field of open_field.yaml with an axial goal: 0.5 m ahead along the body axis, the direction
# a travelling pitch wave moves the body (about 0.01-0.03 m/s, so 20-50 s).
name: open-field-forward
bounds: [-3.0, -3.0, 3.0, 3.0]
start: [0.0, 0.0, 0.0]        # CoM at the centre, head along +x
goal: [0.5, 0.0]              # 0.5 m axial
goal_tolerance: 0.15
obstacles: []
