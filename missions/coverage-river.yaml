# A person missing along a river: the map is mass along a bending line,
# y = 20 + 10 sin(x / 12) m, eight elongated components (σ 4 m along the bank, 1.2 m
# across), weights 0.7-1.2 before normalisation. Not from the thesis: a bundled mission
# of our own. The start is at one end of the area's box but not of the river, so the
# planner must decide which way to sweep it first. A lawnmower over the 80 m x 40 m box
# needs 20 lanes of 80 m (r = 1 m), ≈ 400 s at 4 m/s, against a budget of 60 s.
name: Coverage river — mass along a bending line
description: >
  Eight elongated components along a winding river; the line is one region and the
  direction it is swept in decides how soon the mass is seen.
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 10.0      # m above home
sensor:
  footprint_radius: 1.0   # m
start:
  position: [30.0, 38.0]  # m
  velocity: [0.0, 0.0]    # m/s
area:
  box: {min: [0.0, 0.0], max: [80.0, 40.0]}   # m
map:
  cell_size: 0.2      # m (r/5)
  components:
    - weight: 1.0
      mean: [6.0, 24.8]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: 36.2
    - weight: 0.8
      mean: [15.5, 29.6]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: 12.9
    - weight: 1.2
      mean: [25.0, 28.7]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: -22.2
    - weight: 1.0
      mean: [34.5, 22.6]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: -38.8
    - weight: 0.7
      mean: [44.0, 15.0]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: -35.8
    - weight: 1.1
      mean: [53.5, 10.3]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: -11.8
    - weight: 0.9
      mean: [63.0, 11.4]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: 23.1
    - weight: 1.0
      mean: [72.5, 17.6]
      sigma: [4.0, 1.2]   # m, along and across the river
      angle_deg: 39.0
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 60.0     # s
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
