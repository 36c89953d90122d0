# Kinematic simulation engine (cobra_cli/sim/kinematic.py) and `cobra simulate` / `cobra gaits`.
chunk_steps: 2000          # the motion model is evaluated vectorised over chunks of this many CPG steps
progress_min_steps: 6000   # show a progress bar on stderr for runs longer than this many steps
snapshots: 6               # body snapshots (with their boxes) drawn on sim.png
gait_warmup_cycles: 3      # `cobra gaits`: cycles run from the settled CPG state before the measured one
max_duration_s: 3600.0     # `cobra simulate` / `cobra validate-rom` --duration above this is refused (exit 2)
