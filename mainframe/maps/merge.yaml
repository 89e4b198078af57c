# Merging roadway: a main road eastbound on y = 0 and an on-ramp joining it from the right
# (south) with a 1 m right-hand curve; a yield line on the ramp for the baseline.
# Each path has 3 m of control zone before the merge and 1 m after it.
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: merge
description: merging roadway, minor road yields

segments:
  main_in:    {start: [-7.0, 0.0, 0], length: 7.0}
  main_out:   {after: main_in, length: 4.0}            # shared after the merge
  ramp_merge: {before: main_out, radius: 1.0, angle: -30}
  ramp_in:    {before: ramp_merge, length: 6.0}

paths:
  main: {segments: [main_in, main_out]}
  ramp: {segments: [ramp_in, ramp_merge, main_out]}

zones:
  merge:
    kind: merge
    paths:
      main: {entry_before_conflict: 3.0, exit_after_conflict: 1.0, priority: true}
      ramp: {entry_before_conflict: 3.0, exit_after_conflict: 1.0, sign: yield}
