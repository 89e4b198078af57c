# Two-lane roundabout of ALGORITHM.md §7 (centre (0, 0), counter-clockwise; lanes at radius
# 0.5 m inside and 0.8 m outside), with a loop-back road on every path so that each CAV
# circulates back to its zone entry, as in the paper. Loop-backs turn no tighter than 0.3 m.
#   P1 (S = 5.3 m): west approach on y = -0.5, inner ring half, west exit on y = 0.5,
#                   back round a 0.5 m U-turn in the west.
#   P2 (S = 5.8 m): east approach on y = 0.8, outer ring half, out east on y = -0.8,
#                   back round a 0.8 m U-turn in the east.
#   P3 (S = 3.8 m): straight on y = -0.8 after a sharp right turn (0.3 m), joins P2's lane
#                   at (0, -0.8), leaves it with a right U-turn and runs back on y = -1.4.
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: roundabout
description: two-lane roundabout of the paper's tutorial (3 paths, 3 conflict nodes)

segments:
  # P1
  p1_in:     {start: [-2.8292, -0.5, 0], length: 2.8292}
  p1_ring:   {after: p1_in, radius: 0.5, angle: 180}
  p1_out:    {after: p1_ring, length: 0.9}
  p1_back:   {after: p1_out, length: 2.4292}
  p1_turn:   {after: p1_back, radius: 0.5, angle: 180}
  p1_feed:   {after: p1_turn, length: 0.5}
  # P2
  p2_in:     {start: [2.8867, 0.8, 180], length: 2.8867}
  p2_ring:   {after: p2_in, radius: 0.8, angle: 180}
  p2_out:    {after: p2_ring, length: 0.4}
  east_exit: {after: p2_out, length: 0.6}          # P2 and P3 share it, then split
  p2_back:   {after: east_exit, length: 2.2867}
  p2_turn:   {after: p2_back, radius: 0.8, angle: 180}
  p2_feed:   {after: p2_turn, length: 0.4}
  # P3: one straight line through the merge; it overlaps p2_out, found from the geometry
  p3_in:     {start: [-3.4, -0.8, 0], length: 3.8}
  p3_turn:   {after: east_exit, radius: 0.3, angle: -180}
  p3_back:   {after: p3_turn, length: 4.4}
  p3_return: {after: p3_back, radius: 0.3, angle: -180}

paths:
  P1: {segments: [p1_in, p1_ring, p1_out, p1_back, p1_turn, p1_feed], closed: true}
  P2: {segments: [p2_in, p2_ring, p2_out, east_exit, p2_back, p2_turn, p2_feed], closed: true}
  P3: {segments: [p3_in, east_exit, p3_turn, p3_back, p3_return], closed: true}

zones:
  roundabout:
    kind: roundabout
    paths:
      # circulating traffic (P2) has right of way; the baseline puts yield signs on P1, P3
      P1: {entry: 0.0, length: 5.3, sign: yield}
      P2: {entry: 0.0, length: 5.8, priority: true}
      P3: {entry: 0.0, length: 3.8, sign: yield}
