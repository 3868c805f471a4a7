# The engine's figures (bench_sweep.py): 20 short plan cells, MPC and greedy from five
# starts with two λ, run one after another in one process and on a 2-worker LocalCluster.
name: engine-speed
command: plan
missions: [../missions/coverage-example-1.yaml]
planners: [mpc, greedy]
grid:
  planner.lambda: [0.003, 0.006]
  start: [[1, 1], [11, 1], [11, 11], [1, 11], [6, 6]]
options: {duration: 4}
