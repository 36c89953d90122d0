# MuJoCo high-fidelity simulation of the robot in configs/cobra.yaml (issue 4). Sources: [notes]
# shared/NOTES.md (settings seen to work on this machine with mujoco 4.0.1); [mujoco] MuJoCo docs.
physics:
  timestep_s: 0.001             # [notes] 1 ms; the control period must be a whole number of steps
  integrator: implicitfast      # [notes]
  solver: Newton                # [notes]
  # Friction cone. [notes] used elliptic; measured here (10 s sidewind-left, same machine and load):
  # elliptic 17-21x real time stepping alone, pyramidal 27-35x (the elliptic Newton Hessian update
  # dominates the step); CoM distance 2.76 vs 2.88 m and the validate-rom numbers agree within a few
  # per cent (contact agreement 0.806 vs 0.811, median relative CoM error 0.41 vs 0.39). Pyramidal is
  # used for speed; the normal force is then the sum of the pyramid edge forces.
  cone: pyramidal
  iterations: 50
  noslip_iterations: 0          # MuJoCo's no-slip post-pass: 3-10 tried, contact slip unchanged
  impratio: 1.0                 # friction-to-normal impedance (elliptic only); 10 tried: no gain
  gravity: [0.0, 0.0, -9.81]
contact:
  condim: 3                     # [notes] sliding friction only
  friction: 0.6                 # isotropic sliding friction coefficient, robot and ground [notes: 0.6]
  # [notes] stiff contact: the default solref 0.02 slips 4-5 times more; solref time constant must be
  # at least twice the timestep or MuJoCo clamps it.
  solref: [0.005, 1.0]
  solimp: [0.95, 0.99, 0.001]
  margin_m: 0.0                 # contact margin (1-2 mm tried: no change to the contact chatter)
  self_collision: true          # links that are not neighbours collide with each other
links:
  # Collision shape of each link, spanning joint to joint (generated from configs/cobra.yaml):
  # box = flat-bottomed 2r x 2r cross-section (r = description radius; origin rests at height r),
  # capsule = radius r. Capsules roll freely about their axis, so a body bent only in pitch stands on
  # one line of contacts and topples (no pitch-wave gait stays upright). Measured, 10 s from a
  # straight start (`cobra simulate --gait G --engine mujoco`, `cobra validate-rom`):
  #                          box      capsule
  #   forward    fwd, m    +0.971    +0.209 (lateral +0.24, toppled, half-width 0.25 m)
  #   backward   fwd, m    -0.770    -0.152 (lateral +0.43, toppled)
  #   sidewind-left dist, m  2.233     2.296
  #   roll       dist, m     0.707     1.134
  #   turn-left  turn, rad   6.94      6.04
  #   validate-rom: contact_agreement 0.762 / 0.817, median relative CoM error 0.34 / 0.29,
  #   open-loop relative error 0.255 / 0.165 (the motion model's capsule arc rolling fits capsules)
  # box is the default: only it lets the corridor's pitch wave (issue 5) stay upright.
  shape: box
  box_clearance_m: 0.0          # box length = link span minus this (gap at the joints; 0 = touching)
actuator:
  kp: 30.0                      # [notes] position servo gain, N m / rad (kp 5 gave 60 % of the distance)
  kv: 0.3                       # [notes] velocity damping of the servo, N m s / rad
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
ground_contact:
  # Physics contact per link from MuJoCo's contact list: on above force_on_n, off below force_off_n
  # (hysteresis against flicker at patch edges [notes]). A link's weight is about 4.4 N.
  force_on_n: 0.5
  force_off_n: 0.2
  # Debounce: the stiff contact chatters (measured: a link resting on its capsule end drops to zero
  # force for 1-2 logged samples while its origin height changes by < 0.1 mm), so a contact ends
  # only after the force stayed below force_off_n this long. 0 = no debounce (one sample).
  min_off_s: 0.015
video:
  width: 480
  height: 360
  fps: 20
validation:
  gait: sidewind-left
  duration_s: 10.0
  horizon_s: 0.1                # [paper] 0.1 s prediction horizon (5 % of the gait cycle)
  reset_period_s: 0.1           # [paper] the prediction is reset at the end of each horizon
  # Joints fed to the motion model over each horizon: commanded (the CPG trajectory, as the paper
  # predicts "over the CPG trajectory"; increments added to the simulated joints at the horizon
  # start) or simulated (the joints MuJoCo's servos actually reached). The other one is reported too.
  joints_source: commanded
  open_loop_joints: commanded   # same choice for the whole-run open-loop prediction
  contact_links: [3, 8]         # links (1-based) shown in the contact-signal figure (paper: two links)
