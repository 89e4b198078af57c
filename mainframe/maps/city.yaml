# The city (written by tools/city.py; edit that and run it again): the lab's 6.1 m floor, on
# 6.4 x 6.0 m between lane centres. Six blocks on a grid (streets at x = -2.4, -0.8, 0.8,
# 2.4 and y = -1.6, 0, 1.6; inner streets two-way, lanes 0.18 m apart), each with a route
# round it (b<row><col>, counter-clockwise, right-hand traffic); the one-way ring road `o`
# round them all; a two-lane roundabout where the middle street meets the ring road at each
# end (the ring road on the outer lane, the blocks' 270-degree turns on the inner); and a
# beltway outside with a passing lane on its south side, a school zone (0.3 m/s) on its
# east side and an inner lane on its north side that starts (a lane change) and ends into
# the outer one (a lane drop): routes belt, belt_passing, belt_inner.
# 12 control zones, each placed by `at` / `within` on the meetings near one point: the two
# four-way intersections of the middle street (x_west, x_east, 1.6 m apart), four three-way
# junctions on the ring road (t_*), the roundabouts (rb_west, rb_east), passing, lane_change,
# lane_drop, school. Signs and priorities are the baseline's (stop at the four-ways, yield
# into the ring road and the roundabouts, the drop's lane yields).
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: city
description: six blocks, a ring road with two roundabouts, a beltway; 12 control zones

