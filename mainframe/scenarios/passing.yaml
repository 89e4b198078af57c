# Passing on a two-lane stretch: car 1, a slow CAV (its own top speed 0.2 m/s), keeps the
# right lane; car 2 follows it at that speed to the zone, then overtakes through the left lane
# and returns ahead of it — when the coordinator finds a plan that keeps rear-end safety
# behind car 1 until car 1 is clear of the left lane, and at the merge ahead of it (else it
# merges back behind). Variant `baseline`: no coordinated lane change; car 2 stays behind.
name: passing
description: a CAV overtakes a slow CAV and returns
map: passing
controller: optimal
duration_s: 60
runs: 1
stage_m: 1.0
limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}
safety: {gamma: 0.07, rho: 1.0}
idm: {v0: 0.5}
vehicles:
  - {id: "1", path: S, release_s: 0.0, entry_speed: 0.2, vmax: 0.2}
  - {id: "2", path: P, release_s: 3.5, entry_speed: 0.2}
variants:
  baseline:
    controller: baseline
    vehicles:
      - {id: "1", path: S, release_s: 0.0, entry_speed: 0.2, vmax: 0.2}
      - {id: "2", path: S, release_s: 3.5, entry_speed: 0.2}
