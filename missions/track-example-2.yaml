# Thesis chapter 3, example 2 (section 3.5.3): a three-component prior; the target starts
# at the second component's mean. From the thesis: means [2.5, 5, 0.5, 0], [2.5, 10, 0.5, 0],
# [6, 7.5, 0.5, 0], weights 1/3, covariances diag(0.25, 0.25, 0.1, 0.1), process noise
# N(0, 0.01 I), r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1], R_v = 0.01 I.
# Our choices: 30 s, the origin. No `map`: a target mission's map defaults to the prior's
# position marginal (track-example-1 writes it out).
name: Track example 2 — three-component prior
description: >
  Chapter 3, example 2: the UAV visits one component at a time until it finds the target.
vehicle:
  max_speed: 4.0
  max_accel: 4.0
  altitude: 10.0
sensor:
  footprint_radius: 1.0
start:
  position: [1.0, 1.0]
  velocity: [0.0, 0.0]
planner:
  kind: mpc
  sample_time: 0.1
  horizon: 15
  duration: 30.0
target:
  prior:
    components:
      - {weight: 1.0, mean: [2.5, 5.0, 0.5, 0.0], diag: [0.25, 0.25, 0.1, 0.1]}
      - {weight: 1.0, mean: [2.5, 10.0, 0.5, 0.0], diag: [0.25, 0.25, 0.1, 0.1]}
      - {weight: 1.0, mean: [6.0, 7.5, 0.5, 0.0], diag: [0.25, 0.25, 0.1, 0.1]}
  motion:
    noise:
      - diag: [0.01, 0.01, 0.01, 0.01]
  truth:
    state: [2.5, 10.0, 0.5, 0.0]
  measurement_noise: [[0.01, 0.0], [0.0, 0.01]]
origin:
  lat: 38.652300
  lon: -8.218500
  alt: 240.0