segments:
  o_01: {start: [0.0, 1.6, 180.0], length: 1.7999999999999998}
  o_02: {after: o_01, radius: 0.6, angle: 90.0}
  o_03: {after: o_02, length: 0.32450018504813827}
  o_04: {after: o_03, radius: 0.3, angle: -60.0}
  o_05: {after: o_04, radius: 0.48, angle: 119.99999999999997}
  o_06: {after: o_05, radius: 0.3, angle: -60.0}
  o_07: {after: o_06, length: 0.32450018504813805}
  o_08: {after: o_07, radius: 0.6, angle: 90.0}
  o_09: {after: o_08, length: 3.6}
  o_10: {after: o_09, radius: 0.6, angle: 90.0}
  o_11: {after: o_10, length: 0.3245001850481378}
  o_12: {after: o_11, radius: 0.3, angle: -60.0}
  o_13: {after: o_12, radius: 0.48, angle: 119.99999999999999}
  o_14: {after: o_13, radius: 0.3, angle: -60.0}
  o_15: {after: o_14, length: 0.32450018504813793}
  o_16: {after: o_15, radius: 0.6, angle: 90.0}
  o_17: {after: o_16, length: 1.8000000000000003}
  b00_01: {start: [-1.6, -1.6, 0.0], length: 0.5900000000000001}
  b00_02: {after: b00_01, radius: 0.3, angle: 90.0}
  b00_03: {after: b00_02, length: 0.84}
  b00_04: {after: b00_03, radius: 0.55, angle: 90.0}
  b00_05: {after: b00_04, length: 0.5940394753928802}
  b00_06: {after: b00_05, radius: 0.3, angle: -49.45839812649547}
  b00_07: {after: b00_06, radius: 0.3, angle: 188.9167962529909}
  b00_08: {after: b00_07, radius: 0.3, angle: -49.45839812649547}
  b00_09: {after: b00_08, length: 0.5440394753928804}
  b00_10: {after: b00_09, radius: 0.6, angle: 90.0}
  b00_11: {after: b00_10, length: 0.20000000000000062}
  b01_01: {start: [0.0, -1.6, 0.0], length: 0.5900000000000001}
  b01_02: {after: b01_01, radius: 0.3, angle: 90.0}
  b01_03: {after: b01_02, length: 0.84}
  b01_04: {after: b01_03, radius: 0.55, angle: 90.0}
  b01_05: {after: b01_04, length: 0.6800000000000002}
  b01_06: {after: b01_05, radius: 0.55, angle: 90.0}
  b01_07: {after: b01_06, length: 0.8400000000000001}
  b01_08: {after: b01_07, radius: 0.3, angle: 90.0}
  b01_09: {after: b01_08, length: 0.5900000000000003}
  b02_01: {start: [1.6, -1.6, 0.0], length: 0.19999999999999973}
  b02_02: {after: b02_01, radius: 0.6, angle: 90.0}
  b02_03: {after: b02_02, length: 0.5440394753928801}
  b02_04: {after: b02_03, radius: 0.3, angle: -49.45839812649547}
  b02_05: {after: b02_04, radius: 0.3, angle: 188.91679625299093}
  b02_06: {after: b02_05, radius: 0.3, angle: -49.45839812649547}
  b02_07: {after: b02_06, length: 0.5940394753928802}
  b02_08: {after: b02_07, radius: 0.55, angle: 90.0}
  b02_09: {after: b02_08, length: 0.8400000000000002}
  b02_10: {after: b02_09, radius: 0.3, angle: 90.0}
  b02_11: {after: b02_10, length: 0.5900000000000001}
  b10_01: {start: [-1.6, -0.09, 0.0], length: 0.33999999999999986}
  b10_02: {after: b10_01, radius: 0.55, angle: 90.0}
  b10_03: {after: b10_02, length: 0.84}
  b10_04: {after: b10_03, radius: 0.3, angle: 90.0}
  b10_05: {after: b10_04, length: 0.7899999999999996}
  b10_06: {after: b10_05, radius: 0.6, angle: 90.0}
  b10_07: {after: b10_06, length: 0.5440394753928801}
  b10_08: {after: b10_07, radius: 0.3, angle: -49.45839812649547}
  b10_09: {after: b10_08, radius: 0.3, angle: 188.91679625299093}
  b10_10: {after: b10_09, radius: 0.3, angle: -49.458398126495474}
  b10_11: {after: b10_10, length: 0.25403947539287985}
  b11_01: {start: [0.0, -0.09, 0.0], length: 0.33999999999999997}
  b11_02: {after: b11_01, radius: 0.55, angle: 90.0}
  b11_03: {after: b11_02, length: 0.84}
  b11_04: {after: b11_03, radius: 0.3, angle: 90.0}
  b11_05: {after: b11_04, length: 1.1800000000000002}
  b11_06: {after: b11_05, radius: 0.3, angle: 90.0}
  b11_07: {after: b11_06, length: 0.8400000000000002}
  b11_08: {after: b11_07, radius: 0.55, angle: 90.0}
  b11_09: {after: b11_08, length: 0.3400000000000003}
  b12_01: {start: [1.6, -0.09, 0.0], length: 0.2540394753928801}
  b12_02: {after: b12_01, radius: 0.3, angle: -49.45839812649547}
  b12_03: {after: b12_02, radius: 0.3, angle: 188.91679625299096}
  b12_04: {after: b12_03, radius: 0.3, angle: -49.45839812649547}
  b12_05: {after: b12_04, length: 0.54403947539288}
  b12_06: {after: b12_05, radius: 0.6, angle: 90.0}
  b12_07: {after: b12_06, length: 0.7899999999999998}
  b12_08: {after: b12_07, radius: 0.3, angle: 90.0}
  b12_09: {after: b12_08, length: 0.84}
  b12_10: {after: b12_09, radius: 0.55, angle: 90.0}
  b12_11: {after: b12_10, length: 0.3400000000000003}
  belt_01: {start: [-3.2, 2.2, 270.0], length: 4.6}
  belt_02: {after: belt_01, radius: 0.6, angle: 90.0}
  belt_03: {after: belt_02, length: 5.200000000000001}
  belt_04: {after: belt_03, radius: 0.6, angle: 90.0}
  belt_05: {after: belt_04, length: 1.3999999999999995}
  belt_06: {after: belt_05, length: 1.5, speed_limit: 0.3}
  belt_07: {after: belt_06, length: 1.9}
  belt_08: {after: belt_07, radius: 0.6, angle: 90.0}
  belt_09: {after: belt_08, length: 5.2}
  belt_10: {after: belt_09, radius: 0.6, angle: 90.0}
  belt_11: {after: belt_10, length: 0.20000000000000018}
  belt_passing_01: {start: [-3.2, 2.2, 270.0], length: 4.6}
  belt_passing_02: {after: belt_passing_01, radius: 0.6, angle: 90.0}
  belt_passing_03: {after: belt_passing_02, length: 0.8000000000000009}
  belt_passing_04: {after: belt_passing_03, radius: 2.045, angle: 17.061531219896267}
  belt_passing_05: {after: belt_passing_04, radius: 2.045, angle: -17.061531219896267}
  belt_passing_06: {after: belt_passing_05, length: 1.1999999999999997}
  belt_passing_07: {after: belt_passing_06, radius: 2.045, angle: -17.061531219896267}
  belt_passing_08: {after: belt_passing_07, radius: 2.045, angle: 17.061531219896267}
  belt_passing_09: {after: belt_passing_08, length: 0.8}
  belt_passing_10: {after: belt_passing_09, radius: 0.6, angle: 90.0}
  belt_passing_11: {after: belt_passing_10, length: 1.4}
  belt_passing_12: {after: belt_passing_11, length: 1.5, speed_limit: 0.3}
  belt_passing_13: {after: belt_passing_12, length: 1.9}
  belt_passing_14: {after: belt_passing_13, radius: 0.6, angle: 90.0}
  belt_passing_15: {after: belt_passing_14, length: 5.2}
  belt_passing_16: {after: belt_passing_15, radius: 0.6, angle: 90.0}
  belt_passing_17: {after: belt_passing_16, length: 0.20000000000000018}
  belt_inner_01: {start: [-3.2, 2.2, 270.0], length: 4.6}
  belt_inner_02: {after: belt_inner_01, radius: 0.6, angle: 90.0}
  belt_inner_03: {after: belt_inner_02, length: 5.200000000000001}
  belt_inner_04: {after: belt_inner_03, radius: 0.6, angle: 90.0}
  belt_inner_05: {after: belt_inner_04, length: 1.3999999999999995}
  belt_inner_06: {after: belt_inner_05, length: 1.5, speed_limit: 0.3}
  belt_inner_07: {after: belt_inner_06, length: 1.9}
  belt_inner_08: {after: belt_inner_07, radius: 0.6, angle: 90.0}
  belt_inner_09: {after: belt_inner_08, length: 0.6000000000000001}
  belt_inner_10: {after: belt_inner_09, radius: 2.045, angle: 17.061531219896267}
  belt_inner_11: {after: belt_inner_10, radius: 2.045, angle: -17.061531219896267}
  belt_inner_12: {after: belt_inner_11, length: 1.3999999999999995}
  belt_inner_13: {after: belt_inner_12, radius: 2.045, angle: -17.061531219896267}
  belt_inner_14: {after: belt_inner_13, radius: 2.045, angle: 17.061531219896267}
  belt_inner_15: {after: belt_inner_14, length: 0.8000000000000007}
  belt_inner_16: {after: belt_inner_15, radius: 0.6, angle: 90.0}
  belt_inner_17: {after: belt_inner_16, length: 0.19999999999999973}

