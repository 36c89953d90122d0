# Reduced-order model (paper eqs. 2-7) and kinematic motion model (eq. 9), cobra_cli/robot/{rom,motion}.py.
epsilon_m: 0.015                 # [paper] eq. (7): a link is in contact within epsilon of the box base
# Smooth forms for the optimiser (the plant uses the exact eq. 6 max and eq. 7 threshold):
# Eq. (4) guard (numpy ROM): while the ratio min/max of the planar scatter eigenvalues of the link
# cloud exceeds this, its principal axis is ill-defined and the previous heading is kept. Measured in
# MuJoCo (10 s): compact's curled body reaches 0.98 and its axis jumps 0.6 rad per sample above 0.72;
# sidewind/roll stay below 0.03, turn-left below 0.37. 1.0 disables the guard.
heading_hold_ratio: 0.5
smooth_contact_width_m: 0.003    # sigmoid width of the smooth contact weight (NOTES prototype: 3 mm)
softmin_temperature_m: 0.003     # softmin temperature for the lowest link height
smooth_max_temperature_m: 0.01   # log-sum-exp temperature of the smooth box extent (over-approximates)
# No-slip least squares (eq. 9, planar form). The damping keeps one or zero contacts finite (hold):
damping_translation: 1.0e-6      # added to sum(w) (dimensionless weight units)
damping_rotation_m2: 1.0e-4      # added to sum(w |r|^2), m^2: one contact -> no spurious spin
# Ground-plane rule (motion.py): the body rests on the supporting facet of its lower convex hull
# under the CoM (single link, pair or triple). A candidate facet is accepted if no link lies more
# than this below it (absorbs round-off and near-planar bodies) and the CoM's ground projection lies
# within support_margin_m of the facet (the capsules' width makes a thin support stable).
support_tolerance_m: 0.001
support_margin_m: 0.035
support_candidates: 7            # supports searched among the lowest links first (all links if none fits)
support_recheck_tilt_deg: 8.0    # search again in the new frame after a larger tilt
support_passes: 2                # at most this many such repeated searches
# No-slip point of a contact link (motion.py): "origin" = the link origin, as eq. (9) is written;
# "roll" = a capsule turning about its own long axis rolls on its circular cross-section (arc rolling;
# NOTES: a link-centre model predicts almost nothing for rolling); "capsule" = the material point at
# the capsule's lowest point (the link pivots about its lower end cap and rolls on it).
# "box" = a flat-bottomed box link (the MuJoCo default links) pivots about an edge or corner and does
# not roll: its no-slip points are the box corners of each contact link within box_corner_tolerance_m
# of its lowest corner (a face lying flat: its four bottom corners).
# Measured (`cobra validate-rom`, sidewind-left 10 s; median relative CoM error over 0.1 s / whole-run
# open-loop relative error; commanded joints, as validate-rom reports; the servo of configs/mujoco.yaml):
#                         box links      capsule links   roll gait, box links
#   origin               0.270 / 0.133   0.295 / 0.074   0.896 / 0.990
#   roll                 0.305 / 0.141   0.282 / 0.068   0.464 / 0.115
#   capsule              0.315 / 0.261   0.307 / 0.069   0.437 / 0.060
#   box                  0.350 / 0.234   0.308 / 0.112   0.578 / 0.230
# (with the former servo kp 30 / kv 0.3, box links: origin 0.312 / 0.251, roll 0.340 / 0.255, capsule
# 0.379 / 0.385, box 0.360 / 0.358; roll gait open loop roll 0.48, origin 0.98, box 1.03.)
# No option meets 0.15 over 0.1 s (issue 4; the open-loop 0.20 all but box and capsule on box links).
# roll stays the default: it is the best or within 0.04 of it on both gaits and both link shapes, while
# origin predicts almost nothing of the roll gait and capsule misses sidewinding's open loop on box links.
contact_point: roll
box_corner_tolerance_m: 0.005    # "box": corners this close to a link's lowest corner are no-slip points
# Ground-plane rule points (motion.py): "origin" = the body rests on its link origins (the lowest at
# the link radius, as if the links were round); "box" = on each box link's lowest corner (the lower
# convex hull of each link's lowest corner, lowest corner on the ground; the lowest corners change
# with the tilt, so the support search is repeated up to 4 times; on 1 % of random shapes, rolled
# 40-100 deg onto a side, the support ends a few mm off). "box" reproduces the simulated box-link body
# better (link heights against MuJoCo's, mean removed: median RMS 1.3 vs 7.5 mm; head tilt error
# median 1.0 vs 4.2 deg) and the short horizons with the simulated joints (0.240-0.264 vs
# 0.250-0.278), but not the headline numbers (box links, commanded joints, former servo kp 30: roll
# 0.415 / 0.475, origin 0.454 / 0.606, box 0.364 / 0.876; with the servo of configs/mujoco.yaml: roll
# 0.389 / 0.351, box 0.377 / 0.743, against 0.305 / 0.141 with "origin"), so it is an option, not the
# default.
ground_points: origin
# Contact estimate used by the ROM validation (`cobra validate-rom`, cobra_cli/sim/validation.py):
# "origin" = eq. (7) as the paper writes it, on the link origins with epsilon_m; "low_point" = the same
# threshold rule on each link's lowest surface point (box corner or capsule end, from the link
# orientations and the simulated link geometry), with low_point_epsilon_m. Not the paper's form: a
# tilted link touches the ground with an edge while its origin can be 20 mm above the lowest origin.
# Measured against MuJoCo's contacts (sidewind-left 10 s, box / capsule links): origin, epsilon
# 15 mm: 0.762 / 0.817 (best epsilon on origins, 1 mm: 0.884); low_point, 0.1 mm: 0.939 / 0.946
# (with the servo of configs/mujoco.yaml: origins 15 mm 0.790 / 0.836, low_point 0.948 / 0.947; the
# figures below are the former servo's)
# (0.05 mm 0.943, 0.2 mm 0.921, 0.3 mm 0.900, 0.5 mm 0.869, 1 mm 0.815, 15 mm 0.655 on box links).
# epsilon: in the simulation the geometry is exact, so it only has to absorb the stiff contact's
# penetration: the links MuJoCo counts in contact have their lowest points between -0.076 and
# +0.073 mm (5-95 %), while 10 % of the links out of contact hover below 0.19 mm (touch-down and
# lift-off). The motion model, the kinematic engine and the NMPC keep eq. (7) on origins (epsilon_m):
# tried in the motion model's own levelled shapes (ground_points box, this rule at 0.1 mm on the
# lowest corners), only 1.75 contact links remained and the median relative error was 0.83.
contact_estimate: low_point
low_point_epsilon_m: 1.0e-4
