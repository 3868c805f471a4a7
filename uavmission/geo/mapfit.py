"""A mission's ``map`` fitted from a raster, weighted points or a last-known-position
model: the source read and placed in local metres, clipped to the area, fitted by
:func:`uavmission.core.mixture_fit.fit_mixture`, with the fit's quality, and drawn."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmission.config.geo import GeoMap
from uavmission.core import mixture_fit as mf
from uavmission.core.geometry import points_in_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.geo.errors import GeoFileError
from uavmission.geo.frame import GeoOrigin, to_local
from uavmission.geo.points import read_points
from uavmission.geo.rasters import GridDensity, read_raster

KMH = 1000.0 / 3600.0  # m/s per km/h
POINTS_ON_GRID = 5000  # up to this many points are fitted through their gridded density


@dataclass(frozen=True)
class MapFit:
    """A fitted map and how good it is.

    Parameters
    ----------
    source : str
        What was fitted, in words (``"raster risk.tif (2000 × 2000, aggregated 16 × 16)"``).
    mixture : GaussianMixture
        The fit (weights sum to 1), local metres.
    n_components : int
        K chosen by BIC.
    max_components : int
        The cap.
    bic : tuple of float
        BIC of K = 1, 2, ...
    quality : FitQuality
        L1 distance, mass outside the area, mass clipped.
    grid : GridDensity
        The input density on cells (clipped to the area), for the quality and drawing.
    """

    source: str
    mixture: GaussianMixture
    n_components: int
    max_components: int
    bic: tuple[float, ...]
    quality: mf.FitQuality
    grid: GridDensity

    def describe(self) -> str:
        """One line: K, L1, mass outside and clipped.

        Returns
        -------
        str
        """
        q = self.quality
        return (f"{self.n_components} component(s) by BIC (cap {self.max_components}) from "
                f"{self.source}; L1 distance {q.l1:.3f}, mass outside the area "
                f"{q.mass_outside:.1%}, input clipped {q.clipped:.1%}")


def _clip(grid: GridDensity, area: np.ndarray | None) -> tuple[GridDensity, float]:
    m = np.asarray(grid.masses, dtype=float)
    inside = np.ones(len(m), bool) if area is None else points_in_polygon(grid.centres, area)
    total = float(m.sum())
    kept = float(m[inside].sum())
    return GridDensity(grid.centres, np.where(inside, m, 0.0), grid.cell_area, grid.spread,
                       grid.shape), 1.0 - kept / total


def _points_grid(xy: np.ndarray, w: np.ndarray, r: np.ndarray, area: np.ndarray | None,
                 cells: int = 128) -> GridDensity:
    """The sightings' own density Σ w_i N(x; x_i, r_i² I) on a grid over the area (or the
    points' 3σ box)."""
    if area is not None:
        lo, hi = area.min(axis=0), area.max(axis=0)
    else:
        lo = (xy - 3 * r[:, None]).min(axis=0)
        hi = (xy + 3 * r[:, None]).max(axis=0)
    h = float(max(hi - lo) / cells)
    nx, ny = max(2, int(np.ceil((hi[0] - lo[0]) / h))), max(2, int(np.ceil((hi[1] - lo[1]) / h)))
    gx, gy = np.meshgrid(lo[0] + h * (np.arange(nx) + 0.5), lo[1] + h * (np.arange(ny) + 0.5))
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
    mass = np.zeros(len(centres))
    for s in range(0, len(xy), 256):
        d2 = np.sum((centres[:, None, :] - xy[None, s:s + 256]) ** 2, axis=2)
        var = r[s:s + 256] ** 2
        mass += (np.exp(-0.5 * d2 / var) / (2 * np.pi * var)) @ w[s:s + 256]
    spread = np.eye(2) * h * h / 12.0
    return GridDensity(centres, mass * h * h, h * h, spread, (ny, nx))


def _resolve_path(name: str, base: Path) -> Path:
    p = Path(name).expanduser()
    return p if p.is_absolute() else base / p


