# A two-lane passing stretch: a road eastbound on y = 0 with a second lane 0.18 m to its left
# for 3.6 m. Path S keeps right; path P changes into the left lane at x = -3 (a connector of
# two arcs, 1.2 m long), passes, and changes back to end on the right lane at x = 3: a
# diverge and a merge with S, computed from the geometry. One control zone holds both, so the
# coordinator plans the whole overtaking: behind the car ahead until it is clear of the
# other lane after the diverge, then into the right lane again before or after it.
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: passing
description: a passing lane, a diverge and a merge in one zone

segments:
  shared_in: {start: [-9.0, 0.0, 0], length: 6.0}                     # to x = -3
  right_mid: {after: shared_in, length: 6.0}                          # to x = 3
  right_out: {after: right_mid, length: 4.0}
  # lane changes: tan(θ/2) = 0.18 / 1.2, R = 1.2 / (2 sin θ)
  out_a:     {after: shared_in, radius: 2.045, angle: 17.061531}
  out_b:     {after: out_a, radius: 2.045, angle: -17.061531}         # to (-1.8, 0.18)
  left_mid:  {after: out_b, length: 3.6}                              # to (1.8, 0.18)
  back_a:    {after: left_mid, radius: 2.045, angle: -17.061531}
  back_b:    {after: back_a, radius: 2.045, angle: 17.061531}         # to (3, 0)

paths:
  S: {segments: [shared_in, right_mid, right_out]}
  P: {segments: [shared_in, out_a, out_b, left_mid, back_a, back_b, right_out]}

zones:
  passing:
    kind: passing
    paths:
      S: {entry_before_conflict: 1.0, exit_after_conflict: 1.0}
      P: {entry_before_conflict: 1.0, exit_after_conflict: 1.0}
