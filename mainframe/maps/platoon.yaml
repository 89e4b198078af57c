# A long straight road for a platoon: a short control zone near the start spaces the cars
# as they enter, 15 m of open road on which they cruise in a platoon, and a second zone at
# the far end, where their run ends.
# Units: metres; headings in degrees.
name: platoon
description: a straight road, zones at its ends, open road between

segments:
  road: {start: [-11.0, 0.0, 0], length: 24.0}

paths:
  main: {segments: [road]}

zones:
  gate:
    kind: other
    paths:
      main: {entry: 4.0, length: 2.0}
  end:
    kind: other
    paths:
      main: {entry: 21.0, length: 1.5}
