# bench_track.py's seed study as a sweep: both thesis search-and-track examples over 20
# seeds of the target's random walk.  `python bench/bench_sweep.py --track OUTDIR` runs it
# and prints found / kept / truth-in-region / times from OUTDIR/results.csv.
name: track-seeds
description: search and track over seeds (thesis chapter 3 examples)
command: simulate
missions:
  - ../missions/track-example-1.yaml
  - ../missions/track-example-2.yaml
seeds: 1..20
