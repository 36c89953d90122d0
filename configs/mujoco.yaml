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
  # straight start (`cobra simulate --gait G --engine mujoco`, `cobra validate-rom`), with the servo below:
  #                          box      capsule
  #   forward    fwd, m    +1.077    +0.148 (lateral +0.26, toppled)
  #   backward   fwd, m    -0.827    -0.036 (lateral +0.28, toppled)
  #   sidewind-left dist, m  2.303     2.321
  #   roll       dist, m     1.171     1.125
  #   turn-left  turn, rad   7.07
  #   validate-rom: contact_agreement 0.948 / 0.947 (the paper's eq. 7 on origins: 0.790 / 0.836),
  #   median relative CoM error 0.305 / 0.282, open-loop relative error 0.141 / 0.068
  #   (with the former servo kp 30, kv 0.3: forward +0.971 / +0.209, roll 0.707 / 1.134, validate-rom
  #   0.762 / 0.817 (origins), 0.34 / 0.29, 0.255 / 0.165)
  # box is the default: only it lets the corridor's pitch wave (issue 5) stay upright.
  shape: box
  box_clearance_m: 0.0          # box length = link span minus this (gap at the joints; 0 = touching)
actuator:
  # Position servo, from the XM540-W270 (configs/cobra.yaml servo) rather than [notes]' kp 30, kv 0.3:
  # kp: at the default position P gain 800 (KPP = 800 / 128 PWM units per tick) the PWM saturates
  # (885) at 141.6 ticks = 0.217 rad of error, where the servo gives its 10.6 N m stall torque:
  # 10.6 / 0.217 = 49 N m / rad. kv: the motor's back-EMF; at a fixed PWM the torque falls from stall
  # at rest to 0 at the no-load speed (30 rpm = 3.14 rad/s): 10.6 / 3.14 = 3.4 N m s / rad.
  # Measured against kp 30 / kv 0.3 (`cobra validate-rom`, sidewind-left 10 s): pitch joints reach
  # 78-83 % of the commanded amplitude (71-75 %), the heading drifts 12 degrees from the model's (28),
  # open-loop relative error 0.141 (0.255), 0.1 s median relative error 0.305 (0.340), contact
  # agreement 0.948 (0.939); `cobra plan MAP --plant mujoco` reached 5 of the 6 bundled maps inside the
  # corridor (open_field, narrow_corridor, open_field_forward, scattered, gap; README).
  # kp 60 / kv 0.6 and kp 100 / kv 1.0 gave open-loop 0.154 / 0.125 but 0.1 s errors 0.353 / 0.401.
  kp: 49.0                      # N m / rad
  kv: 3.4                       # N m s / rad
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
