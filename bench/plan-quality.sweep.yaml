# bench_plan.py's quality table as a sweep: every bundled coverage mission from its own
# start, MPC (defaults) against the feasible lawnmower and the greedy baseline, each for
# the mission's own duration.  `python bench/bench_sweep.py --quality OUTDIR` runs it and
# prints the table from OUTDIR/results.csv (~15 min on 2 cores).
name: plan-quality
description: coverage H(T/2), H(T) and mean H per mission and planner
command: plan
missions:
  - ../missions/coverage-example-1.yaml
  - ../missions/coverage-example-2.yaml
  - ../missions/coverage-example-3.yaml
  - ../missions/coverage-example-4.yaml
  - ../missions/coverage-nofly.yaml
  - ../missions/gazebo-experiment-1.yaml
  - ../missions/gazebo-experiment-2.yaml
  - ../missions/gazebo-experiment-3.yaml
planners: [mpc, lawnmower, greedy]
