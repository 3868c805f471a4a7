# Thesis chapter 2, example 4 (section 2.5.5): four radially-symmetric components.
# From the thesis: r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1] at rest, 30 s;
# means [5, 5] (narrow, as in example 3), [5, 15], [15, 15] and [15, 5] with similar
# covariances and different weights (the heavier, the tighter the spiral). The
# covariances, the weights and λ, γ are not printed: the values below are our choice
# (λ, γ at the planner defaults), and so are the origin and the area.
name: Coverage example 4 — four radially-symmetric components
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
