# Four-way signal-free intersection, right-hand traffic: lanes 0.15 m either side of each
# road's centre line, a 1.2 m square box (its edges at ±0.6 m), 6.5 m approaches and 3 m
# exits (room to stage and to park several cars). From each approach a car goes straight, turns left (radius 0.75 m) or right
# (radius 0.45 m). Paths are named from-to: SN = from the south, straight to the north.
# A stop sign on every approach for the four-way-stop baseline (stop line at the start of
# each path's merging zone). Opposing left turns pass 0.2 m apart and do not cross.
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: intersection
description: four-way signal-free intersection with straight, left and right movements

segments:
  # approaches, ending at the box edge
  in_S:  {start: [0.15, -7.1, 90], length: 6.5}
  in_N:  {start: [-0.15, 7.1, -90], length: 6.5}
  in_E:  {start: [7.1, 0.15, 180], length: 6.5}
  in_W:  {start: [-7.1, -0.15, 0], length: 6.5}
  # exits, starting at the box edge
  out_N: {start: [0.15, 0.6, 90], length: 3.0}
  out_S: {start: [-0.15, -0.6, -90], length: 3.0}
  out_E: {start: [0.6, -0.15, 0], length: 3.0}
  out_W: {start: [-0.6, 0.15, 180], length: 3.0}
  # movements through the box
  S_straight: {after: in_S, length: 1.2}
  S_left:     {after: in_S, radius: 0.75, angle: 90}
  S_right:    {after: in_S, radius: 0.45, angle: -90}
  N_straight: {after: in_N, length: 1.2}
  N_left:     {after: in_N, radius: 0.75, angle: 90}
  N_right:    {after: in_N, radius: 0.45, angle: -90}
  E_straight: {after: in_E, length: 1.2}
  E_left:     {after: in_E, radius: 0.75, angle: 90}
  E_right:    {after: in_E, radius: 0.45, angle: -90}
  W_straight: {after: in_W, length: 1.2}
  W_left:     {after: in_W, radius: 0.75, angle: 90}
  W_right:    {after: in_W, radius: 0.45, angle: -90}

paths:
  SN: {segments: [in_S, S_straight, out_N]}
  SW: {segments: [in_S, S_left, out_W]}
  SE: {segments: [in_S, S_right, out_E]}
  NS: {segments: [in_N, N_straight, out_S]}
  NE: {segments: [in_N, N_left, out_E]}
  NW: {segments: [in_N, N_right, out_W]}
  EW: {segments: [in_E, E_straight, out_W]}
  ES: {segments: [in_E, E_left, out_S]}
  EN: {segments: [in_E, E_right, out_N]}
  WE: {segments: [in_W, W_straight, out_E]}
  WN: {segments: [in_W, W_left, out_N]}
  WS: {segments: [in_W, W_right, out_S]}

zones:
  intersection:
    kind: intersection
    paths:
      SN: &approach {entry_before_conflict: 3.0, exit_after_conflict: 0.5, sign: stop}
      SW: *approach
      SE: *approach
      NS: *approach
      NE: *approach
      NW: *approach
      EW: *approach
      ES: *approach
      EN: *approach
      WE: *approach
      WN: *approach
      WS: *approach
