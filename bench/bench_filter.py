"""The Gaussian-mixture filter's search phase against a bootstrap particle filter (issue 19).

    /work/main/.venv/bin/python bench/bench_filter.py                    # both examples
    /work/main/.venv/bin/python bench/bench_filter.py --baseline 5089a59 # also the old filter
    /work/main/.venv/bin/python bench/bench_filter.py --path mpc         # the MPC's search

A search that never finds the target: ``--steps`` (default 150) cycles of not-seen update,
reduction and prediction on each thesis example's prior (missions/track-example-1.yaml and
-2.yaml), with the filter of the mission's ``target`` section. The UAV path is either a
drifting spiral over the prior (``--path spiral``, default: bench/bench_track.py's
``drifting_spiral_path``, 2r lanes, deterministic) or the MPC's own search path with the
target out of reach (``--path mpc``, bench/bench_track.py's ``search_path``).

The reference is tests/estimators/particle_reference.py: ``--particles`` (default 200000)
particles, the exact disc likelihood (a not-seen look drops every particle inside the
footprint, the mission's detection model (3.3)), the motion model (3.39) with the mission's
noise. Printed per example: the position mean error |m_GM − m_PF| (m), the ratio of the
mixture's position covariance to the particles' (trace and √det), the particles' own
Monte-Carlo spread of those figures (two independent particle runs), and the filter time
per step (update + reduce + predict; median and p95) at the mission's settings
(max_components 200, λ = 0.001) and with λ = 0, where the belief fills its 200 components.
Goals: mean error ≤ 1.0 m, covariance ratio in [0.9, 1.1], median ≤ 30 ms at 200.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_track import drifting_spiral_path, search_path  # noqa: E402

from tests.estimators.particle_reference import ParticleFilter, compare  # noqa: E402
from uavmission.config.loader import load_mission  # noqa: E402
from uavmission.core.mixture import GaussianMixture  # noqa: E402
from uavmission.estimators import gm_filter  # noqa: E402

EXAMPLES = ("track-example-1.yaml", "track-example-2.yaml")


def load_revision(rev: str) -> ModuleType:
    """gm_filter.py as it was at git revision ``rev``, imported as its own module."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:uavmission/estimators/"
                          "gm_filter.py"], check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / f"gm_filter_{rev}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(f"gm_filter_{rev}", path)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def uav_path(kind: str, mission, target, steps: int) -> np.ndarray:
    Ts = float(mission.planner.sample_time)
    if kind == "mpc":
        _, path = search_path(mission, target, steps * Ts)
        return path[:steps]
    prior = GaussianMixture(*target.prior_arrays())
    setup = SimpleNamespace(Ts=Ts, max_speed=float(mission.vehicle.max_speed), prior=prior,
                            start=np.asarray(mission.start.position, float))
    r = float(mission.sensor.footprint_radius)
    return drifting_spiral_path(setup, steps * Ts, 2.0 * r)


def run_mixture(module: ModuleType, mission, target, uav: np.ndarray,
                threshold: float | None = None) -> tuple[GaussianMixture, list[float], list[int]]:
    filt = module.GMFilter.from_settings(target, radius=float(mission.sensor.footprint_radius),
                                         sample_time=float(mission.planner.sample_time),
                                         threshold=threshold)
    b = GaussianMixture(*target.prior_arrays())
    times, comps = [], []
    for p in uav:
        t0 = time.perf_counter()
        b = filt.predict(filt.reduce(filt.update(b, p, None)))
        times.append(1000.0 * (time.perf_counter() - t0))
        comps.append(b.n_components)
    return b, times, comps


def run_particles(mission, target, uav: np.ndarray, n: int, seed: int) -> ParticleFilter:
    A, _ = gm_filter.constant_velocity_matrices(float(mission.planner.sample_time))
    pf = ParticleFilter(GaussianMixture(*target.prior_arrays()), n, A,
                        *target.noise_arrays(float(mission.planner.sample_time)),
                        np.random.default_rng(seed))
    r = float(mission.sensor.footprint_radius)
    for p in uav:
        pf.not_seen(p, r)
        pf.predict()
    return pf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--particles", type=int, default=200_000)
    ap.add_argument("--path", choices=("spiral", "mpc"), default="spiral")
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="also run gm_filter.py as of this git revision")
    ap.add_argument("--examples", default=",".join(EXAMPLES))
    args = ap.parse_args()
    filters = [("this tree", gm_filter)]
    if args.baseline:
        filters.insert(0, (f"at {args.baseline}", load_revision(args.baseline)))

    print(f"# Search phase, {args.steps} not-seen steps, {args.path} path, "
          f"{args.particles} particles\n")
    print("| example | filter | mean error m (goal ≤ 1.0) | cov ratio trace / √det "
          "(goal 0.9–1.1) | PF vs PF: error m, trace ratio | ms/step median / p95 "
          "(λ 0.001) | components median / max | ms/step median / p95 (λ = 0) "
          "| components median / max (λ = 0) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in [e for e in args.examples.split(",") if e]:
        mission = load_mission(ROOT / "missions" / name).mission
        target = mission.target
        uav = uav_path(args.path, mission, target, args.steps)
        pf = run_particles(mission, target, uav, args.particles, seed=1)
        pf2 = run_particles(mission, target, uav, args.particles, seed=2)
        pe = float(np.linalg.norm(pf.position_mean() - pf2.position_mean()))
        pr = float(np.trace(pf2.position_cov()) / np.trace(pf.position_cov()))
        for label, mod in filters:
            b, t, c = run_mixture(mod, mission, target, uav)
            _, t0, c0 = run_mixture(mod, mission, target, uav, threshold=0.0)
            err, tr, dr = compare(b, pf)
            print(f"| {name} | {label} | {err:.2f} | {tr:.3f} / {dr:.3f} | {pe:.2f}, {pr:.3f} "
                  f"| {np.median(t):.1f} / {np.percentile(t, 95):.1f} | "
                  f"{np.median(c):.0f} / {max(c)} | {np.median(t0):.1f} / "
                  f"{np.percentile(t0, 95):.1f} | {np.median(c0):.0f} / {max(c0)} |",
                  flush=True)


if __name__ == "__main__":
    main()
