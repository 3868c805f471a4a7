"""The L-shaped field with a wood (issue 16, item 2): MPC against the lawnmower.

Plans ``missions/fields/lfield-mission.yaml`` (written by ``uavmission mission new`` from
lfield.geojson, powerline.geojson and fire-risk.tif) with the MPC and with the lawnmower,
and the convex field of similar size (``missions/fields/field-mission.yaml``, 7 ha against
8 ha) with the MPC for the per-step cost, all over the same duration, one ``plan``
process after the other (``--parallel``: side by side, quicker, but the solve times then
share the cores).  Each run's trajectory.csv is then checked independently with
Shapely against the mission file's own shapes (read as plain YAML, not through the
package): samples outside the L, inside the wood, inside the power-line corridor.

    python bench/bench_lfield.py               # 300 s, about 5 minutes
    python bench/bench_lfield.py --duration 120
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import shapely
import yaml

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ROOT / "missions" / "fields"


def _plan(mission: Path, planner: str, duration: float, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "uavmission", "plan", str(mission), "--planner", planner,
         "--duration", f"{duration:g}", "-o", str(out), "--force"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _shapes(mission: Path) -> tuple[shapely.Polygon, list[shapely.Polygon],
                                    list[shapely.Polygon]]:
    """(area without holes, holes, no-fly zones) of a mission file in local metres."""
    doc = yaml.safe_load(mission.read_text(encoding="utf-8"))
    area = doc["area"]
    outer = shapely.Polygon(area["polygon"])
    holes = [shapely.Polygon(h) for h in area.get("holes", [])]
    zones = [shapely.Polygon(z["polygon"]) if "polygon" in z
             else shapely.Point(z["center"]).buffer(z["radius"], quad_segs=64)
             for z in doc.get("no_fly", [])]
    return outer, holes, zones


def _check(run: Path, shapes: bool) -> dict:
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    out = {"mean": float(summary["coverage_mean"]), "final": float(summary["coverage_final"]),
           "median_ms": float(summary["solve_time_ms"]["median"]),
           "p95_ms": float(summary["solve_time_ms"]["p95"])}
    if not shapes:  # the convex field names its GeoJSON files: timing only
        return out
    outer, holes, zones = _shapes(run / "mission.yaml")
    with open(run / "trajectory.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    x, y = xy[:, 0], xy[:, 1]
    tol = 1e-6
    out["outside"] = int(np.count_nonzero(~shapely.contains_xy(outer.buffer(tol), x, y)))
    out["in_hole"] = sum(int(np.count_nonzero(shapely.contains_xy(h.buffer(-tol), x, y)))
                         for h in holes)
    out["in_zone"] = sum(int(np.count_nonzero(shapely.contains_xy(z.buffer(-tol), x, y)))
                         for z in zones)
    out["samples"] = len(xy)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="mission duration (s)")
    ap.add_argument("--parallel", action="store_true", help="run the three plans at once")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        runs = {
            ("L field", "mpc"): (FIELDS / "lfield-mission.yaml", "mpc"),
            ("L field", "lawnmower"): (FIELDS / "lfield-mission.yaml", "lawnmower"),
            ("convex field", "mpc"): (FIELDS / "field-mission.yaml", "mpc"),
        }
        procs = {}
        for (field, planner), (mission, kind) in runs.items():
            out = work / f"{field.replace(' ', '-')}-{planner}"
            procs[(field, planner)] = (_plan(mission, kind, args.duration, out), out)
            if not args.parallel:
                procs[(field, planner)][0].wait()
        results = {}
        for key, (proc, out) in procs.items():
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise SystemExit(f"{key}: plan failed ({proc.returncode}): {err.strip()}")
            results[key] = _check(out, key[0] == "L field")
    print(f"T = {args.duration:g} s; samples checked with Shapely against the mission's "
          "own shapes")
    print("| field | planner | mean coverage | H(T) | samples outside / in the wood / in "
          "the power line | per-step median / p95 (ms) |")
    print("|---|---|---|---|---|---|")
    for (field, planner), r in results.items():
        checked = (f"{r['outside']} / {r['in_hole']} / {r['in_zone']} of {r['samples']}"
                   if "samples" in r else "—")
        print(f"| {field} | {planner} | {r['mean']:.4f} | {r['final']:.4f} | {checked} | "
              f"{r['median_ms']:.1f} / {r['p95_ms']:.1f} |")
    ratio = results[("L field", "mpc")]["mean"] / results[("L field", "lawnmower")]["mean"]
    print(f"\nL field: MPC mean coverage / lawnmower's = {ratio:.2f} (target ≥ 1.5)")


if __name__ == "__main__":
    main()
