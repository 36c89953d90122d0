# COBRA, the 12-link snake robot of Salagame et al. (arXiv 2503.06402), as the reduced-order model,
# the MuJoCo model and the servo export all see it. Sources: [paper] the paper; [notes] estimates in
# shared/NOTES.md (COBRA's own values are unpublished); [robotis] Dynamixel X-series documentation.
name: COBRA
links:
  count: 12                     # [paper] 12 links, base frame at the head module (link 1)
  # Distance between consecutive link origins (point masses), head to tail, 11 values. [paper] the
  # robot measures 1.7 m in its forward gait: the ROM's 12 points span 1.7 m (1.7/11 each), so a
  # straight body has Delta = (0.85, 0, 0). Joint J_i sits midway between link i and link i+1.
  spacing_m: [0.154545, 0.154545, 0.154545, 0.154545, 0.154545, 0.154545,
              0.154545, 0.154545, 0.154545, 0.154545, 0.154545]
  # [notes] estimate: about 0.45 kg per module (servo + housing + battery), head about 1.0 kg, ~6 kg total.
  mass_kg: [1.0, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45]
  radius_m: 0.035               # [notes] capsule radius used in MuJoCo trials; contact geometry only
joints:
  # [paper] odd joints J1, J3, ..., J11 (from the head) pitch, even joints J2, ..., J10 yaw. (A lab page
  # describes the hardware as 6 yaw + 5 pitch; the paper's order is followed.)
  axes: [pitch, yaw, pitch, yaw, pitch, yaw, pitch, yaw, pitch, yaw, pitch]
  lower_rad: -1.5708            # [notes] +-90 degrees, no published source; a scalar or 11 values
  upper_rad: 1.5708
servo:
  # [notes] Dynamixel 540 class, e.g. XM540-W270: ~10.6 N m stall at 12 V, ~3.1 rad/s no load.
  model: XM540-W270
  velocity_limit_rad_s: 3.1
  torque_limit_nm: 10.0
  # [robotis] X-series position units: 4096 ticks per revolution, 2048 at the centre.
  ticks_per_rev: 4096
  center_ticks: 2048
  ids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]            # bus id of the servo of J1..J11 (estimate)
  direction: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]        # +1 or -1: servo sense relative to the model's joint
  zero_offset_ticks: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]  # calibration offset added at export
