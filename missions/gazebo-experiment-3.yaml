# Thesis section 2.6.9, Gazebo experiment 3: five Gaussian components.
# From the thesis: r = 0.5 m, Ts = 0.1 s, N = 20, 2 m/s, 2 m/s², start [1, 1] at rest;
# four circular components — two with variances small against r, two wider — and a
# fifth, elliptical and thin (small against r across its major axis), which the UAV
# follows in a straight line. The thesis does not print the map, the weights, λ, γ or
# the duration ("slightly extended"): the values below, the duration, the origin and the
# area are our choice; λ and γ are left at the planner defaults. Duration 50 s: a flight
# budget shorter than a full sweep of the map (the lawnmower needs 69–75 s to reach 99 %),
# the regime where the order of coverage matters. With 90 s both the MPC and the
# lawnmower end at H ≈ 1.0; bench/bench_plan.py reports that long budget too.
name: Gazebo experiment 3 — five components
description: >
  Section 2.6.9: two narrow and two wide circular components plus a thin ellipse.
vehicle:
  max_speed: 2.0      # m/s
  max_accel: 2.0      # m/s²
  altitude: 5.0       # m above home
sensor:
  footprint_radius: 0.5   # m
start:
  position: [1.0, 1.0]    # m
  velocity: [0.0, 0.0]    # m/s
area:
  box: {min: [0.0, 0.0], max: [11.0, 11.0]}   # m
map:
  components:
    - weight: 0.15
      mean: [2.5, 8.0]
      covariance: [[0.06, 0.0], [0.0, 0.06]]  # m², σ = 0.24 m, small against r
    - weight: 0.15
      mean: [8.5, 8.5]
      covariance: [[0.06, 0.0], [0.0, 0.06]]  # m², σ = 0.24 m, small against r
    - weight: 0.25
      mean: [7.5, 3.0]
      covariance: [[1.0, 0.0], [0.0, 1.0]]    # m², σ = 1 m
    - weight: 0.25
      mean: [3.0, 3.5]
      covariance: [[0.8, 0.0], [0.0, 0.8]]    # m², σ = 0.89 m
    - weight: 0.2
      mean: [5.5, 6.5]
      sigma: [2.0, 0.2]   # m: thin across the major axis (0.2 m < r)
      angle_deg: 20.0
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 20        # steps
  duration: 50.0     # s (see the header)
origin:              # chosen test field: open grass near Ota, Portugal
  lat: 39.093400
  lon: -8.963500
  alt: 40.0          # m AMSL
