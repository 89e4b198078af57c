# Speed-reduction zone: a straight road eastbound on y = 0 whose limit drops from the
# scenario's 0.5 m/s to 0.25 m/s for 2 m (a school zone at 1:25), then rises again.
# The control zone starts 3 m before the sign and ends 0.3 m past it: a CAV's plan (whose
# speed is monotone, its lowest at the exit) is at the limit by the sign and below it to the
# zone's exit; from there IDM drives the stretch at the limit, never above it.
# Units: metres; headings in degrees.
name: speed_reduction
description: a 2 m stretch limited to 0.25 m/s on a straight road

segments:
  approach: {start: [-9.5, 0.0, 0], length: 9.5}
  reduced:  {after: approach, length: 2.0, speed_limit: 0.25}
  away:     {after: reduced, length: 3.0}

paths:
  main: {segments: [approach, reduced, away]}

zones:
  school:
    kind: speed_reduction
    paths:
      main: {entry: 6.5, exit: 9.8}
