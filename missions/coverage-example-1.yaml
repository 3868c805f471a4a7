# Thesis chapter 2, example 1 (section 2.5.2): one circular Gaussian component.
# From the thesis (2.5.1): r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1] at
# rest, 30 s. The thesis does not print the map, the weights or λ, γ: the component
# N([5, 5], 2 I) is our choice (the one the prototype notes use), λ and γ are left at the
# planner defaults, and the origin and area are ours (a plausible open test field).
name: Coverage example 1 — one circular Gaussian
description: >
  Chapter 2, example 1: the UAV flies to the peak and spirals outwards.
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
  box: {min: [0.0, 0.0], max: [12.0, 12.0]}   # m; holds > 99.9 % of the map's mass
map:
  components:
    - weight: 1.0
      mean: [5.0, 5.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m², σ = 1.41 m
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 30.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
