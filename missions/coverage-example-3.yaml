# Thesis chapter 2, example 3 (section 2.5.4): three Gaussian components.
# From the thesis: r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1] at rest, 30 s;
# means [15, 5] (like example 1), [10, 15] (like example 2) and [5, 5] with a variance
# small against r (the UAV just hovers on it). The covariances, the weights and λ, γ are
# not printed: the values below are our choice (λ, γ at the planner defaults), and so are
# the origin and the area.
name: Coverage example 3 — three components
description: >
  Chapter 2, example 3: a circular, an elliptical and a narrow component (σ ≈ 0.32 m < r).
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
    - weight: 0.4
      mean: [15.0, 5.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m², like example 1
    - weight: 0.4
      mean: [10.0, 15.0]
      sigma: [3.0, 1.2]   # m, like example 2
      angle_deg: 45.0
    - weight: 0.2
      mean: [5.0, 5.0]
      covariance: [[0.1, 0.0], [0.0, 0.1]]    # m², σ = 0.32 m, small against r = 1 m
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 30.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
