# Nominal CoM path planning (paper: "a high-level planner generates a nominal CoM trajectory via A*").
# Clearance between the CoM path and any obstacle, m. The corridor map is 0.3 m wide, so this must stay
# below 0.15 m; start and goal closer than this to an obstacle are refused by the map loader.
clearance_m: 0.10
