# Written by `uavmission mission new` from geographic inputs; every coordinate is
# local ENU metres around `origin` (WGS84), so exports go back through it.
#   area:   lfield.geojson
#   no-fly: powerline.geojson
#   map:    lfield-fire-risk.tif
name: L-field fire-risk survey
description: >
  Generated from lfield.geojson with the map from lfield-fire-risk.tif.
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
  # Fitted by weighted EM to raster lfield-fire-risk.tif (70 × 80 cells fitted): 3 component(s)
  # chosen by BIC (cap 8); L1 distance input/fit 0.150,
  # mass of the fit outside the area 4.5%, input mass outside the area 9.3%.
  components:
    - weight: 0.4936391022
      mean: [-54.9357597, 124.6714631]   # m
      covariance: [[1721.234326, -11.21313922], [-11.21313922, 897.7021397]]   # m²
    - weight: 0.3367228472
      mean: [-56.99723869, -68.07200479]   # m
      covariance: [[1323.428621, 78.31650241], [78.31650241, 1303.826484]]   # m²
    - weight: 0.1696380506
      mean: [88.9556779, -91.34053195]   # m
      covariance: [[1560.043454, 811.4223035], [811.4223035, 1221.698441]]   # m²
planner:
  kind: mpc
  sample_time: 0.25   # s
  horizon: 15        # steps
  duration: 300   # s
