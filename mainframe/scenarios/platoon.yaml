# Cruising in a platoon: 6 CAVs leave a zone 1.5 s apart and cruise at 0.4 m/s, each
# following the car ahead with a cooperative law (CACC, vehicle_agent/cacc.py) on the gap it
# measures and the car ahead's V2V state, at a 0.6 s time headway. At 16 s the leader slows
# to 0.2 m/s for 3 s: the dip must shrink along the platoon (string stability). Variant
# `acc` (also `baseline`): the same law without the V2V feed-forward (the leader's state
# never arrives).
name: platoon
description: 6 CAVs in a platoon, a speed dip at the leader
map: platoon
controller: optimal
duration_s: 70
runs: 1
stage_m: 0.5
limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}
safety: {gamma: 0.07, rho: 1.0}
idm: {v0: 0.4}
vehicles:
  - {id: "1", path: main, release_s: 0.0, entry_speed: 0.4,
     disturbance: {at_s: 16.0, for_s: 3.0, speed: 0.2}}
  - {id: "2", path: main, release_s: 1.5, entry_speed: 0.4, follow: {leader: "1"}}
  - {id: "3", path: main, release_s: 3.0, entry_speed: 0.4, follow: {leader: "2"}}
  - {id: "4", path: main, release_s: 4.5, entry_speed: 0.4, follow: {leader: "3"}}
  - {id: "5", path: main, release_s: 6.0, entry_speed: 0.4, follow: {leader: "4"}}
  - {id: "6", path: main, release_s: 7.5, entry_speed: 0.4, follow: {leader: "5"}}
variants:
  # the leader's state never arrives: every follower drives the law without feed-forward
  acc: &acc
    faults:
      - {key: "minicity/vehicle/*/v2v", name: v2v-lost, loss: 1.0}
  baseline: *acc
