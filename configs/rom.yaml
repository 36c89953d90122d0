# Reduced-order model (paper eqs. 2-7) and kinematic motion model (eq. 9), cobra_cli/robot/{rom,motion}.py.
# Measurements behind these values: docs/MEASUREMENTS.md ("Config history moved from configs/").
epsilon_m: 0.015                 # [paper] eq. (7): a link is in contact within epsilon of the box base
heading_hold_ratio: 0.5          # eq. (4) guard: above this eigenvalue ratio (min/max) the previous heading is kept; 1.0 = off
damping_translation: 1.0e-6      # no-slip least squares (eq. 9): added to sum(w) (weight units)
damping_rotation_m2: 1.0e-4      # ... added to sum(w |r|^2), m^2: one contact -> no spurious spin
support_tolerance_m: 0.001       # ground-plane rule: a support facet may have links this far below it
support_margin_m: 0.035          # ... and the CoM's projection this far outside it
support_candidates: 7            # supports searched among the lowest links first (all links if none fits)
support_recheck_tilt_deg: 8.0    # search again in the new frame after a larger tilt
support_passes: 2                # at most this many such repeated searches
contact_point: roll              # no-slip point of a contact link: origin | roll (arc rolling) | capsule | box
box_corner_tolerance_m: 0.005    # "box": corners this close to a link's lowest corner are no-slip points
ground_points: origin            # the body rests on: origin (link origins) | box (each box link's lowest corner)
contact_estimate: low_point      # validate-rom's contact estimate: origin (eq. 7 on origins) | low_point (lowest surface point)
low_point_epsilon_m: 1.0e-4      # low_point: contact threshold on the lowest surface point
