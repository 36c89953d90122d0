# MuJoCo high-fidelity simulation of the robot in configs/cobra.yaml. Sources: [notes] shared/NOTES.md
# (settings seen to work on this machine with mujoco 4.0.1); [mujoco] MuJoCo docs.
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
physics:
  timestep_s: 0.001             # [notes] 1 ms; the control period must be a whole number of steps
  integrator: implicitfast      # [notes]
  solver: Newton                # [notes]
  cone: pyramidal               # friction cone: pyramidal (faster, same results here) | elliptic
  iterations: 50                # solver iterations per step
  noslip_iterations: 0          # MuJoCo's no-slip post-pass iterations
  impratio: 1.0                 # friction-to-normal impedance (elliptic only)
  gravity: [0.0, 0.0, -9.81]    # m/s^2
contact:
  condim: 3                     # [notes] sliding friction only
  friction: 0.6                 # isotropic sliding friction coefficient, robot and ground [notes: 0.6]
  solref: [0.005, 1.0]          # stiff contact [notes]; the time constant must be >= 2 timesteps
  solimp: [0.95, 0.99, 0.001]   # contact impedance
  margin_m: 0.0                 # contact margin
  self_collision: true          # links that are not neighbours collide with each other
links:
  shape: box                    # link collision shape, joint to joint: box (flat-bottomed 2r x 2r; stays upright) | capsule (radius r)
  box_clearance_m: 0.0          # box length = link span minus this (gap at the joints; 0 = touching)
actuator:                       # position servo from the XM540-W270 (configs/cobra.yaml servo)
  kp: 49.0                      # N m / rad: stall torque over the error at which the PWM saturates
  kv: 3.4                       # N m s / rad: stall torque over the no-load speed (back-EMF)
  armature: 0.01                # [notes] joint armature (rotor inertia), kg m^2
  damping: 0.05                 # [notes] joint damping, N m s / rad
  # force range = +- the servo torque limit of the robot description (servo.torque_limit_nm)
walls:
  height_m: 0.3                 # map obstacles become static walls of this height
  friction: 0.3                 # robot-wall friction coefficient
control:
  rate_hz: 200.0                # [paper] joint references at the CPG rate (zero-order hold)
  log_rate_hz: 200.0            # state / contact logging rate (a divisor of the control rate's steps)
  settle_s: 0.2                 # the straight body rests on the ground this long before the gait starts
ground_contact:                 # physics contact per link from MuJoCo's contact list, with hysteresis [notes]
  force_on_n: 0.5               # on above this force (a link's weight is about 4.4 N)
  force_off_n: 0.2              # off below this force
  min_off_s: 0.015              # ... for at least this long (debounce of the stiff contact's chatter); 0 = one sample
video:
  width: 480                    # pixels
  height: 360                   # pixels
  fps: 20                       # frames per second
validation:
  gait: sidewind-left           # gait of `cobra validate-rom`
  duration_s: 10.0              # its simulated time, s
  horizon_s: 0.1                # [paper] 0.1 s prediction horizon (5 % of the gait cycle)
  reset_period_s: 0.1           # [paper] the prediction is reset at the end of each horizon
  joints_source: commanded      # joints fed to the motion model per horizon: commanded (CPG) | simulated
  open_loop_joints: commanded   # same choice for the whole-run open-loop prediction
  contact_links: [3, 8]         # links (1-based) shown in the contact-signal figure (paper: two links)
