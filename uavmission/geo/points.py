"""Weighted points or sightings: a CSV (``lon,lat[,weight][,radius_m]`` header) or GeoJSON
Point features (properties ``weight``, ``radius_m``), each a position with a weight and a
1σ uncertainty radius."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmission.config import limits as lim
from uavmission.geo.errors import GeoFileError
from uavmission.geo.vector import _feature_label, _json, _text, check_lonlat, read_bytes

POINT_SUFFIXES = (".csv", ".geojson", ".json")


@dataclass(frozen=True)
class WeightedPoints:
    """Points in WGS84 with weights and 1σ radii.

    Parameters
    ----------
    lonlat : numpy.ndarray
        (N, 2) [lon, lat] (deg).
    weights : numpy.ndarray
        (N,) > 0.
    radius : numpy.ndarray
        (N,) 1σ uncertainty (m), > 0.
    """

    lonlat: np.ndarray
    weights: np.ndarray
    radius: np.ndarray


def _number(value: object, display: str, label: str, what: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GeoFileError(display, f"{what} {str(value)[:20]!r} is not a number", label) \
            from None
    if not math.isfinite(x):
        raise GeoFileError(display, f"{what} must be a finite number", label)
    return x


def read_points(path: Path, display: str, default_radius: float | None) -> WeightedPoints:
    """The weighted points of a CSV or GeoJSON file.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    display : str
        Its name for messages.
    default_radius : float or None
        1σ radius (m) of a point without its own ``radius_m``; None: every point needs one.

    Returns
    -------
    WeightedPoints

    Raises
    ------
    GeoFileError
        Naming the row or feature: not a number, out of range, weight ≤ 0, no radius.
    """
    suffix = path.suffix.lower()
    if suffix not in POINT_SUFFIXES:
        raise GeoFileError(display, f"unknown kind of points file {suffix or '(none)'!r}; "
                                    f"expected one of {', '.join(POINT_SUFFIXES)}")
    data = read_bytes(path, display)
    rows: list[tuple[str, object, object, object, object]] = []
    if suffix == ".csv":
        reader = csv.DictReader(io.StringIO(_text(data, display, "CSV")))
        header = [h.strip().lower() for h in (reader.fieldnames or [])]
        if "lon" not in header or "lat" not in header:
            raise GeoFileError(display, "the CSV header must name 'lon' and 'lat' (optional "
                                        "'weight', 'radius_m')")
        reader.fieldnames = header
        for i, row in enumerate(reader, start=2):
            rows.append((f"line {i}", row.get("lon"), row.get("lat"), row.get("weight") or 1.0,
                         row.get("radius_m") or None))
    else:
        doc = _json(data, display, "GeoJSON")
        feats = doc.get("features") if isinstance(doc, dict) else None
        if not isinstance(feats, list) or not feats:
            raise GeoFileError(display, "expected a GeoJSON FeatureCollection of Points")
        for i, feat in enumerate(feats):
            props = feat.get("properties") if isinstance(feat, dict) else None
            label, _ = _feature_label(i, props)
            geom = feat.get("geometry") if isinstance(feat, dict) else None
            if not isinstance(geom, dict) or geom.get("type") != "Point":
                kind = geom.get("type") if isinstance(geom, dict) else "no geometry"
                raise GeoFileError(display, f"a {kind}, expected a Point", label)
            c = geom.get("coordinates")
            if not isinstance(c, list) or len(c) < 2:
                raise GeoFileError(display, "a Point needs [lon, lat]", label)
            props = props if isinstance(props, dict) else {}
            rows.append((label, c[0], c[1], props.get("weight", 1.0), props.get("radius_m")))
    if not rows:
        raise GeoFileError(display, "no points in the file")
    if len(rows) > lim.MAX_MAP_POINTS:
        raise GeoFileError(display, f"{len(rows)} points, more than the limit of "
                                    f"{lim.MAX_MAP_POINTS}")
    ll = np.empty((len(rows), 2))
    w = np.empty(len(rows))
    r = np.empty(len(rows))
    for k, (label, lon, lat, weight, radius) in enumerate(rows):
        ll[k] = (_number(lon, display, label, "lon"), _number(lat, display, label, "lat"))
        check_lonlat(ll[k:k + 1], display, label)
        w[k] = _number(weight, display, label, "weight")
        if not 0 < w[k] <= lim.MAX_WEIGHT:
            raise GeoFileError(display, f"weight {w[k]:g} must be > 0 and ≤ "
                                        f"{lim.MAX_WEIGHT:g}", label)
        if radius is None:
            if default_radius is None:
                raise GeoFileError(display, "no radius_m; give the column or map.radius_m",
                                   label)
            r[k] = default_radius
        else:
            r[k] = _number(radius, display, label, "radius_m")
            if not 0 < r[k] <= lim.MAX_COORDINATE:
                raise GeoFileError(display, f"radius_m {r[k]:g} must be > 0 and ≤ "
                                            f"{lim.MAX_COORDINATE:g} m", label)
    return WeightedPoints(ll, w, r)