paths:
  o: {closed: true, segments: [o_01, o_02, o_03, o_04, o_05, o_06, o_07, o_08, o_09, o_10, o_11, o_12, o_13, o_14, o_15, o_16, o_17]}
  b00: {closed: true, segments: [b00_01, b00_02, b00_03, b00_04, b00_05, b00_06, b00_07, b00_08, b00_09, b00_10, b00_11]}
  b01: {closed: true, segments: [b01_01, b01_02, b01_03, b01_04, b01_05, b01_06, b01_07, b01_08, b01_09]}
  b02: {closed: true, segments: [b02_01, b02_02, b02_03, b02_04, b02_05, b02_06, b02_07, b02_08, b02_09, b02_10, b02_11]}
  b10: {closed: true, segments: [b10_01, b10_02, b10_03, b10_04, b10_05, b10_06, b10_07, b10_08, b10_09, b10_10, b10_11]}
  b11: {closed: true, segments: [b11_01, b11_02, b11_03, b11_04, b11_05, b11_06, b11_07, b11_08, b11_09]}
  b12: {closed: true, segments: [b12_01, b12_02, b12_03, b12_04, b12_05, b12_06, b12_07, b12_08, b12_09, b12_10, b12_11]}
  belt: {closed: true, segments: [belt_01, belt_02, belt_03, belt_04, belt_05, belt_06, belt_07, belt_08, belt_09, belt_10, belt_11]}
  belt_passing: {closed: true, segments: [belt_passing_01, belt_passing_02, belt_passing_03, belt_passing_04, belt_passing_05, belt_passing_06, belt_passing_07, belt_passing_08, belt_passing_09, belt_passing_10, belt_passing_11, belt_passing_12, belt_passing_13, belt_passing_14, belt_passing_15, belt_passing_16, belt_passing_17]}
  belt_inner: {closed: true, segments: [belt_inner_01, belt_inner_02, belt_inner_03, belt_inner_04, belt_inner_05, belt_inner_06, belt_inner_07, belt_inner_08, belt_inner_09, belt_inner_10, belt_inner_11, belt_inner_12, belt_inner_13, belt_inner_14, belt_inner_15, belt_inner_16, belt_inner_17]}

