"""Polygons (and the ``.plan``'s circles) from GeoJSON, KML and QGC ``.plan`` files, in
WGS84 degrees, each checked: coordinates in range (with a hint when longitude and
latitude look swapped), rings closed or closable, at least 3 vertices, and valid as a
polygon by Shapely's ``is_valid_reason`` (self-intersections, bow-ties, holes outside).

KML is read with the standard library's ElementTree, not fastkml: a mission needs only
``Placemark`` / ``Polygon`` / ``outerBoundaryIs`` / ``innerBoundaryIs`` / ``coordinates``
(KML 2.2, OGC 07-147r2, and the older ``earth.google.com`` namespaces alike, matched by
local name), which is twenty lines; fastkml would add two dependencies (pygeoif, arrow)
and an API that changed between its 0.x and 1.x releases.  A document type declaration
is refused before parsing, so no entity can expand ("billion laughs").
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.config import limits as lim
from uavmission.geo.errors import GeoFileError, require

VECTOR_SUFFIXES = (".geojson", ".json", ".kml", ".plan")


@dataclass(frozen=True)
class GeoShape:
    """One polygon or circle of a file, in WGS84 degrees.

    Parameters
    ----------
    label : str
        Which feature, for messages (``'feature 1 "North field"'``).
    name : str or None
        The feature's name, if it has one.
    exterior : numpy.ndarray or None
        Outer ring (V, 2) as [lon, lat], not closed; None for a circle.
    holes : tuple of numpy.ndarray
        Inner rings (each (V, 2) [lon, lat]).
    inclusion : bool or None
        A ``.plan`` fence's inclusion flag (None for other files).
    circle : tuple of float or None
        (lon, lat, radius m) of a ``.plan`` circle fence.
    """

    label: str
    name: str | None
    exterior: np.ndarray | None
    holes: tuple[np.ndarray, ...] = ()
    inclusion: bool | None = None
    circle: tuple[float, float, float] | None = None


def read_bytes(path: Path, display: str, limit: int = lim.MAX_GEO_FILE_BYTES) -> bytes:
    """A file's bytes, refusing a missing, odd or too large file (never quoting it).

    Parameters
    ----------
    path : pathlib.Path
        The file.
    display : str
        Its name for messages.
    limit : int
        Largest size accepted (bytes).

    Returns
    -------
    bytes

    Raises
    ------
    GeoFileError
        Missing, a folder, unreadable or larger than ``limit``.
    """
    try:
        if not path.exists():
            raise GeoFileError(display, "no such file")
        if not path.is_file():
            raise GeoFileError(display, "not a regular file")
        size = path.stat().st_size
        if size > limit:
            raise GeoFileError(display, f"file is {size / 2**20:.1f} MiB, more than the limit "
                                        f"of {limit / 2**20:g} MiB")
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except PermissionError:
        raise GeoFileError(display, "permission denied") from None
    except OSError as exc:
        raise GeoFileError(display, f"cannot read file ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise GeoFileError(display, f"file is larger than {limit / 2**20:g} MiB")
    if not data.strip():
        raise GeoFileError(display, "empty file")
    return data


def _text(data: bytes, display: str, kind: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise GeoFileError(display, f"not UTF-8 text (invalid byte at offset {exc.start}), "
                                    f"expected {kind}") from None


def _json(data: bytes, display: str, kind: str) -> Any:
    try:
        return json.loads(_text(data, display, kind))
    except json.JSONDecodeError as exc:
        raise GeoFileError(display, f"not {kind} (invalid JSON at line {exc.lineno}: "
                                    f"{exc.msg})") from None
    except RecursionError:
        raise GeoFileError(display, f"not {kind} (nested too deeply)") from None


def _g(x: float) -> str:
    return f"{x:.7g}"


def check_lonlat(lonlat: np.ndarray, display: str, label: str, order: str = "[lon, lat]"
                 ) -> None:
    """Refuse non-finite coordinates and longitudes / latitudes out of range.

    Parameters
    ----------
    lonlat : numpy.ndarray
        Points (V, 2) as [lon, lat].
    display : str
        The file's name for messages.
    label : str
        The feature, for messages.
    order : str
        How the file writes a position, for the swap hint.

    Raises
    ------
    GeoFileError
        Naming the first bad vertex; "swapped?" when swapping would put it in range.
    """
    if not np.all(np.isfinite(lonlat)):
        raise GeoFileError(display, "coordinates must be finite numbers", label)
    lon, lat = lonlat[:, 0], lonlat[:, 1]
    bad = np.flatnonzero((np.abs(lat) > 90) | (np.abs(lon) > 180))
    if len(bad):
        i = int(bad[0])
        swapped = bool(np.all(np.abs(lon) <= 90) and np.all(np.abs(lat) <= 180))
        hint = (f"; longitude and latitude look swapped (this file writes {order})"
                if swapped else "")
        raise GeoFileError(display, f"vertex {i}: latitude {_g(lat[i])}, longitude "
                                    f"{_g(lon[i])} is out of range (latitude −90 … 90, "
                                    f"longitude −180 … 180){hint}", label)


def _ring(points: Any, display: str, label: str, what: str, order: str = "[lon, lat]",
          lat_first: bool = False) -> np.ndarray:
    """A ring as (V, 2) [lon, lat], unclosed, without repeated consecutive vertices."""
    if not isinstance(points, list) or not all(
        isinstance(p, list) and len(p) >= 2
        and all(isinstance(c, int | float) and not isinstance(c, bool) for c in p[:2])
        for p in points
    ):
        raise GeoFileError(display, f"{what}: expected a list of {order} positions", label)
    arr = np.array([p[:2] for p in points], dtype=float).reshape(-1, 2)
    if lat_first:
        arr = arr[:, ::-1]
    check_lonlat(arr, display, label, order)
    if len(arr) > 1 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]
    if len(arr):
        keep = np.ones(len(arr), bool)
        keep[1:] = np.any(arr[1:] != arr[:-1], axis=1)
        arr = arr[keep]
    if len(arr) < 3:
        raise GeoFileError(display, f"{what} has {len(arr)} distinct vertices; a polygon "
                                    "needs at least 3", label)
    if len(arr) > lim.MAX_POLYGON_VERTICES:
        raise GeoFileError(display, f"{what} has {len(arr)} vertices, more than the limit of "
                                    f"{lim.MAX_POLYGON_VERTICES}", label)
    return arr


def check_valid(shape: GeoShape, display: str) -> None:
    """Refuse a polygon Shapely does not call valid (self-intersection, ring crossing ...).

    Parameters
    ----------
    shape : GeoShape
        A polygon (circles pass).
    display : str
        The file's name for messages.

    Raises
    ------
    GeoFileError
        With Shapely's reason, e.g. ``Self-intersection[8.5431 47.3765]``.
    RunError
        When Shapely is not installed.
    """
    if shape.exterior is None:
        return
    shapely = require("shapely", "checking geographic polygons")
    poly = shapely.Polygon(shape.exterior, list(shape.holes))
    reason = str(shapely.is_valid_reason(poly))
    if reason != "Valid Geometry":
        what = reason.replace("Self-intersection", "self-intersection at lon/lat ")
        raise GeoFileError(display, f"not a valid polygon: {what} (edges cross or touch; "
                                    "fix the ring in a GIS tool)", shape.label)


def _feature_label(i: int, props: Any) -> tuple[str, str | None]:
    name = None
    if isinstance(props, dict):
        for key in ("name", "Name", "NAME", "title", "id"):
            if isinstance(props.get(key), str | int) and not isinstance(props.get(key), bool):
                name = str(props[key])
                break
    return (f'feature {i} "{name}"' if name else f"feature {i}"), name


def _geojson_geometry(geom: Any, display: str, label: str, name: str | None
                      ) -> list[GeoShape]:
    if not isinstance(geom, dict) or "type" not in geom:
        raise GeoFileError(display, "has no geometry (expected a Polygon or MultiPolygon)",
                           label)
    kind = geom["type"]
    coords = geom.get("coordinates")
    if kind == "Polygon":
        parts = [coords]
    elif kind == "MultiPolygon":
        if not isinstance(coords, list):
            raise GeoFileError(display, "MultiPolygon coordinates must be a list", label)
        parts = coords
    else:
        raise GeoFileError(display, f"a {kind}, expected a Polygon or MultiPolygon", label)
    out = []
    for j, rings in enumerate(parts):
        lab = label if kind == "Polygon" else f"{label} part {j}"
        if not isinstance(rings, list) or not rings:
            raise GeoFileError(display, "a polygon needs at least its outer ring", lab)
        ext = _ring(rings[0], display, lab, "outer ring")
        holes = tuple(_ring(r, display, lab, f"hole {h}") for h, r in enumerate(rings[1:], 1))
        out.append(GeoShape(lab, name, ext, holes))
    return out


def read_geojson(data: bytes, display: str) -> list[GeoShape]:
    """Polygons of a GeoJSON FeatureCollection, Feature or bare (Multi)Polygon geometry.

    Parameters
    ----------
    data : bytes
        The file's content.
    display : str
        The file's name for messages.

    Returns
    -------
    list of GeoShape
        One per polygon (a MultiPolygon gives one per part).

    Raises
    ------
    GeoFileError
        Not JSON, not GeoJSON, a feature that is not a polygon, bad coordinates.
    """
    doc = _json(data, display, "GeoJSON")
    if not isinstance(doc, dict) or "type" not in doc:
        raise GeoFileError(display, "not GeoJSON (expected an object with a \"type\")")
    if doc["type"] == "FeatureCollection":
        feats = doc.get("features")
        if not isinstance(feats, list) or not feats:
            raise GeoFileError(display, "the FeatureCollection has no features")
    elif doc["type"] == "Feature":
        feats = [doc]
    else:
        return _geojson_geometry(doc, display, "geometry", None)
    out: list[GeoShape] = []
    for i, feat in enumerate(feats):
        if not isinstance(feat, dict):
            raise GeoFileError(display, "not a Feature object", f"feature {i}")
        label, name = _feature_label(i, feat.get("properties"))
        out += _geojson_geometry(feat.get("geometry"), display, label, name)
    return out


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _kml_ring(elem: ET.Element, display: str, label: str, what: str) -> np.ndarray:
    coords = next((c for c in elem.iter() if _local(c.tag) == "coordinates"), None)
    if coords is None or not (coords.text or "").strip():
        raise GeoFileError(display, f"{what} has no <coordinates>", label)
    points = []
    for tup in (coords.text or "").split():
        try:
            points.append([float(v) for v in tup.split(",")])
        except ValueError:
            raise GeoFileError(display, f"{what}: {tup[:30]!r} is not lon,lat[,alt]",
                               label) from None
    return _ring(points, display, label, what, order="lon,lat")


def read_kml(data: bytes, display: str) -> list[GeoShape]:
    """Polygons of the Placemarks of a KML file (``Polygon``, also inside ``MultiGeometry``).

    Parameters
    ----------
    data : bytes
        The file's content.
    display : str
        The file's name for messages.

    Returns
    -------
    list of GeoShape
        One per polygon.

    Raises
    ------
    GeoFileError
        Not XML / KML, a DTD, a placemark without a polygon, bad coordinates.
    """
    text = _text(data, display, "KML")
    if re.search(r"<!(DOCTYPE|ENTITY)", text):
        raise GeoFileError(display, "a document type or entity declaration is not allowed "
                                    "in KML")
    try:
        root = ET.fromstring(text.encode("utf-8"))
    except ET.ParseError as exc:
        raise GeoFileError(display, f"not KML (invalid XML: {exc})") from None
    if _local(root.tag) != "kml":
        raise GeoFileError(display, f"not KML (the root element is <{_local(root.tag)}>)")
    out: list[GeoShape] = []
    placemarks = [e for e in root.iter() if _local(e.tag) == "Placemark"]
    if not placemarks:
        raise GeoFileError(display, "no Placemark in the file")
    for i, pm in enumerate(placemarks):
        name_el = next((c for c in pm if _local(c.tag) == "name"), None)
        name = (name_el.text or "").strip() if name_el is not None else ""
        label = f'placemark {i} "{name}"' if name else f"placemark {i}"
        polys = [e for e in pm.iter() if _local(e.tag) == "Polygon"]
        if not polys:
            kinds = sorted({_local(e.tag) for e in pm.iter()} & {
                "Point", "LineString", "LinearRing", "Model", "Track"})
            kind = kinds[0] if kinds else "no geometry"
            raise GeoFileError(display, f"a {kind}, expected a Polygon", label)
        for j, poly in enumerate(polys):
            lab = label if len(polys) == 1 else f"{label} part {j}"
            outer = [e for e in poly if _local(e.tag) == "outerBoundaryIs"]
            if not outer:
                raise GeoFileError(display, "a Polygon without <outerBoundaryIs>", lab)
            ext = _kml_ring(outer[0], display, lab, "outer ring")
            holes = tuple(_kml_ring(e, display, lab, f"hole {h}") for h, e in enumerate(
                (e for e in poly if _local(e.tag) == "innerBoundaryIs"), 1))
            out.append(GeoShape(lab, name or None, ext, holes))
    return out


def read_plan(data: bytes, display: str) -> list[GeoShape]:
    """The geofence of a QGroundControl ``.plan``: its polygons and circles, each with its
    inclusion flag (positions are [lat, lon] in a ``.plan``).

    Parameters
    ----------
    data : bytes
        The file's content.
    display : str
        The file's name for messages.

    Returns
    -------
    list of GeoShape
        Polygons first, then circles.

    Raises
    ------
    GeoFileError
        Not a ``.plan``, no geofence, bad coordinates or radius.
    """
    doc = _json(data, display, "a QGC .plan")
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise GeoFileError(display, 'not a QGC .plan (no "fileType": "Plan")')
    fence = doc.get("geoFence")
    if not isinstance(fence, dict):
        raise GeoFileError(display, "the .plan has no geoFence")
    out: list[GeoShape] = []
    for i, item in enumerate(fence.get("polygons") or []):
        label = f"geoFence.polygons[{i}]"
        if not isinstance(item, dict):
            raise GeoFileError(display, "expected an object", label)
        ring = _ring(item.get("polygon"), display, label, "polygon", order="[lat, lon]",
                     lat_first=True)
        out.append(GeoShape(label, None, ring, inclusion=bool(item.get("inclusion", True))))
    for i, item in enumerate(fence.get("circles") or []):
        label = f"geoFence.circles[{i}]"
        circle = item.get("circle") if isinstance(item, dict) else None
        centre = circle.get("center") if isinstance(circle, dict) else None
        radius = circle.get("radius") if isinstance(circle, dict) else None
        if not (isinstance(centre, list) and len(centre) >= 2
                and all(isinstance(c, int | float) for c in centre[:2])
                and isinstance(radius, int | float) and not isinstance(radius, bool)):
            raise GeoFileError(display, "expected circle: {center: [lat, lon], radius: m}",
                               label)
        ll = np.array([[float(centre[1]), float(centre[0])]])
        check_lonlat(ll, display, label, "[lat, lon]")
        if not (math.isfinite(radius) and 0 < radius <= lim.MAX_COORDINATE):
            raise GeoFileError(display, f"radius {radius} m must be > 0 and ≤ "
                                        f"{lim.MAX_COORDINATE:g} m", label)
        out.append(GeoShape(label, None, None, inclusion=bool(item.get("inclusion", True)),
                            circle=(float(ll[0, 0]), float(ll[0, 1]), float(radius))))
    if not out:
        raise GeoFileError(display, "the .plan's geoFence has no polygons or circles")
    return out


def read_shapes(path: Path, display: str) -> list[GeoShape]:
    """Every polygon (and ``.plan`` circle) of a vector file, checked, by its suffix.

    Parameters
    ----------
    path : pathlib.Path
        A ``.geojson`` / ``.json``, ``.kml`` or ``.plan`` file.
    display : str
        Its name for messages.

    Returns
    -------
    list of GeoShape

    Raises
    ------
    GeoFileError
        For the first problem, naming the feature.
    RunError
        When Shapely is not installed.
    """
    suffix = path.suffix.lower()
    if suffix not in VECTOR_SUFFIXES:
        hint = " (unzip a .kmz to its doc.kml)" if suffix == ".kmz" else ""
        raise GeoFileError(display, f"unknown kind of file {suffix or '(no suffix)'!r}; "
                                    f"expected one of {', '.join(VECTOR_SUFFIXES)}{hint}")
    data = read_bytes(path, display)
    reader = {".kml": read_kml, ".plan": read_plan}.get(suffix, read_geojson)
    shapes = reader(data, display)
    for shape in shapes:
        check_valid(shape, display)
    return shapes
