# A lost walker last seen at (25, 25) 30 min ago: the probability is a ring of radius
# 14 m around the last-known position (ten components along the ring, σ 3 m along it and
# 1.5 m across, weights 0.7-1.3 before normalisation), nothing at its centre. Not from the
# thesis: a bundled mission of our own. The start is outside the ring; flying around it
# beats criss-crossing its empty middle. A lawnmower over the 50 m x 50 m box needs 25
# lanes of 50 m (r = 1 m), ≈ 310 s at 4 m/s, against a budget of 75 s.
name: Coverage ring — mass around a last-known position
description: >
  Ten components on a ring of radius 14 m with an empty centre; the route goes around it.
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 10.0      # m above home
sensor:
  footprint_radius: 1.0   # m
start:
  position: [2.0, 2.0]    # m
  velocity: [0.0, 0.0]    # m/s
area:
  box: {min: [0.0, 0.0], max: [50.0, 50.0]}   # m
map:
  cell_size: 0.2      # m (r/5)
  components:
    - weight: 1.0
      mean: [38.7, 27.8]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 101.5
    - weight: 1.3
      mean: [34.5, 35.3]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 137.5
    - weight: 0.8
      mean: [26.6, 38.9]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 173.5
    - weight: 1.0
      mean: [18.1, 37.2]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 29.5
    - weight: 1.2
      mean: [12.3, 30.8]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 65.5
    - weight: 0.7
      mean: [11.3, 22.2]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 101.5
    - weight: 1.0
      mean: [15.5, 14.7]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 137.5
    - weight: 0.9
      mean: [23.4, 11.1]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 173.5
    - weight: 1.1
      mean: [31.9, 12.8]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 29.5
    - weight: 1.0
      mean: [37.7, 19.2]
      sigma: [3.0, 1.5]   # m, along and across the ring
      angle_deg: 65.5
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 75.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
