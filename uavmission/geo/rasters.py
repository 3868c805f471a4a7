"""Probability rasters: a GeoTIFF (rasterio, its own georeference) or a PNG / ``.npy``
grid with explicit [west, south, east, north] bounds, block-aggregated to at most
:data:`~uavmission.config.limits.FIT_MAX_CELLS` cells and placed in local metres."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmission.config import limits as lim
from uavmission.geo.errors import GeoFileError, require
from uavmission.geo.frame import GeoOrigin, to_local
from uavmission.geo.vector import check_lonlat

RASTER_SUFFIXES = (".tif", ".tiff", ".png", ".npy")


@dataclass(frozen=True)
class GridDensity:
    """A density on cells in local metres: what the mixture is fitted to.

    Parameters
    ----------
    centres : numpy.ndarray
        Cell centres (N, 2) (m, local).
    masses : numpy.ndarray
        Mass per cell (N,), ≥ 0 (any scale).
    cell_area : float
        Area of one cell (m²).
    spread : numpy.ndarray
        A cell's own covariance (2, 2) (m²): a uniform cell's extent.
    shape : tuple of int
        (rows, cols) of the grid, when the cells are one (row-major), for drawing.
    """

    centres: np.ndarray
    masses: np.ndarray
    cell_area: float
    spread: np.ndarray
    shape: tuple[int, int] | None = None


def _aggregate(values: np.ndarray, max_cells: int) -> tuple[np.ndarray, int]:
    """Sum b × b blocks (edges padded with 0) so that the result has ≤ max_cells cells."""
    h, w = values.shape
    b = max(1, math.ceil(math.sqrt(h * w / max_cells)))
    if b == 1:
        return values, 1
    hp, wp = -(-h // b) * b, -(-w // b) * b
    padded = np.zeros((hp, wp), dtype=float)
    padded[:h, :w] = values
    return padded.reshape(hp // b, b, wp // b, b).sum(axis=(1, 3)), b


def _checked_values(raw: np.ndarray, display: str, nodata: float | None = None) -> np.ndarray:
    v = np.asarray(raw, dtype=float)
    if v.ndim == 3:  # a PNG's channels: luminance of RGB, alpha ignored
        v = v[..., :3].mean(axis=2) if v.shape[2] >= 3 else v[..., 0]
    if v.ndim != 2 or min(v.shape) < 1:
        raise GeoFileError(display, f"expected a 2-D grid, got shape {tuple(raw.shape)}")
    if v.size > lim.MAX_RASTER_CELLS:
        raise GeoFileError(display, f"{v.shape[0]} × {v.shape[1]} cells, more than the limit "
                                    f"of {lim.MAX_RASTER_CELLS:g}")
    bad = ~np.isfinite(v)
    if nodata is not None:
        bad |= v == nodata
    v = np.where(bad, 0.0, v)
    if np.any(v < 0):
        r, c = np.unravel_index(int(np.argmin(v)), v.shape)
        raise GeoFileError(display, f"negative value {v[r, c]:.6g} at row {r}, column {c}; a "
                                    "probability raster must be ≥ 0")
    if not np.any(v > 0):
        raise GeoFileError(display, "every cell is zero (or no-data): there is no probability")
    return v


def read_raster(path: Path, display: str, origin: GeoOrigin,
                bounds: tuple[float, float, float, float] | None = None,
                max_cells: int = lim.FIT_MAX_CELLS) -> GridDensity:
    """A raster's cells as a :class:`GridDensity` in local metres.

    Parameters
    ----------
    path : pathlib.Path
        A GeoTIFF (``.tif`` / ``.tiff``), or a ``.png`` / ``.npy`` grid (row 0 north).
    display : str
        Its name for messages.
    origin : GeoOrigin
        The local frame's origin.
    bounds : tuple of float or None
        [west, south, east, north] (deg) of a PNG / ``.npy``; a GeoTIFF has its own.
    max_cells : int
        Aggregate blocks of cells until at most this many remain.

    Returns
    -------
    GridDensity

    Raises
    ------
    GeoFileError
        Unreadable, not a raster, no georeference, negative or all-zero values.
    RunError
        A GeoTIFF without rasterio installed.
    """
    suffix = path.suffix.lower()
    if suffix not in RASTER_SUFFIXES:
        raise GeoFileError(display, f"unknown kind of raster {suffix or '(no suffix)'!r}; "
                                    f"expected one of {', '.join(RASTER_SUFFIXES)}")
    if not path.is_file():
        raise GeoFileError(display, "no such file")
    crs = None
    if suffix in (".tif", ".tiff"):
        if bounds is not None:
            raise GeoFileError(display, "a GeoTIFF carries its own georeference; drop 'bounds'")
        rasterio = require("rasterio", "reading GeoTIFF rasters")
        try:
            with rasterio.open(path) as ds:
                if ds.width * ds.height > lim.MAX_RASTER_CELLS:
                    raise GeoFileError(display, f"{ds.height} × {ds.width} cells, more than "
                                                f"the limit of {lim.MAX_RASTER_CELLS:g}")
                if ds.crs is None:
                    raise GeoFileError(display, "the GeoTIFF has no coordinate reference "
                                                "system (not georeferenced)")
                values = _checked_values(ds.read(1), display, ds.nodata)
                transform, crs = ds.transform, ds.crs
        except rasterio.errors.RasterioError as exc:
            raise GeoFileError(display, f"not a readable GeoTIFF ({exc})") from None
    else:
        if bounds is None:
            raise GeoFileError(display, "a .png or .npy raster needs 'bounds': [west, south, "
                                        "east, north] in degrees")
        west, south, east, north = bounds
        if not (east > west and north > south):
            raise GeoFileError(display, "bounds must be [west, south, east, north] with "
                                        "east > west and north > south")
        try:
            if suffix == ".npy":
                raw = np.load(path, allow_pickle=False, mmap_mode="r")
                if raw.size > lim.MAX_RASTER_CELLS:
                    raise GeoFileError(display, f"{raw.size:g} cells, more than the limit of "
                                                f"{lim.MAX_RASTER_CELLS:g}")
            else:
                import matplotlib.image as mpimg

                raw = mpimg.imread(path, format="png")
        except (ValueError, OSError, SyntaxError) as exc:
            raise GeoFileError(display, f"not a readable {suffix} grid ({exc})") from None
        values = _checked_values(np.asarray(raw), display)
    agg, b = _aggregate(values, max_cells)
    rows, cols = agg.shape
    h, w = values.shape

    def lonlat_of(pc: np.ndarray, pr: np.ndarray) -> np.ndarray:
        """[lon, lat] of pixel coordinates (col, row) of the full raster."""
        if crs is not None:
            xs = transform.c + transform.a * pc + transform.b * pr
            ys = transform.f + transform.d * pc + transform.e * pr
            if not crs.is_geographic:
                from rasterio.warp import transform as warp

                lon_l, lat_l = warp(crs, "EPSG:4326", xs.tolist(), ys.tolist())
                return np.stack([np.asarray(lon_l), np.asarray(lat_l)], axis=1)
            return np.stack([xs, ys], axis=1)
        west, south, east, north = bounds  # type: ignore[misc]
        return np.stack([west + (east - west) * pc / w, north - (north - south) * pr / h],
                        axis=1)

    # Block centres in pixel coordinates (a padded edge block keeps its full-size centre).
    pc, pr = np.meshgrid(np.arange(cols) * b + b / 2.0, np.arange(rows) * b + b / 2.0)
    lonlat = lonlat_of(pc.ravel(), pr.ravel())
    check_lonlat(lonlat, display, "raster cells")
    xy = to_local(lonlat, origin)
    # A block's sides in metres, at the raster's centre.
    c0, r0 = w / 2.0, h / 2.0
    corner = to_local(lonlat_of(np.array([c0, c0 + b, c0]), np.array([r0, r0, r0 + b])),
                      origin)
    ex, ey = corner[1] - corner[0], corner[2] - corner[0]
    cell_area = float(abs(ex[0] * ey[1] - ex[1] * ey[0]))
    spread = (np.outer(ex, ex) + np.outer(ey, ey)) / 12.0
    return GridDensity(xy, agg.ravel(), cell_area, spread, (rows, cols))
