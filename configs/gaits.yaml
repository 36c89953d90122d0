# Gait presets (cobra_cli/robot/gaits.py): each preset is a full CPG parameter set built from a few gait
# numbers by gaits.gait_vectors (see its docstring for the meaning and sign of each number).
# Conventions: forward = toward the head (ROM x axis), left = +y of the ROM frame, turn > 0 = CCW.
# The numbers were chosen with the kinematic motion model (`cobra gaits` prints what it predicts);
# servo speed a * 2 pi f stays below the 3.1 rad/s of configs/cobra.yaml. References: NOTES "Gait
# references" (CMU gait equation; MuJoCo-measured sidewinding and pitch-wave speeds).
presets:
  # forward/backward (gait-tuning sweep, 10 s from a straight start): kinematic model +0.30 / -0.30 m;
  # MuJoCo with capsule links: the pitch-only body is an inverted pendulum about its contact line (a
  # capsule has no roll stiffness) and topples within ~4 s whatever the pitch/yaw numbers; MuJoCo with
  # flat-bottomed (box) links: +0.97 / -0.77 m upright (same sign as the model, ~3x faster).
  # spatial_phase is per joint index: consecutive pitch joints are 2 x 0.4 = 0.8 rad apart.
  forward:
    description: travelling pitch wave toward the head; narrow footprint (yaw joints straight)
    numbers: {pitch_amplitude: 0.7, yaw_amplitude: 0.0, spatial_phase: 0.4, offset: 0.0, frequency_hz: 0.5}
  backward:
    description: the forward wave reversed (travels toward the tail)
    numbers: {pitch_amplitude: 0.7, yaw_amplitude: 0.0, spatial_phase: -0.4, offset: 0.0, frequency_hz: 0.5}
  sidewind-left:
    description: sidewinding, pitch and yaw waves a quarter period apart; moves to the body's left
    numbers: {pitch_amplitude: 0.35, yaw_amplitude: 0.7, spatial_phase: -0.7, offset: 1.5707963, frequency_hz: 0.5}
  sidewind-right:
    description: mirror of sidewind-left (yaw wave shifted by pi); moves to the body's right
    numbers: {pitch_amplitude: 0.35, yaw_amplitude: 0.7, spatial_phase: -0.7, offset: -1.5707963, frequency_hz: 0.5}
  turn-left:
    description: front half sidewinds one way, rear half the other (offset reversed along the body); turns CCW in place
    numbers: {pitch_amplitude: 0.35, yaw_amplitude: 0.7, spatial_phase: 0.6, offset: 1.5707963, frequency_hz: 0.5, offset_gradient: -3.1415927}
  turn-right:
    description: mirror of turn-left; turns CW in place
    numbers: {pitch_amplitude: 0.35, yaw_amplitude: 0.7, spatial_phase: 0.6, offset: -1.5707963, frequency_hz: 0.5, offset_gradient: -3.1415927}
  # compact in MuJoCo (10 s): ROM turn -6.5 rad is a heading artefact, not a turn: the curled body's link
  # cloud gets nearly round (covariance eigenvalue ratio up to 0.84), so eq. 4's principal axis spins
  # (steps of 0.6 rad per sample); head yaw changes +0.12 rad, tail-to-head chord +0.11 rad.
  compact:
    description: large-amplitude, long-wavelength sidewinding; shortest box (largest half extent ~0.52 m instead of 0.85 m)
    numbers: {pitch_amplitude: 0.2, yaw_amplitude: 1.3, spatial_phase: -0.5, offset: 1.5707963, frequency_hz: 0.35}
  roll:
    description: arc rolling (no spatial phase, pitch and yaw a quarter period apart); rolls sideways, to the right with this offset
    numbers: {pitch_amplitude: 0.2, yaw_amplitude: 0.2, spatial_phase: 0.0, offset: 1.5707963, frequency_hz: 0.5}
