# Thesis section 2.6.7, Gazebo experiment 1: one radially-symmetric Gaussian component.
# From the thesis (2.6.6): r = 0.5 m, Ts = 0.1 s, N = 20, 2 m/s, 2 m/s², start [1, 1] at
# rest. The thesis does not print the map, the weights, λ, γ or the duration: the
# component N([4, 4], I), the 60 s duration (enough for a spiral to cover most of the
# mass at 2 m/s with a 1 m wide footprint), the origin and the area are our choice;
# λ and γ are left at the planner defaults.
name: Gazebo experiment 1 — one circular Gaussian
description: >
  Section 2.6.7: a smooth spiral over one component, small footprint (r = 0.5 m).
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
  box: {min: [0.0, 0.0], max: [8.0, 8.0]}   # m; holds > 99.9 % of the map's mass
map:
  components:
    - weight: 1.0
      mean: [4.0, 4.0]
      covariance: [[1.0, 0.0], [0.0, 1.0]]    # m², σ = 1 m
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 20        # steps
  duration: 60.0     # s
origin:              # chosen test field: open grass near Ota, Portugal
  lat: 39.093400
  lon: -8.963500
  alt: 40.0          # m AMSL
