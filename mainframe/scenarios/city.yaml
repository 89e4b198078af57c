# The city (written by tools/city.py): 50 CAVs on the routes of the `city` map, each starting
# outside its zones and lapping its loop (a block 6 times, the ring road 3, the beltway 2),
# then on, still coordinated, until every car is done. Every zone pass is planned by that
# zone's coordinator. Variants: `small` (10 cars, one per route: hil on this machine),
# `baseline` (the map's signs: four-way stops, yield lines; braking at the school's sign;
# no coordinated lane change).
name: city
description: 50 CAVs lapping the city's routes through 12 control zones
map: city
controller: optimal
duration_s: 240
runs: 1
stage_m: 1.0
limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}
safety: {gamma: 0.07, rho: 1.0}
idm: {v0: 0.4}
mocap: {rate_hz: 100, noise_mm: 0.5, noise_deg: 0.1, latency_ms: 2.0}
variants:
  baseline: {controller: baseline}
  small:
    vehicles:
      - {id: "1", path: o, start_s: 12.848, release_s: 4.00, entry_speed: 0.3, passes: 3, lap_on: true}
      - {id: "2", path: b00, start_s: 5.706, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "3", path: b01, start_s: 4.450, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "4", path: b02, start_s: 6.503, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "5", path: b10, start_s: 3.375, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "6", path: b11, start_s: 4.308, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "7", path: b12, start_s: 2.961, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
      - {id: "8", path: belt, start_s: 15.865, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
      - {id: "9", path: belt_passing, start_s: 22.963, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
      - {id: "10", path: belt_inner, start_s: 3.038, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
vehicles:
  - {id: "1", path: o, start_s: 5.441, release_s: 4.00, entry_speed: 0.3, passes: 3, lap_on: true}
  - {id: "2", path: o, start_s: 9.518, release_s: 5.70, entry_speed: 0.3, passes: 3, lap_on: true}
  - {id: "3", path: o, start_s: 13.208, release_s: 7.40, entry_speed: 0.3, passes: 3, lap_on: true}
  - {id: "4", path: o, start_s: 1.750, release_s: 9.10, entry_speed: 0.3, passes: 3, lap_on: true}
  - {id: "5", path: b00, start_s: 3.026, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "6", path: b00, start_s: 5.466, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "7", path: b00, start_s: 6.186, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "8", path: b01, start_s: 4.410, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "9", path: b01, start_s: 2.826, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "10", path: b01, start_s: 1.243, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "11", path: b02, start_s: 3.043, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "12", path: b02, start_s: 6.383, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "13", path: b02, start_s: 0.510, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "14", path: b10, start_s: 2.895, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "15", path: b10, start_s: 3.615, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "16", path: b10, start_s: 6.069, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "17", path: b11, start_s: 1.305, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "18", path: b11, start_s: 4.308, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "19", path: b11, start_s: 5.931, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "20", path: b12, start_s: 2.361, release_s: 4.00, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "21", path: b12, start_s: 3.081, release_s: 5.70, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "22", path: b12, start_s: 6.394, release_s: 7.40, entry_speed: 0.3, passes: 6, lap_on: true}
  - {id: "23", path: belt, start_s: 13.625, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "24", path: belt, start_s: 14.865, release_s: 5.70, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "25", path: belt, start_s: 16.105, release_s: 7.40, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "26", path: belt, start_s: 19.387, release_s: 9.10, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "27", path: belt, start_s: 20.627, release_s: 10.80, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "28", path: belt, start_s: 23.207, release_s: 12.50, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "29", path: belt, start_s: 0.678, release_s: 14.20, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "30", path: belt, start_s: 1.918, release_s: 15.90, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "31", path: belt, start_s: 3.158, release_s: 17.60, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "32", path: belt, start_s: 4.398, release_s: 19.30, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "33", path: belt_passing, start_s: 14.101, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "34", path: belt_passing, start_s: 15.501, release_s: 5.70, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "35", path: belt_passing, start_s: 16.861, release_s: 7.40, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "36", path: belt_passing, start_s: 20.263, release_s: 9.10, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "37", path: belt_passing, start_s: 22.883, release_s: 10.80, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "38", path: belt_passing, start_s: 0.358, release_s: 12.50, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "39", path: belt_passing, start_s: 2.238, release_s: 14.20, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "40", path: belt_passing, start_s: 3.478, release_s: 15.90, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "41", path: belt_passing, start_s: 4.758, release_s: 17.60, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "42", path: belt_inner, start_s: 14.425, release_s: 4.00, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "43", path: belt_inner, start_s: 15.785, release_s: 5.70, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "44", path: belt_inner, start_s: 16.465, release_s: 7.40, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "45", path: belt_inner, start_s: 22.403, release_s: 9.10, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "46", path: belt_inner, start_s: 23.683, release_s: 10.80, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "47", path: belt_inner, start_s: 1.198, release_s: 12.50, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "48", path: belt_inner, start_s: 2.558, release_s: 14.20, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "49", path: belt_inner, start_s: 3.838, release_s: 15.90, entry_speed: 0.3, passes: 2, lap_on: true}
  - {id: "50", path: belt_inner, start_s: 5.158, release_s: 17.60, entry_speed: 0.3, passes: 2, lap_on: true}
