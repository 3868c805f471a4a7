# Thesis section 2.6.8, Gazebo experiment 2: three Gaussian components of different shapes.
# From the thesis (2.6.6): r = 0.5 m, Ts = 0.1 s, N = 20, 2 m/s, 2 m/s², start [1, 1] at
# rest. The thesis does not print the map, the weights, λ, γ or the duration: the three
# components below (a circular, an elliptical and a wider circular one), the duration,
# the origin and the area are our choice; λ and γ are left at the planner defaults.
# Duration 50 s: a flight budget shorter than a full sweep of the map (the lawnmower needs
# 63–68 s to reach 99 %), the regime where the order of coverage matters. With 75 s both
# the MPC and the lawnmower end at H ≈ 1.0; bench/bench_plan.py reports that long budget
# too.
name: Gazebo experiment 2 — three components
description: >
  Section 2.6.8: the trajectory adapts to each component's shape.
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
  box: {min: [0.0, 0.0], max: [10.0, 10.0]}   # m
map:
  components:
    - weight: 0.3
      mean: [3.0, 6.5]
      covariance: [[0.64, 0.0], [0.0, 0.64]]  # m², σ = 0.8 m
    - weight: 0.4
      mean: [7.0, 7.0]
      sigma: [1.5, 0.6]   # m
      angle_deg: -30.0
    - weight: 0.3
      mean: [6.0, 2.5]
      covariance: [[1.2, 0.2], [0.2, 0.9]]    # m²
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 20        # steps
  duration: 50.0     # s (see the header)
origin:              # chosen test field: open grass near Ota, Portugal
  lat: 39.093400
  lon: -8.963500
  alt: 40.0          # m AMSL
