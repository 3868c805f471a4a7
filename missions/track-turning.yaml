# Beyond the thesis (its open direction, 3.4.1 and the conclusions: nonlinear target
# models): a target that turns. The coordinated-turn model over [x, y, vx, vy, ω] is
# predicted through its Jacobian (3.28)–(3.29); the truth circles at ω = 0.4 rad/s
# (1 m/s, a 2.5 m turn radius, 15.7 s a lap) while the prior knows only ω ~ N(0, 0.3²).
# Late arrival: the target has moved for 3 s when the UAV starts; the prior is predicted
# forward that long (head_start_s). Otherwise as thesis example 1 (3.5.2): r = 1 m,
# Ts = 0.1 s, N = 15, 4 m/s, 4 m/s², start [1, 1], R_v = 0.01 I. Our choices: the prior,
# the truth, the turn rate's prior and noise, 30 s, the origin.
name: Track — turning target, late arrival
description: >
  A target on a circle, tracked with the coordinated-turn model; the UAV arrives 3 s late.
vehicle: {max_speed: 4.0, max_accel: 4.0, altitude: 10.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0], velocity: [0.0, 0.0]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 30.0}
target:
  model: coordinated-turn
  turn_rate:
    prior_mean: 0.0     # rad/s
    prior_std: 0.3      # rad/s
    noise: 0.01         # rad/s per sample
  head_start_s: 3.0     # s before the UAV starts
  prior:
    components:
      - {weight: 1.0, mean: [4.0, 6.0, 1.0, 0.0], diag: [1.0, 1.0, 0.1, 0.1]}
  motion:
    noise:
      - {diag: [0.001, 0.001, 0.002, 0.002]}
  truth:
    state: [4.3, 5.8, 1.0, 0.0]
    turn_rate: 0.4      # rad/s
  measurement_noise: [[0.01, 0.0], [0.0, 0.01]]
origin: {lat: 38.652300, lon: -8.218500, alt: 240.0}
