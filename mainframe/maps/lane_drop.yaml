# Lane drop: a two-lane road eastbound whose left lane ends into the right one. The lanes are
# 0.18 m apart (centre to centre; the cars are 0.07 m wide); the left lane's taper is a
# lane-change connector of two arcs, 1.2 m long, that ends on the right lane at x = 0 — the
# merge point, computed from the geometry like any other. Each path has 3 m of control zone
# before the merge and 1 m after it; the baseline puts a yield line on the ending lane.
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: lane_drop
description: the left lane ends into the right one

segments:
  right_in: {start: [-8.0, 0.0, 0], length: 8.0}
  out:      {after: right_in, length: 4.0}                          # one lane on
  # the connector: tan(θ/2) = 0.18 / 1.2, R = 1.2 / (2 sin θ)
  taper_b:  {before: out, radius: 2.045, angle: 17.061531}
  taper_a:  {before: taper_b, radius: 2.045, angle: -17.061531}
  left_in:  {before: taper_a, length: 6.8}                          # from x = -8, y = 0.18

paths:
  R: {segments: [right_in, out]}
  L: {segments: [left_in, taper_a, taper_b, out]}

zones:
  drop:
    kind: lane_drop
    paths:
      R: {entry_before_conflict: 3.0, exit_after_conflict: 1.0, priority: true}
      L: {entry_before_conflict: 3.0, exit_after_conflict: 1.0, sign: yield}