def fit_map(spec: GeoMap, origin: GeoOrigin, area: np.ndarray | None, base: Path,
            display: dict[str, str] | None = None) -> MapFit:
    """Read, place, clip and fit a ``map`` given as a raster, points or a LKP model.

    Parameters
    ----------
    spec : GeoMap
        The validated ``map`` section.
    origin : GeoOrigin
        The mission's origin.
    area : numpy.ndarray or None
        The area's vertices (V, 2) in local metres; None: no clipping.
    base : pathlib.Path
        The folder relative paths start from.
    display : dict of str or None
        How to name a file in messages (default: as written).

    Returns
    -------
    MapFit

    Raises
    ------
    GeoFileError
        For a bad file, or a source that has no mass inside the area.
    """
    names = display or {}
    cap = spec.max_components
    point_cov: np.ndarray | None
    if spec.raster is not None:
        shown = names.get(spec.raster, spec.raster)
        raw = read_raster(_resolve_path(spec.raster, base), shown, origin, spec.bounds)
        grid, clipped = _clip(raw, area)
        rows, cols = raw.shape or (0, 0)
        source = f"raster {shown} ({rows} × {cols} cells fitted)"
        keep = grid.masses > 0
        x, w, point_cov, n_eff = grid.centres[keep], grid.masses[keep], grid.spread, None
        label = shown
    elif spec.points is not None:
        shown = names.get(spec.points, spec.points)
        pts = read_points(_resolve_path(spec.points, base), shown, spec.radius_m)
        xy = to_local(pts.lonlat, origin)
        inside = np.ones(len(xy), bool) if area is None else points_in_polygon(xy, area)
        clipped = 1.0 - float(pts.weights[inside].sum() / pts.weights.sum())
        x, w, r = xy[inside], pts.weights[inside], pts.radius[inside]
        if len(x) == 0:
            raise GeoFileError(shown, "no point lies inside the area")
        grid, _ = _clip(_points_grid(x, w, r, area), area)
        if len(x) <= POINTS_ON_GRID:
            # Few sightings: fit their density on the grid (BIC over a handful of points
            # would always say one component); many: the points themselves, spread.
            keep = grid.masses > 0
            x, w, point_cov = grid.centres[keep], grid.masses[keep], grid.spread
        else:
            point_cov = r**2
        n_eff = None
        source = f"{len(pts.weights)} point(s) of {shown}"
        label = shown
    else:
        lkp = spec.lkp
        assert lkp is not None
        centre = to_local(np.array([[lkp.lon, lkp.lat]]), origin)[0]
        t = lkp.elapsed_min * 60.0
        centres, masses, h = mf.lkp_grid(centre, t, lkp.speed_kmh.mean * KMH,
                                         lkp.speed_kmh.sd * KMH)
        n = int(round(np.sqrt(len(masses))))
        grid, clipped = _clip(GridDensity(centres, masses, h * h, np.eye(2) * h * h / 12.0,
                                          (n, n)), area)
        keep = grid.masses > 0
        x, w, point_cov, n_eff = grid.centres[keep], grid.masses[keep], grid.spread, None
        source = (f"last known position {lkp.lat:.6f}, {lkp.lon:.6f}, {lkp.elapsed_min:g} min "
                  f"at {lkp.speed_kmh.mean:g} ± {lkp.speed_kmh.sd:g} km/h")
        label = "map.lkp"
    if len(x) == 0 or float(np.sum(w)) <= 0:
        raise GeoFileError(label, "none of its probability lies inside the area")
    fit = mf.fit_mixture(x, w, max_components=cap, n_eff=n_eff, point_cov=point_cov)
    keep = grid.masses > 0
    quality = mf.fit_quality(fit.mixture, grid.centres[keep], grid.masses[keep],
                             grid.cell_area, area, clipped)
    return MapFit(source, fit.mixture, fit.n_components, cap, fit.bic, quality, grid)


def components_data(mixture: GaussianMixture) -> list[dict[str, object]]:
    """The mixture as ``map.components`` entries (weight, mean, covariance), 10 digits.

    Parameters
    ----------
    mixture : GaussianMixture
        A 2-D mixture.

    Returns
    -------
    list of dict
    """
    def r(v: float) -> float:
        return float(f"{float(v):.10g}")

    out: list[dict[str, object]] = []
    for wk, mk, ck in zip(mixture.weights, mixture.means, mixture.covs, strict=True):
        out.append({"weight": r(wk), "mean": [r(mk[0]), r(mk[1])],
                    "covariance": [[r(ck[0, 0]), r(ck[0, 1])], [r(ck[0, 1]), r(ck[1, 1])]]})
    return out


def draw_fit(fit: MapFit, path: Path, area: np.ndarray | None = None,
             no_fly: list[np.ndarray] | None = None) -> Path:
    """A PNG of the input density beside the fitted mixture, on the same cells and scale.

    Parameters
    ----------
    fit : MapFit
        The fit.
    path : pathlib.Path
        Where to write the PNG (atomically).
    area : numpy.ndarray or None
        The area's vertices, outlined.
    no_fly : list of numpy.ndarray or None
        No-fly polygons, outlined.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavmission.util.atomic import atomic_path

    g = fit.grid
    rows, cols = g.shape or (1, len(g.masses))
    m_in = (g.masses / g.masses.sum() / g.cell_area).reshape(rows, cols)
    m_fit = fit.mixture.normalised().pdf(g.centres).reshape(rows, cols)
    xy = g.centres.reshape(rows, cols, 2)
    vmax = float(max(m_in.max(), m_fit.max()))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), sharex=True, sharey=True)
    for ax, data, title in ((axes[0], m_in, "input (clipped to the area)"),
                            (axes[1], m_fit, f"fit: {fit.n_components} components")):
        im = ax.pcolormesh(xy[..., 0], xy[..., 1], data, shading="nearest", vmin=0,
                           vmax=vmax, cmap="magma")
        for poly, colour in ([(area, "c")] if area is not None else []) + [
                (z, "r") for z in (no_fly or [])]:
            closed = np.vstack([poly, poly[:1]])
            ax.plot(closed[:, 0], closed[:, 1], colour, lw=1)
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
    axes[0].set_ylabel("y north (m)")
    q = fit.quality
    fig.suptitle(f"L1 {q.l1:.3f}, mass outside the area {q.mass_outside:.1%}, "
                 f"clipped {q.clipped:.1%}")
    fig.colorbar(im, ax=list(axes), label="density (1/m²)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path
