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
contact_point: roll
