# A coverage mission with a polygon area and a no-fly circle, for the export and
# geofence work (not from the thesis). Vehicle, sensor and planner as in the thesis'
# chapter 2 examples (r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1]); the
# map, the shapes, the origin, the 40 s duration and the weights are our choice;
# λ and γ are left at the planner defaults.
name: Coverage with a no-fly zone
description: >
  Three components inside a convex pentagon; a mast between them must be avoided.
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 15.0      # m above home
sensor:
  footprint_radius: 1.0   # m
start:
  position: [1.0, 1.0]    # m
  velocity: [0.0, 0.0]    # m/s
area:
  polygon:                # m, convex, counter-clockwise
    - [0.0, 0.0]
    - [20.0, 0.0]
    - [24.0, 12.0]
    - [12.0, 22.0]
    - [0.0, 16.0]
no_fly:
  - name: mast
    center: [11.0, 9.0]   # m
    radius: 2.0           # m
map:
  components:
    - weight: 0.4
      mean: [6.0, 6.0]
      covariance: [[3.0, 0.5], [0.5, 2.0]]    # m²
    - weight: 0.35
      mean: [16.0, 7.0]
      sigma: [2.5, 1.2]   # m
      angle_deg: 60.0
    - weight: 0.25
      mean: [10.0, 15.0]
      covariance: [[2.0, 0.0], [0.0, 2.0]]    # m²
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 40.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
