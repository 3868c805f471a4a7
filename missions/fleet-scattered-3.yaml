# The scattered map (missions/coverage-scattered.yaml) flown by a fleet of 3 (issue #18):
# the same ten components over 60 m x 60 m, limits and 120 s; the vehicles plan with a
# distributed MPC, share their plans every 0.1 s and keep 2 m apart, with different
# footprint radii (a 1.5 m, b 2.25 m, c 1.875 m).
name: Coverage scattered — a fleet of 3
description: >
  Ten separated components of different weights and spreads over a wide area; the route
  across them matters more than how each one is swept.
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 20.0      # m above home
sensor:
  footprint_radius: 1.5   # m
start:
  position: [2.0, 2.0]    # m
  velocity: [0.0, 0.0]    # m/s
area:
  box: {min: [0.0, 0.0], max: [60.0, 60.0]}   # m
map:
  cell_size: 0.25     # m (r/6: a 240 x 240 metric grid)
  components:
    - weight: 0.95
      mean: [21.5, 13.2]
      sigma: [1.7, 1.6]   # m
      angle_deg: 178.0
    - weight: 1.28
      mean: [37.2, 9.5]
      sigma: [1.3, 0.9]   # m
      angle_deg: 126.0
    - weight: 1.38
      mean: [31.7, 23.6]
      sigma: [2.5, 1.8]   # m
      angle_deg: 18.0
    - weight: 0.62
      mean: [8.8, 30.4]
      sigma: [2.0, 1.8]   # m
      angle_deg: 38.0
    - weight: 1.43
      mean: [9.4, 10.4]
      sigma: [2.0, 2.0]   # m
      angle_deg: 19.0
    - weight: 1.26
      mean: [26.4, 45.7]
      sigma: [2.2, 2.1]   # m
      angle_deg: 80.0
    - weight: 0.84
      mean: [36.1, 51.5]
      sigma: [1.8, 1.4]   # m
      angle_deg: 116.0
    - weight: 0.57
      mean: [52.9, 8.2]
      sigma: [1.4, 1.0]   # m
      angle_deg: 178.0
    - weight: 1.16
      mean: [47.2, 19.9]
      sigma: [1.3, 1.1]   # m
      angle_deg: 165.0
    - weight: 1.08
      mean: [21.1, 34.1]
      sigma: [2.4, 1.9]   # m
      angle_deg: 98.0
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 120.0    # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
fleet:
  separation: 2.0
  coordination: gauss-seidel
  comms: {period: 0.1, loss: 0.0, seed: 0}
  vehicles:
    - {name: a, start: {position: [3, 3]}}
    - {name: b, start: {position: [57, 3]}, footprint_radius: 2.25}
    - {name: c, start: {position: [30, 57]}, footprint_radius: 1.875}
