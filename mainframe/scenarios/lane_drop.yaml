# A lane drop: 3 CAVs in each of two lanes, the left lane ending into the right one, released
# to reach the taper together. Coordinated, the change of lane is a merge into the right lane
# (rear-end safety before and after the merge point, ALGORITHM.md §8); variant `baseline`: a
# yield line on the ending lane, no coordinated lane change.
name: lane_drop
description: 6 CAVs, the left lane ends into the right one
map: lane_drop
controller: optimal
duration_s: 50
runs: 1
stage_m: 1.0
limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}
safety: {gamma: 0.07, rho: 1.0}
idm: {v0: 0.3}
vehicles:
  - {id: "1", path: R, release_s: 0.0, entry_speed: 0.3}
  - {id: "2", path: R, release_s: 3.0, entry_speed: 0.3}
  - {id: "3", path: R, release_s: 6.0, entry_speed: 0.3}
  - {id: "4", path: L, release_s: 0.5, entry_speed: 0.3}
  - {id: "5", path: L, release_s: 3.5, entry_speed: 0.3}
  - {id: "6", path: L, release_s: 6.5, entry_speed: 0.3}
variants:
  baseline: {controller: baseline, idm: {v0: 0.5}}