zones:
  x_west:
    kind: intersection
    at: [-0.8, 0]
    within: 0.35
    paths:
      b00: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b01: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b10: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b11: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
  x_east:
    kind: intersection
    at: [0.8, 0]
    within: 0.35
    paths:
      b01: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b02: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b11: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
      b12: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: stop}
  t_sw:
    kind: junction
    at: [-0.8, -1.6]
    within: 0.5
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      b00: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b01: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  t_se:
    kind: junction
    at: [0.8, -1.6]
    within: 0.5
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      b01: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b02: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  t_nw:
    kind: junction
    at: [-0.8, 1.6]
    within: 0.5
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      b10: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b11: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  t_ne:
    kind: junction
    at: [0.8, 1.6]
    within: 0.5
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      b11: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b12: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  rb_west:
    kind: roundabout
    at: [-2.31, 0]
    within: 0.8
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b00: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b10: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  rb_east:
    kind: roundabout
    at: [2.31, 0]
    within: 0.8
    paths:
      o: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b02: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      b12: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
  passing:
    kind: passing
    at: [0, -3]
    within: 2.0
    paths:
      belt: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      belt_passing: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, sign: yield}
      belt_inner: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
  lane_change:
    kind: lane_change
    at: [2, 3]
    within: 0.3
    paths:
      belt: {entry_before_conflict: 0.6, exit_after_conflict: 1.0, priority: true}
      belt_passing: {entry_before_conflict: 0.6, exit_after_conflict: 1.0, priority: true}
      belt_inner: {entry_before_conflict: 0.6, exit_after_conflict: 1.0, priority: true}
  lane_drop:
    kind: lane_drop
    at: [-1.8, 3]
    within: 0.5
    paths:
      belt: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      belt_passing: {entry_before_conflict: 0.6, exit_after_conflict: 0.3, priority: true}
      belt_inner: {entry_before_conflict: 1.3, exit_after_conflict: 0.3, sign: yield}
  school:
    kind: speed_reduction
    paths:
      belt: {entry: 10.742477796, exit: 13.384956}
      belt_passing: {entry: 10.778317339, exit: 13.420795}
      belt_inner: {entry: 10.742477796, exit: 13.384956}
