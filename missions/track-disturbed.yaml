# Beyond the thesis: a target with a significant disturbance (velocity noise 0.05 m²/s² per
# sample, five times the thesis' examples) and a slower UAV (2.5 m/s, 2.5 m/s²). The UAV
# starts over the target (on the prior's mean, at its mean velocity), so the run is about
# what comes after a detection: the target outruns the footprint, the not-seen update
# spreads the belief again, and the UAV must search for it and find it again (seeds 1–6:
# 22 losses, 16 of them followed by a new detection). From the thesis' start [1, 1]
# and truth the first detection alone happens on only 17 % of the target's random walks.
# Otherwise as thesis example 1 (3.5.2).
name: Track — strongly disturbed target
description: >
  The target leaves the footprint after detection and must be found again.
vehicle: {max_speed: 2.5, max_accel: 2.5, altitude: 10.0}
sensor: {footprint_radius: 1.0}
start: {position: [4.0, 6.0], velocity: [0.5, 0.5]}   # over the target
map:
  components:
    - {weight: 1.0, mean: [4.0, 6.0], covariance: [[3.0, 0.0], [0.0, 3.0]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 30.0}
target:
  prior:
    components:
      - {weight: 1.0, mean: [4.0, 6.0, 0.5, 0.5], diag: [3.0, 3.0, 1.0, 1.0]}
  motion:
    noise:
      - {diag: [0.01, 0.01, 0.05, 0.05]}
  truth:
    state: [4.0, 6.0, 0.5, 0.5]   # the prior mean: in view at t = 0
  measurement_noise: [[0.01, 0.0], [0.0, 0.01]]
