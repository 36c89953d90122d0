# Open flat ground, no obstacles: a sidewinding test. The goal is 1.5 m to the side of the straight body
# (lateral to the start heading); sidewinding covers it in under 10 s at about 0.2 m/s.
name: open-field
bounds: [-3.0, -3.0, 3.0, 3.0]
start: [0.0, 0.0, 0.0]        # CoM at the centre, head along +x
goal: [0.0, 1.5]              # 1.5 m lateral
goal_tolerance: 0.15
obstacles: []
