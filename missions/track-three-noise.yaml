# Beyond the thesis (its open problem, 4.2): the target's process noise has three
# components — it turns left, turns right or goes straight — so the belief would grow
# threefold per step. The filter reduces it (Algorithm 1) every step and the MPC's horizon
# reduces each predicted stage to at most `target.mpc.components`. The target heads +x at
# 1 m/s; "left"/"right" are ±1.5 m/s² lateral inputs (the mean gets B_e u, (3.39)).
# Setting as the thesis' examples (r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s²); all else
# is our choice.
name: Track — three-way manoeuvring target
description: >
  A target that may turn left, turn right or go straight at every step.
vehicle: {max_speed: 4.0, max_accel: 4.0, altitude: 10.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0], velocity: [0.0, 0.0]}
map:
  components:
    - {weight: 1.0, mean: [5.0, 5.0], covariance: [[1.0, 0.0], [0.0, 1.0]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 20.0}
target:
  prior:
    components:
      - {weight: 1.0, mean: [5.0, 5.0, 1.0, 0.0], diag: [1.0, 1.0, 0.05, 0.05]}
  motion:
    noise:
      - {weight: 0.5, diag: [0.001, 0.001, 0.002, 0.002]}                      # straight
      - {weight: 0.25, input: [0.0, 1.5], diag: [0.001, 0.001, 0.002, 0.002]}  # left
      - {weight: 0.25, input: [0.0, -1.5], diag: [0.001, 0.001, 0.002, 0.002]} # right
  truth:
    sample: true
  measurement_noise: [[0.01, 0.0], [0.0, 0.01]]
  reduction: {max_components: 100, threshold: 0.001}
  mpc: {components: 6}
