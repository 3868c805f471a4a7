"""Stop the CLI's commands N times at random points and count the stops that saved a
consistent run (the checks of tests/test_interrupts.py, many more times).

Usage::

    python bench/interrupt_stress.py                 # 200 stops over every command/signal
    python bench/interrupt_stress.py -n 40 --command plan --seed 3

Each stop: one of plan / simulate (quadrotor) / simulate (search and track) /
export-waypoints on a mission file, one of SIGINT / SIGTERM / SIGHUP (round robin), sent
at a random fraction of a completed run's time after its first progress output (seeded).
Prints one line per failed stop and, at the end, ``passed P of N`` with a table per
command and signal.  Exit 0 only if every stop passed.
"""

from __future__ import annotations

import argparse
import importlib.util
import random
import shutil
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _harness():
    """tests/test_interrupts.py, imported by path (tests/ is not a package)."""
    spec = importlib.util.spec_from_file_location("interrupt_harness",
                                                  REPO / "tests" / "test_interrupts.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    h = _harness()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--stops", type=int, default=200, help="number of stops")
    parser.add_argument("--seed", type=int, default=h.SEED, help="seed of the delays")
    parser.add_argument("--command", action="append", choices=sorted(h.COMMANDS_BY_NAME),
                        help="only this command (repeatable; default: all)")
    parser.add_argument("--signal", action="append", choices=["SIGINT", "SIGTERM", "SIGHUP"],
                        help="only this signal (repeatable; default: all)")
    parser.add_argument("--keep", action="store_true", help="keep the run folders")
    args = parser.parse_args(argv)

    commands = [h.COMMANDS_BY_NAME[c] for c in (args.command or h.COMMANDS_BY_NAME)]
    sigs = [getattr(signal, s) for s in (args.signal or ["SIGINT", "SIGTERM", "SIGHUP"])]
    cases = [(c, s) for c in commands for s in sigs]
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="uavmission-interrupts-"))
    t0 = time.perf_counter()
    try:
        refs = {}
        for c in commands:
            refs[c.name] = h.reference_run(c, root / "reference" / c.name)
            print(f"reference {c.name}: {refs[c.name].seconds:.1f} s after its first output",
                  flush=True)
        passed: Counter[tuple[str, str]] = Counter()
        total: Counter[tuple[str, str]] = Counter()
        kinds: Counter[str] = Counter()
        for i in range(args.stops):
            command, sig = cases[i % len(cases)]
            fraction = rng.uniform(0.02, 0.7)
            out = root / f"stop-{i:04d}"
            problems, delay, _ = h.stop_once(refs[command.name], sig, fraction, out)
            key = (command.name, signal.Signals(sig).name)
            total[key] += 1
            if problems:
                kinds.update(p.split(" (")[0].split(":")[0] for p in problems)
                print(f"FAIL {i:4d} {key[0]} {key[1]} after {delay:.2f} s: "
                      f"{'; '.join(problems)}", flush=True)
            else:
                passed[key] += 1
            if not args.keep:
                shutil.rmtree(out, ignore_errors=True)
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    n_pass, n_total = sum(passed.values()), sum(total.values())
    print(f"\n{'command':20s} {'signal':8s} passed")
    for key in sorted(total):
        print(f"{key[0]:20s} {key[1]:8s} {passed[key]} of {total[key]}")
    if kinds:
        print("\nfailures by kind:")
        for kind, count in kinds.most_common():
            print(f"  {count:4d}  {kind}")
    print(f"\npassed {n_pass} of {n_total} stops ({time.perf_counter() - t0:.0f} s)"
          + (f"; folders kept in {root}" if args.keep else ""))
    return 0 if n_pass == n_total else 1


if __name__ == "__main__":
    raise SystemExit(main())
