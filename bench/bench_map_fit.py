# ruff: noqa: E402  (BLAS threads are set before numpy is imported)
"""Benchmark of the map fit (a script, not a test): a 2,000 × 2,000 GeoTIFF to a mixture.

    .venv/bin/python bench/bench_map_fit.py            # needs the geo and test extras
    .venv/bin/python bench/bench_map_fit.py --size 1000 --repeat 1

Goal (issue #16): a 2,000 × 2,000 raster fits in ≤ 10 s on this machine (2 cores).
Measured: the whole path ``uavmission.geo.mapfit.fit_map`` takes (rasterio read, block
aggregation to ≤ 16,384 cells, local coordinates, clipping to the area, weighted EM for
K = 1 … cap with BIC, fit quality), wall and CPU time, and — the choice of EM — the
same aggregated cells fitted by scikit-learn's ``GaussianMixture`` (which takes no sample
weights) on points resampled from them, K chosen by its own ``bic``: time and the L1
distance of both against the raster, computed the same way.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from uavmission.config.geo import GeoMap
from uavmission.core import mixture_fit as mf
from uavmission.core.mixture import GaussianMixture
from uavmission.geo.frame import GeoOrigin
from uavmission.geo.mapfit import fit_map

LAT0, LON0 = 38.6523, -8.2185
M_LAT, M_LON = 111_020.0, 86_950.0


def write_raster(path: Path, n: int) -> np.ndarray:
    """A synthetic fire-risk raster, n × n, over ~2 km × 2 km (five bumps, a ridge)."""
    import rasterio
    from rasterio.transform import from_bounds

    west, south = LON0 - 1000 / M_LON, LAT0 - 1000 / M_LAT
    east, north = LON0 + 1000 / M_LON, LAT0 + 1000 / M_LAT
    x = np.linspace(-1000, 1000, n, dtype=np.float32)
    X, Y = np.meshgrid(x, -x)
    rng = np.random.default_rng(0)
    risk = np.full((n, n), 0.01, dtype=np.float32)
    for _ in range(5):
        cx, cy = rng.uniform(-700, 700, 2)
        sx, sy = rng.uniform(80, 250, 2)
        risk += rng.uniform(0.3, 1.0) * np.exp(-0.5 * (((X - cx) / sx) ** 2
                                                       + ((Y - cy) / sy) ** 2))
    risk += 0.4 * np.exp(-0.5 * ((X + Y) / 60) ** 2) * (np.abs(X - Y) < 1200)
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1,
                       dtype="float32", crs="EPSG:4326", compress="deflate",
                       transform=from_bounds(west, south, east, north, n, n)) as ds:
        ds.write(risk, 1)
    return risk


def sklearn_fit(centres: np.ndarray, masses: np.ndarray, cell: float, cap: int,
                samples: int) -> tuple[GaussianMixture, int]:
    """scikit-learn on points drawn from the cells by mass (jittered within the cell)."""
    from sklearn.mixture import GaussianMixture as SkGM

    rng = np.random.default_rng(0)
    idx = rng.choice(len(masses), size=samples, p=masses / masses.sum())
    pts = centres[idx] + rng.uniform(-0.5, 0.5, (samples, 2)) * cell
    best, best_bic, best_k = None, np.inf, 1
    for k in range(1, cap + 1):
        gm = SkGM(k, covariance_type="full", random_state=0, max_iter=200, tol=1e-4).fit(pts)
        b = gm.bic(pts)
        if b < best_bic:
            best, best_bic, best_k = gm, b, k
    assert best is not None
    return GaussianMixture(best.weights_, best.means_, best.covariances_), best_k


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cap", type=int, default=8)
    ap.add_argument("--samples", type=int, default=20_000)
    args = ap.parse_args()
    print(f"# map fit bench — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, numpy {np.__version__}\n")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "risk.tif"
        t0 = time.perf_counter()
        write_raster(path, args.size)
        print(f"raster {args.size} × {args.size} written in {time.perf_counter() - t0:.1f} s "
              f"({path.stat().st_size / 2**20:.1f} MiB)\n")
        origin = GeoOrigin(LAT0, LON0, 0.0)
        area = np.array([[-900.0, -850.0], [850.0, -900.0], [950.0, 700.0], [0.0, 950.0],
                         [-900.0, 600.0]])
        spec = GeoMap(raster=str(path), max_components=args.cap)
        print("| run | wall (s) | CPU (s) | K | L1 | mass outside | clipped |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        fit = None
        for i in range(args.repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            fit = fit_map(spec, origin, area, Path(tmp))
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            q = fit.quality
            print(f"| ours {i + 1} | {wall:.2f} | {cpu:.2f} | {fit.n_components} | "
                  f"{q.l1:.3f} | {q.mass_outside:.3f} | {q.clipped:.3f} |")
        assert fit is not None
        g = fit.grid
        keep = g.masses > 0
        cell = float(np.sqrt(g.cell_area))
        try:
            w0, c0 = time.perf_counter(), time.process_time()
            sk, k = sklearn_fit(g.centres[keep], g.masses[keep], cell, args.cap, args.samples)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            q = mf.fit_quality(sk, g.centres[keep], g.masses[keep], g.cell_area, area)
            print(f"| sklearn, {args.samples} resampled points (fit only) | {wall:.2f} | "
                  f"{cpu:.2f} | {k} | {q.l1:.3f} | {q.mass_outside:.3f} | — |")
        except ImportError:
            print("| sklearn | not installed | | | | | |")


if __name__ == "__main__":
    main()
