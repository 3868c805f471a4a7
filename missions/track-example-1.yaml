# Thesis chapter 3, example 1 (section 3.5.2): search for and track a target whose prior is
# one Gaussian. From the thesis (3.5.1–3.5.2): r = 1 m, Ts = 0.1 s, N = 15, 4 m/s, 4 m/s²,
# start [1, 1] at rest, R_v = 0.01 I, prior N([4, 6, 0.5, 0.5], diag(3, 3, 1, 1)), process
# noise N(0, 0.01 I), true initial state [5.5, 6.9, 0.75, 0.75], grid cell = r, reduction to
# ≤ 200 components with λ = 0.001. Our choices: 30 s, the map (the prior's position
# marginal, used only for the coverage column and the recorded prior), the origin, and the
# not-seen grid at r/2 with 8 sectors (the `target.not_seen` defaults; the thesis' cell = r
# ends 1.7 m from a particle filter's mean after 150 searched steps, docs/benchmarks.md).
name: Track example 1 — one-component prior
description: >
  Chapter 3, example 1: the UAV searches the prior, detects the target and keeps it in view.
vehicle:
  max_speed: 4.0      # m/s
  max_accel: 4.0      # m/s²
  altitude: 10.0      # m above home
sensor:
  footprint_radius: 1.0   # m
start:
  position: [1.0, 1.0]    # m
  velocity: [0.0, 0.0]    # m/s
map:
  components:
    - weight: 1.0
      mean: [4.0, 6.0]
      covariance: [[3.0, 0.0], [0.0, 3.0]]    # m²: the prior's position marginal
planner:
  kind: mpc
  sample_time: 0.1   # s
  horizon: 15        # steps
  duration: 30.0     # s
target:
  prior:
    components:
      - weight: 1.0
        mean: [4.0, 6.0, 0.5, 0.5]     # [x, y, vx, vy] (m, m/s)
        diag: [3.0, 3.0, 1.0, 1.0]     # m², m²/s²
  motion:
    noise:
      - diag: [0.01, 0.01, 0.01, 0.01] # Q per sample (3.39)
  truth:
    state: [5.5, 6.9, 0.75, 0.75]
  measurement_noise: [[0.01, 0.0], [0.0, 0.01]]   # R_v (m²)
  not_seen:
    confidence: 0.95
  reduction:
    max_components: 200
    threshold: 0.001
    min_components: 1
origin:              # chosen test field near Montemor-o-Novo, Portugal (open farmland)
  lat: 38.652300
  lon: -8.218500
  alt: 240.0         # m AMSL
