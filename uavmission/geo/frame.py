"""WGS84 [lon, lat] <-> the mission's local ENU metres, through
:mod:`uavmission.exporters.geodesy` (the exporters' own conversions)."""

from __future__ import annotations

import numpy as np

from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic, geodetic_to_enu

__all__ = ["GeoOrigin", "centroid_origin", "to_local", "to_lonlat"]


def to_local(lonlat: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """Local east, north (m) of points on the ground at the origin's height.

    Parameters
    ----------
    lonlat : numpy.ndarray
        Points (N, 2) as [lon, lat] (deg).
    origin : GeoOrigin
        The local frame's origin.

    Returns
    -------
    numpy.ndarray
        (N, 2) [x east, y north] (m).
    """
    ll = np.atleast_2d(np.asarray(lonlat, dtype=float))
    return geodetic_to_enu(ll[:, 1], ll[:, 0], origin.alt, origin)[:, :2]


def to_lonlat(xy: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """[lon, lat] (deg) of local points (the inverse of :func:`to_local`).

    Parameters
    ----------
    xy : numpy.ndarray
        Points (N, 2) (m).
    origin : GeoOrigin
        The local frame's origin.

    Returns
    -------
    numpy.ndarray
        (N, 2) [lon, lat].
    """
    lat, lon, _ = enu_to_geodetic(np.atleast_2d(xy), origin)
    return np.stack([lon, lat], axis=1)


def centroid_origin(ring: np.ndarray, alt: float = 0.0) -> GeoOrigin:
    """The origin at a ring's area centroid (rounded to 1e-8°, about 1 mm).

    Parameters
    ----------
    ring : numpy.ndarray
        Vertices (V, 2) [lon, lat].
    alt : float
        The origin's altitude (m AMSL).

    Returns
    -------
    GeoOrigin
    """
    ll = np.asarray(ring, dtype=float)
    first = GeoOrigin(float(ll[:, 1].mean()), float(ll[:, 0].mean()), alt)
    v = to_local(ll, first)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = cross.sum() / 2.0
    c = (np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * a)
         if abs(a) > 0 else v.mean(axis=0))
    lon, lat = to_lonlat(c[None, :], first)[0]
    return GeoOrigin(round(float(lat), 8), round(float(lon), 8), alt)
