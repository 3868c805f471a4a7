"""ENU <-> WGS84 through pymap3d, checked against closed-form WGS84 radii of curvature."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic, geodetic_to_enu

A = 6378137.0  # WGS84 semi-major axis (m)
F = 1 / 298.257223563
E2 = F * (2 - F)


@pytest.mark.parametrize("origin", [GeoOrigin(38.6523, -8.2185, 240.0),
                                    GeoOrigin(-33.9, 151.2, 5.0), GeoOrigin(64.1, -21.9, 30.0)])
def test_round_trip_within_a_centimetre(origin: GeoOrigin) -> None:
    rng = np.random.default_rng(7)
    xy = rng.uniform(-2000.0, 2000.0, size=(200, 2))
    lat, lon, h = enu_to_geodetic(xy, origin, 15.0)
    # Independent inverse, at the altitude the waypoint is flown (home + 15 m).
    e, n, _ = pymap3d.geodetic2enu(lat, lon, origin.alt + 15.0, origin.lat, origin.lon,
                                   origin.alt)
    assert np.max(np.hypot(e - xy[:, 0], n - xy[:, 1])) < 0.01
    assert np.allclose(geodetic_to_enu(lat, lon, h, origin)[:, :2], xy, atol=1e-6)


def test_small_offsets_match_the_radii_of_curvature() -> None:
    o = GeoOrigin(45.0, 7.0, 0.0)
    phi = math.radians(o.lat)
    w = 1 - E2 * math.sin(phi) ** 2
    meridian = A * (1 - E2) / w**1.5  # M, north-south radius of curvature
    normal = A / math.sqrt(w)  # N, east-west
    lat, lon, _ = enu_to_geodetic(np.array([[0.0, 10.0], [10.0, 0.0]]), o)
    assert math.radians(lat[0] - o.lat) * meridian == pytest.approx(10.0, rel=1e-6)
    assert math.radians(lon[1] - o.lon) * normal * math.cos(phi) == pytest.approx(10.0, rel=1e-6)
    assert lon[0] == pytest.approx(o.lon, abs=1e-12) and lat[1] == pytest.approx(o.lat, abs=1e-9)
