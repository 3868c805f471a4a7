"""Local ENU metres <-> WGS84 degrees, through pymap3d (thin wrappers, no I/O).

The mission's local frame is East-North-Up with its origin at ``mission.origin``
(lat, lon in degrees WGS84, alt = home above mean sea level in metres).  A point of
the plan at (x, y) flying ``up`` metres above home is the ENU point (x, y, up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class GeoOrigin:
    """Where the local frame sits on Earth: degrees WGS84 and metres above sea level."""

    lat: float
    lon: float
    alt: float


def enu_to_geodetic(
    xy: np.ndarray, origin: GeoOrigin, up: float | np.ndarray = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Latitude, longitude (deg) and ellipsoidal height (m) of local points ``xy`` (N, 2)."""
    p = np.atleast_2d(np.asarray(xy, dtype=float))
    u = np.broadcast_to(np.asarray(up, dtype=float), (len(p),))
    lat, lon, h = pymap3d.enu2geodetic(p[:, 0], p[:, 1], u, origin.lat, origin.lon, origin.alt)
    return np.asarray(lat, float), np.asarray(lon, float), np.asarray(h, float)


def geodetic_to_enu(
    lat: np.ndarray, lon: np.ndarray, h: np.ndarray | float, origin: GeoOrigin
) -> np.ndarray:
    """Local ENU coordinates (N, 3) of WGS84 points (the inverse of :func:`enu_to_geodetic`)."""
    lat = np.atleast_1d(np.asarray(lat, dtype=float))
    lon = np.atleast_1d(np.asarray(lon, dtype=float))
    hh = np.broadcast_to(np.asarray(h, dtype=float), lat.shape)
    e, n, u = pymap3d.geodetic2enu(lat, lon, hh, origin.lat, origin.lon, origin.alt)
    return np.stack([np.asarray(e, float), np.asarray(n, float), np.asarray(u, float)], axis=-1)
