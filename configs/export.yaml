# Servo trajectory export (cobra export-gait, cobra_cli/export/).
# The trajectory regenerated from a plan's CPG schedule must match the plan's recorded joints within
# this, rad (it is the same code, so the difference is float round-off; a larger one means the CPG
# settings differ from the planner's, and the export is refused).
match_tolerance_rad: 1.0e-5
# Accepted --rate range, Hz (the CPG itself runs at configs/cpg.yaml rate_hz = 200 Hz).
min_rate_hz: 1.0
max_rate_hz: 10000.0
# Longest trajectory accepted (a preset's --duration, a plan's joints.t or cpg.duration_s), s.
max_duration_s: 3600.0
