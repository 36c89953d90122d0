# `cobra simulate` / `cobra gaits` / `cobra validate-rom` (cobra_cli/sim/kinematic.py SimSettings).
snapshots: 6               # body snapshots (with their boxes) drawn on sim.png
gait_warmup_cycles: 3      # `cobra gaits`: cycles run from the settled CPG state before the measured one
max_duration_s: 3600.0     # `cobra simulate` / `cobra validate-rom` --duration above this is refused (exit 2)
