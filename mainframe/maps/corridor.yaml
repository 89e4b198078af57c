# Transportation corridor (the paper's 15-CAV experiment): the ego path E runs west through
# a roundabout, a four-way intersection and a merging roadway, with 3 m of control zone
# before the first conflict point of each. Side paths feed each zone and merge onto or cross
# the ego path: RN (from the north into the roundabout, out to the south), IS and IN (north-
# and southbound across the intersection), M (an on-ramp joining from the north).
# Baseline: yield signs on RN and M, a four-way stop on E, IS and IN at the intersection.
# Roundabout: centre (0, 0), one lane at radius 0.6 m, counter-clockwise, entry and exit
# curves 0.3 m. Intersection centre (-4.5, 0). Merge point (-9, 0.15).
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: corridor
description: roundabout, intersection and merge in series along the ego path

segments:
  # roundabout ring, split where the side path joins and leaves it
  ring_a:      {start: [0.5196152, 0.3, 120], radius: 0.6, angle: 90}   # 30° to 120°
  ring_b:      {after: ring_a, radius: 0.6, angle: 30}                   # 120° to 150°
  ring_c:      {after: ring_b, radius: 0.6, angle: 90}                   # 150° to 240°
  # ego path
  e_entry:     {before: ring_a, radius: 0.3, angle: -60}
  e_approach:  {before: e_entry, length: 7.0}
  e_exit:      {after: ring_b, radius: 0.3, angle: -60}
  e_link1:     {after: e_exit, length: 3.420577}                        # to the box, x -4.2
  e_cross:     {after: e_link1, length: 0.6}                            # the box, to x -4.8
  e_link2:     {after: e_cross, length: 4.2}
  e_merge_out: {after: e_link2, length: 4.0}                            # shared with M
  # roundabout side path: in from the north, out to the south
  rn_entry:    {before: ring_b, radius: 0.3, angle: -60}
  rn_approach: {before: rn_entry, length: 7.0}
  rn_exit:     {after: ring_c, radius: 0.3, angle: -60}
  rn_leave:    {after: rn_exit, length: 3.5}
  # intersection side paths: approach segments end at the box (the four-way stop queue
  # takes a car when it enters the segment that leads to its stop line)
  is_in:       {start: [-4.35, -6.5, 90], length: 6.5}
  is_out:      {after: is_in, length: 3.5}
  in_in:       {start: [-4.65, 6.8, -90], length: 6.5}
  in_out:      {after: in_in, length: 3.5}
  # on-ramp
  m_merge:     {before: e_merge_out, radius: 1.0, angle: -60}
  m_in:        {before: m_merge, length: 5.0}

paths:
  E:  {segments: [e_approach, e_entry, ring_a, ring_b, e_exit, e_link1, e_cross, e_link2,
                  e_merge_out]}
  RN: {segments: [rn_approach, rn_entry, ring_b, ring_c, rn_exit, rn_leave]}
  IS: {segments: [is_in, is_out]}
  IN: {segments: [in_in, in_out]}
  M:  {segments: [m_in, m_merge, e_merge_out]}

zones:
  roundabout:
    kind: roundabout
    paths:
      E:  {entry_before_conflict: 3.0, exit_after_conflict: 0.5, priority: true}
      RN: {entry_before_conflict: 3.0, exit_after_conflict: 0.5, sign: yield}
  intersection:
    kind: intersection
    paths:
      E:  &stop {entry_before_conflict: 3.0, exit_after_conflict: 0.5, sign: stop}
      IS: *stop
      IN: *stop
  merge:
    kind: merge
    paths:
      E:  {entry_before_conflict: 3.0, exit_after_conflict: 1.0, priority: true}
      M:  {entry_before_conflict: 3.0, exit_after_conflict: 1.0, sign: yield}
