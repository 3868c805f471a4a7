# Written by `uavmission mission new` from geographic inputs; every coordinate is
# local ENU metres around `origin` (WGS84), so exports go back through it.
#   area:   lfield.geojson
#   no-fly: powerline.geojson
#   map:    fire-risk.tif
name: L-field fire-risk survey
description: >
  Generated from lfield.geojson with the map from fire-risk.tif.
vehicle:
  max_speed: 8      # m/s
  max_accel: 3      # m/s²
  altitude: 30       # m above home
sensor:
  footprint_radius: 15   # m
start:
  position: [18.342, 1.749]   # m, inside the area, clear of every zone
origin:   # the area's centroid
  lat: 38.65448542
  lon: -8.21518226
  alt: 0   # m AMSL: set the home altitude for absolute-altitude exports
area:
  # from lfield.geojson (feature 0 "L field"): 80,695 m² (8.069 ha, holes removed), non-convex, 1 hole(s)
  polygon:   # m
    - [-138.609506, -142.614131]
    - [191.814791, -142.61303]
    - [191.810948, 17.372976]
    - [51.632169, 17.370839]
    - [51.631069, 187.35879]
    - [-138.603778, 187.359826]
  holes:   # m, never flown over
    - - [96.696275, -17.618746]
      - [156.767136, -27.619694]
      - [141.752781, -92.615678]
      - [81.672949, -102.618419]
no_fly:
  - name: "power line"
    polygon:   # m
      - [-188.667557, -12.621703]
      - [11.582376, -12.623923]
      - [11.582231, 87.361796]
      - [-12.442237, 87.361797]
      - [-12.442356, 11.376202]
      - [-188.66699, 11.378421]
map:
  # Fitted by weighted EM to raster fire-risk.tif (70 × 80 cells fitted): 5 component(s)
  # chosen by BIC (cap 8); L1 distance input/fit 0.175,
  # mass of the fit outside the area 4.6%, input mass outside the area 49.7%.
  components:
    - weight: 0.1369236494
      mean: [34.42711919, 52.89832209]   # m
      covariance: [[147.3185943, 15.09800629], [15.09800629, 1908.760748]]   # m²
    - weight: 0.05215838825
      mean: [126.2184747, -54.9663227]   # m
      covariance: [[1635.297016, 390.2195881], [390.2195881, 2477.769168]]   # m²
    - weight: 0.07573404738
      mean: [-48.49948202, 84.79113308]   # m
      covariance: [[2478.941995, -169.6608327], [-169.6608327, 3404.874041]]   # m²
    - weight: 0.1402571657
      mean: [22.39702436, -5.195657341]   # m
      covariance: [[1251.497388, 265.3556585], [265.3556585, 351.3593978]]   # m²
    - weight: 0.5949267492
      mean: [-55.63654573, -71.16729929]   # m
      covariance: [[1321.067449, 1.25971832], [1.25971832, 1079.868573]]   # m²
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
