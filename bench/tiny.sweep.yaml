# The engine's per-cell overhead (bench_sweep.py): 20 cells that take almost no time
# themselves (the lawnmower for 0.5 s), so the sweep's time is mostly the engine's.
name: engine-overhead
command: plan
missions: [../missions/coverage-example-1.yaml]
planners: [lawnmower]
grid:
  start: [[1, 1], [2, 1], [3, 1], [4, 1], [5, 1], [6, 1], [7, 1], [8, 1], [9, 1], [10, 1],
          [1, 2], [2, 2], [3, 2], [4, 2], [5, 2], [6, 2], [7, 2], [8, 2], [9, 2], [10, 2]]
options: {duration: 0.5, horizon: 5}
