# Coverage example 4 (missions/coverage-example-4.yaml) flown by a fleet of 2 (issue #18):
# the same map, area, limits and duration; the vehicles plan with a distributed MPC,
# share their plans every 0.1 s and keep 2 m apart.
name: Coverage example 4 — a fleet of 2
description: >
  Chapter 2, example 4: one narrow component and three equal-shaped ones with
  increasing weights (0.15 < 0.25 < 0.35).
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 10.0      # m above home
sensor:
  footprint_radius: 1.0   # m
start:
  position: [1.0, 1.0]    # m
  velocity: [0.0, 0.0]    # m/s
area:
  box: {min: [0.0, 0.0], max: [20.0, 20.0]}   # m
map:
  components:
    - weight: 0.25
      mean: [5.0, 5.0]
      covariance: [[0.1, 0.0], [0.0, 0.1]]    # m², small against r, as in example 3
    - weight: 0.15
      mean: [5.0, 15.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m²
    - weight: 0.25
      mean: [15.0, 15.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m²
    - weight: 0.35
      mean: [15.0, 5.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m²
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 30.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
fleet:
  separation: 2.0      # m, horizontal, between any two vehicles at every sample
  coordination: gauss-seidel
  comms: {period: 0.1, loss: 0.0, seed: 0}
  vehicles:
    - {name: a, start: {position: [1.0, 1.0], velocity: [0.0, 0.0]}}
    - {name: b, start: {position: [19.0, 1.0], velocity: [0.0, 0.0]}}
