# ruff: noqa: E402  (BLAS threads are set before numpy is imported)
"""The sweep engine's figures, and the benchmark studies run through it (a script, not a test).

    python bench/bench_sweep.py                  # the engine's figures (~3 min on 2 cores)
    python bench/bench_sweep.py --quality OUT    # bench_plan's quality table as a sweep
    python bench/bench_sweep.py --track OUT      # bench_track's seed study as a sweep

Figures (goals from issue 17, measured in the same run):
0. the cores this session actually gets with 1 and with 2 busy processes (on a shared
   machine 2 processes may get no more than 1; then no speed-up can show);
1. speed-up — the 20 cells of bench/speed.sweep.yaml run one after another in this process
   (``run_cell``, the function the workers run; imports done before timing) against
   ``uavmission sweep`` on a 2-worker LocalCluster: goal ≥ 1.8×.  Given both with and
   without the cluster's start-up (which a long study pays once), with the CPU time of
   the cells (equal when the engine adds no work) and the fraction of the time the
   workers spent in cells.
2. per-cell overhead of the engine — the 20 near-empty cells of bench/tiny.sweep.yaml on
   2 workers: (workers × sweep time − Σ the cells' own run time) / cells, i.e. what each cell
   costs beyond its run (scheduling, transfer, result collection, the cell folder's
   bookkeeping, idle workers at the end): goal ≤ 0.3 s.
3. memory — the peak resident set of each worker process (``ru_maxrss``) over the sweep.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import shutil
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
BENCH = ROOT / "bench"

from uavmission.api.sweep import plan_sweep, run_cell, run_sweep
from uavmission.sweep.results import read_csv


def _rows(out: Path) -> list[dict]:
    return read_csv((out / "results.csv").read_text(encoding="utf-8"))


def _burn(seconds: float, out: object) -> None:
    t, c = time.perf_counter(), time.process_time()
    while time.perf_counter() - t < seconds:
        sum(range(1000))
    out.put(time.process_time() - c)  # type: ignore[attr-defined]


def cores_available(n: int, seconds: float = 3.0) -> float:
    """CPU cores ``n`` busy processes of this session get together (a shared machine, or
    the kernel's autogroup scheduling, can give several processes no more than one)."""
    import multiprocessing as mp

    q = mp.get_context("spawn").Queue()
    procs = [mp.get_context("spawn").Process(target=_burn, args=(seconds, q)) for _ in range(n)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    return sum(q.get() for _ in procs) / seconds


def figures(workers: int) -> None:
    import uavmission.api.plan  # noqa: F401 — imported before timing the serial run

    print(f"cores this session gets: 1 busy process {cores_available(1):.2f}, "
          f"{workers} busy processes {cores_available(workers):.2f} together")

    work = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        plan = plan_sweep(BENCH / "speed.sweep.yaml")
        serial_dir = work / "serial" / "cells"
        serial_dir.mkdir(parents=True)
        t0 = time.perf_counter()
        serial_cells = [run_cell(spec, str(serial_dir)) for spec in plan.cells]
        serial_s = time.perf_counter() - t0
        bad = [c["cell"] for c in serial_cells if c["status"] != "completed"]
        if bad:
            print(f"serial run: {len(bad)} cell(s) failed: {bad}")

        t0 = time.perf_counter()
        run = run_sweep(BENCH / "speed.sweep.yaml", work / "sweep", workers=workers)
        sweep_s = time.perf_counter() - t0
        rows = _rows(work / "sweep")
        cell_sum = sum(r["cell_wall_s"] for r in rows if r["cell_wall_s"] is not None)
        cpu_sweep = sum(r["cell_cpu_s"] for r in rows if r["cell_cpu_s"] is not None)
        cpu_serial = sum(c["cpu_s"] for c in serial_cells)

        t0 = time.perf_counter()
        tiny = run_sweep(BENCH / "tiny.sweep.yaml", work / "tiny", workers=workers)
        tiny_s = time.perf_counter() - t0
        tiny_rows = _rows(work / "tiny")
        tiny_sum = sum(r["cell_wall_s"] for r in tiny_rows if r["cell_wall_s"] is not None)
        overhead = (tiny.workers * tiny.run_s - tiny_sum) / len(tiny_rows)
        overhead_speed = (run.workers * run.run_s - cell_sum) / len(rows)

        rss: dict[int, float] = defaultdict(float)
        for folder in (work / "sweep" / "cells", work / "tiny" / "cells"):
            for cell in folder.iterdir():
                rec = json.loads((cell / "cell.json").read_text())
                pid = rec["worker"]["pid"]
                rss[pid] = max(rss[pid], rec["peak_rss_mb"])
        serial_rss = max(c["peak_rss_mb"] for c in serial_cells)
        print(f"machine: {os.cpu_count()} cores, load average "
              f"{' / '.join(f'{x:.1f}' for x in os.getloadavg())} (1/5/15 min) at the end")
        print()
        print("| figure | measured | goal |")
        print("|---|---|---|")
        print(f"| 20 cells one after another in one process | {serial_s:.1f} s "
              f"(Σ cell runs {sum(c['wall_s'] for c in serial_cells):.1f} s) | |")
        print(f"| the same 20 cells, sweep on {run.workers} workers | {sweep_s:.1f} s "
              f"(cluster start {run.startup_s:.1f} s, cells {run.run_s:.1f} s; Σ cell runs "
              f"{cell_sum:.1f} s) | |")
        print(f"| CPU time of the cells, serial / sweep | {cpu_serial:.1f} s / {cpu_sweep:.1f} s"
              f" | |")
        print(f"| cores the cells got (Σ cell CPU / wall), serial / sweep | "
              f"{cpu_serial / serial_s:.2f} / {cpu_sweep / run.run_s:.2f} | |")
        busy = cell_sum / (run.workers * run.run_s)
        print(f"| workers busy with cells (Σ cell runs / (workers × cells' time)) | "
              f"{busy:.0%} | |")
        print(f"| speed-up, whole sweep | {serial_s / sweep_s:.2f}× | ≥ 1.8× |")
        print(f"| speed-up, once the cluster is up | {serial_s / run.run_s:.2f}× | ≥ 1.8× |")
        print(f"| engine overhead per cell, 20 near-empty cells | {overhead:.3f} s "
              f"(sweep {tiny_s:.1f} s, cells {tiny.run_s:.1f} s, Σ cell runs "
              f"{tiny_sum:.2f} s) | ≤ 0.3 s |")
        print(f"| engine overhead per cell, the 20 speed cells | {overhead_speed:.3f} s | |")
        print(f"| peak memory per worker process | "
              f"{', '.join(f'{v:.0f}' for v in sorted(rss.values()))} MB "
              f"(serial process: {serial_rss:.0f} MB) | bounded |")
    finally:
        shutil.rmtree(work, ignore_errors=True)


def quality(out: Path, workers: int | None) -> None:
    run_sweep(BENCH / "plan-quality.sweep.yaml", out, workers=workers, resume=True)
    rows = _rows(out)
    by = {(r["mission"], r["planner"]): r for r in rows}
    missions = list(dict.fromkeys(r["mission"] for r in rows))
    print("| mission | MPC H(T/2) | MPC H(T) | MPC mean | LM H(T/2) | LM H(T) | LM mean | "
          "greedy H(T/2) | greedy H(T) | greedy mean |")
    print("|---|" + "---|" * 9)
    for m in missions:
        cells = []
        for p in ("mpc", "lawnmower", "greedy"):
            r = by.get((m, p), {})
            ok = r.get("status") == "completed"
            cells += [f"{r[k]:.3f}" if ok and r.get(k) is not None else "—"
                      for k in ("coverage_at.T/2", "coverage_final", "coverage_mean")]
        print(f"| {m} | " + " | ".join(cells) + " |")


def track(out: Path, workers: int | None) -> None:
    run_sweep(BENCH / "track-seeds.sweep.yaml", out, workers=workers, resume=True)
    rows = [r for r in _rows(out) if r["status"] == "completed"]
    print("| mission | seeds | found | kept (in view ≥ 95 %) | truth in region (median) | "
          "filter ms (median) | MPC ms (median) |")
    print("|---|---|---|---|---|---|---|")
    for m in dict.fromkeys(r["mission"] for r in rows):
        rs = [r for r in rows if r["mission"] == m]
        found = sum(r.get("first_detection_s") is not None for r in rs)
        kept = sum((r.get("in_view_fraction") or 0) >= 0.95 for r in rs)

        def med(key: str, rs: list[dict] = rs) -> str:
            vals = sorted(r[key] for r in rs if isinstance(r.get(key), float))
            return f"{vals[len(vals) // 2]:.3g}" if vals else "—"

        print(f"| {m} | {len(rs)} | {found} | {kept} | {med('truth_in_region_fraction')} | "
              f"{med('filter_time_ms.median')} | {med('solve_time_ms.median')} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quality", type=Path, metavar="OUTDIR",
                    help="run bench/plan-quality.sweep.yaml into OUTDIR, print its table")
    ap.add_argument("--track", type=Path, metavar="OUTDIR",
                    help="run bench/track-seeds.sweep.yaml into OUTDIR, print its table")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes (default: 2 for the figures, one per core else)")
    args = ap.parse_args()
    if args.quality:
        quality(args.quality, args.workers)
    if args.track:
        track(args.track, args.workers)
    if not (args.quality or args.track):
        figures(args.workers or 2)


if __name__ == "__main__":
    main()
