# A speed-reduction zone (ALGORITHM.md §8): 6 CAVs 2 s apart at the city's 0.5 m/s meet a
# 2 m stretch limited to 0.25 m/s. Coordinated, each plans the energy-optimal pass that is at
# the limit when its front reaches the sign and never above it on the stretch. Variant
# `baseline`: drivers hold 0.5 m/s and brake when they pass the sign.
name: speed_reduction
description: 6 CAVs through a reduced-speed stretch
map: speed_reduction
controller: optimal
duration_s: 40
runs: 1
stage_m: 1.0
limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}
safety: {gamma: 0.07, rho: 1.0}
idm: {v0: 0.5}
vehicles:
  - {id: "1", path: main, release_s: 0.0, entry_speed: 0.5}
  - {id: "2", path: main, release_s: 2.0, entry_speed: 0.5}
  - {id: "3", path: main, release_s: 4.0, entry_speed: 0.5}
  - {id: "4", path: main, release_s: 6.0, entry_speed: 0.5}
  - {id: "5", path: main, release_s: 8.0, entry_speed: 0.5}
  - {id: "6", path: main, release_s: 10.0, entry_speed: 0.5}
variants:
  baseline: {controller: baseline}
