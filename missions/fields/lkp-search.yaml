# Written by `uavmission mission new` from geographic inputs; every coordinate is
# local ENU metres around `origin` (WGS84), so exports go back through it.
#   area:   field.geojson
#   no-fly: powerline.geojson
#   map:    last known position 38.6547, -8.21482, 3 min ago, 3 ± 0.9 km/h
name: Lost-person search, last seen 3 min ago
description: >
  Generated from field.geojson with the map from last known position 38.6547, -8.21482, 3 min ago, 3 ± 0.9 km/h.
vehicle:
  max_speed: 6      # m/s
  max_accel: 3      # m/s²
  altitude: 30       # m above home
sensor:
  footprint_radius: 10   # m
start:
  position: [-0, 0]   # m, inside the area, clear of every zone
origin:   # the area's centroid
  lat: 38.65461817
  lon: -8.21493168
  alt: 0   # m AMSL: set the home altitude for absolute-altitude exports
area:
  # from field.geojson (feature 0 "North field"): 75,337 m² (7.534 ha, holes removed), convex
  polygon:   # m
    - [-160.421513, -137.346355]
    - [149.980477, -107.351959]
    - [169.997486, 72.627166]
    - [19.809543, 152.618408]
    - [-140.387672, 102.6323]
no_fly:
  - name: "power line"
    polygon:   # m
      - [-210.47961, -27.357589]
      - [-10.229677, -27.360356]
      - [-10.229549, 72.625363]
      - [-34.254017, 72.62543]
      - [-34.254343, -3.360166]
      - [-210.478978, -3.357465]
map:
  # Fitted by weighted EM to last known position 38.654732, -8.214819, 3 min at 3 ± 0.9 km/h: 8 component(s)
  # chosen by BIC (cap 8); L1 distance input/fit 0.243,
  # mass of the fit outside the area 6.7%, input mass outside the area 47.6%.
  components:
    - weight: 0.1082116133
      mean: [136.0056274, -13.80728848]   # m
      covariance: [[251.6329741, 238.1906672], [238.1906672, 2240.503476]]   # m²
    - weight: 0.1512580281
      mean: [11.96414327, -98.10352386]   # m
      covariance: [[4868.17286, 502.0286758], [502.0286758, 260.1726806]]   # m²
    - weight: 0.1288938631
      mean: [80.68110904, 88.0296911]   # m
      covariance: [[1852.895415, -791.9755339], [-791.9755339, 748.9924053]]   # m²
    - weight: 0.08507468288
      mean: [-52.70390155, 109.748331]   # m
      covariance: [[2154.8371, 659.4127157], [659.4127157, 359.0846036]]   # m²
    - weight: 0.1474900727
      mean: [-70.43958345, -62.45308393]   # m
      covariance: [[1644.102233, 337.2754682], [337.2754682, 1050.524744]]   # m²
    - weight: 0.1475707156
      mean: [-118.5277769, 1.971150173]   # m
      covariance: [[352.4054104, 216.7211775], [216.7211775, 2837.349738]]   # m²
    - weight: 0.1287722616
      mean: [85.18837205, -21.86038868]   # m
      covariance: [[1061.805336, 210.473723], [210.473723, 2129.746553]]   # m²
    - weight: 0.1027287626
      mean: [-50.45525928, 60.24721924]   # m
      covariance: [[1982.658121, 603.3711309], [603.3711309, 1158.563353]]   # m²
planner:
  kind: mpc
  sample_time: 0.25   # s
  horizon: 15        # steps
  duration: 300   # s
  attractor:
    # Keep the pull toward uncovered mass beyond the horizon on (the default 0.3
    # engages it only once the plan gains little): on a field many footprints
    # wide the horizon sees little of the map, and with 0.3 the MPC circled its
    # first peak (docs/benchmarks.md, the L-shaped field).
    threshold: 5
