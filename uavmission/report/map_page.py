"""The mission where it is: an interactive map page (Leaflet through folium).

The area, the no-fly zones, the flown path, the union of footprints and, when an export
sits in the run folder, its waypoints are drawn in lat/lon over OpenStreetMap tiles, one
layer each (switchable).  Leaflet and the tiles come from the network; without it the
page shows the same geometry as an inline SVG on a blank background, so a field laptop
offline still sees where the vehicle went.

folium and shapely are optional (``pip install 'uavmission[geo]'``): without them no map
page is made.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.core.geometry import circle_polygon
from uavmission.exporters.geodesy import GeoOrigin, enu_to_geodetic
from uavmission.recording.reader import RunLog

MAP_NAME = "map.html"
LAYERS = ("area", "footprints", "path", "no-fly zones", "waypoints")  # bottom to top
# what the page shows without Leaflet (no network): the same geometry as SVG
_FALLBACK_ID = "uavmission-offline-map"


def available() -> bool:
    """Whether folium and shapely are installed (the map page can be made).

    Returns
    -------
    bool
    """
    try:
        import folium  # noqa: F401
        import shapely  # noqa: F401
    except ImportError:
        return False
    return True


def _latlon(xy: np.ndarray, origin: GeoOrigin, up: float) -> list[list[float]]:
    lat, lon, _ = enu_to_geodetic(np.asarray(xy, dtype=float), origin, up)
    return [[float(a), float(b)] for a, b in zip(lat, lon, strict=True)]


def footprint_union(path: np.ndarray, radius: float) -> list[np.ndarray]:
    """The union of the footprints along ``path`` as polygons (exterior rings, local m).

    The path is buffered by r with shapely (the swept discs (2.3) between samples are
    covered too, which the metric (2.20) counts only at the samples; at the missions'
    sample spacing, ≤ v_max Ts ≪ r, the two differ by a sliver).

    Parameters
    ----------
    path : numpy.ndarray
        (n, 2) positions (m).
    radius : float
        Footprint radius r (m).

    Returns
    -------
    list of list of numpy.ndarray
        Per part of the union: its exterior ring (V, 2), then its holes.
    """
    from shapely.geometry import LineString, Point

    geom = (Point(path[0]).buffer(radius) if len(path) < 2
            else LineString(path).buffer(radius, quad_segs=8))
    parts = getattr(geom, "geoms", [geom])
    return [[np.asarray(p.exterior.coords)] + [np.asarray(h.coords) for h in p.interiors]
            for p in parts]


def _waypoints(folder: Path) -> list[list[float]]:
    """[lat, lon] of the waypoints of an export's GeoJSON in ``folder`` (none: [])."""
    for path in sorted(folder.glob("*.geojson")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        points = [f["geometry"]["coordinates"] for f in data.get("features", [])
                  if isinstance(f, dict) and (f.get("geometry") or {}).get("type") == "Point"]
        if points:
            return [[float(p[1]), float(p[0])] for p in points]
    return []


def map_layers(run: RunLog) -> dict[str, list[dict[str, Any]]] | None:
    """The geometry of every layer in lat/lon, or None without an origin.

    Parameters
    ----------
    run : RunLog
        The run log.

    Returns
    -------
    dict or None
        Layer name → shapes, each ``{"kind": "polygon" | "line" | "points", "latlon": ...}``.
    """
    o = run.origin
    if o is None:
        return None
    origin = GeoOrigin(*o)
    p = run.problem_json
    up = 0.0
    layers: dict[str, list[dict[str, Any]]] = {name: [] for name in LAYERS}
    if p.get("area") is not None:
        layers["area"].append({"kind": "polygon", "latlon": _latlon(p["area"], origin, up),
                               "holes": [_latlon(h, origin, up) for h in p.get("holes", [])]})
    for cx, cy, rad in p.get("no_fly_circles", []):
        ring = circle_polygon(np.array([cx, cy]), rad, 64)
        layers["no-fly zones"].append({"kind": "polygon", "latlon": _latlon(ring, origin, up)})
    for poly in p.get("no_fly_polygons", []):
        layers["no-fly zones"].append({"kind": "polygon", "latlon": _latlon(poly, origin, up)})
    from uavmission.report.fleet import vehicle_paths, vehicle_radii

    radii = vehicle_radii(run)  # a fleet: each vehicle's own footprint radius
    paths = ([(xy, radii.get(name, float(p["radius"])))
              for name, (_, xy) in vehicle_paths(run).items()]
             or [(run.trajectory.positions, float(p["radius"]))])
    for path, radius in paths:
        if len(path) == 0:  # stopped before its first sample: the shapes alone
            continue
        for rings in footprint_union(path, radius):
            layers["footprints"].append({"kind": "polygon",
                                         "latlon": _latlon(rings[0], origin, up),
                                         "holes": [_latlon(h, origin, up) for h in rings[1:]]})
        layers["path"].append({"kind": "line", "latlon": _latlon(path, origin, up)})
    wps = _waypoints(run.path.parent if run.path.is_file() else run.path)
    if wps:
        layers["waypoints"].append({"kind": "points", "latlon": wps})
    return layers


_STYLE = {"area": ("#1f77b4", 0.05), "no-fly zones": ("#d62728", 0.35),
          "footprints": ("#2ca02c", 0.25), "path": ("#ff7f0e", 0.0),
          "waypoints": ("#9467bd", 1.0)}


def _fallback_svg(layers: dict[str, list[dict[str, Any]]], width: int = 900) -> str:
    """The layers as an SVG, lon → x and lat → y on an equirectangular scale."""
    pts = np.array([q for shapes in layers.values() for s in shapes for q in s["latlon"]])
    lat0 = float(np.mean(pts[:, 0]))
    kx = np.cos(np.radians(lat0))
    x, y = pts[:, 1] * kx, pts[:, 0]
    span = max(float(np.ptp(x)), float(np.ptp(y)), 1e-9)
    scale = (width - 40) / span
    height = int(float(np.ptp(y)) * scale) + 40

    def xy(q: list[float]) -> str:
        return f"{(q[1] * kx - x.min()) * scale + 20:.1f},{(y.max() - q[0]) * scale + 20:.1f}"

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'style="background:#fff">']
    for name, shapes in layers.items():
        colour, fill = _STYLE[name]
        out.append(f'<g data-layer="{html.escape(name)}">')
        for s in shapes:
            coords = " ".join(xy(q) for q in s["latlon"])
            if s["kind"] == "polygon":
                rings = [s["latlon"], *s.get("holes", [])]
                d = " ".join("M " + " L ".join(xy(q) for q in r) + " Z" for r in rings)
                out.append(f'<path d="{d}" fill-rule="evenodd" fill="{colour}" '
                           f'fill-opacity="{fill}" stroke="{colour}"/>')
            elif s["kind"] == "line":
                out.append(f'<polyline points="{coords}" fill="none" stroke="{colour}" '
                           'stroke-width="2"/>')
            else:
                out += [f'<circle cx="{xy(q).split(",")[0]}" cy="{xy(q).split(",")[1]}" r="3" '
                        f'fill="{colour}"/>' for q in s["latlon"]]
        out.append("</g>")
    out.append("</svg>")
    return "".join(out)


def render_map_page(run: RunLog, title: str) -> str | None:
    """The map page's HTML, or None when the run has no origin or folium is missing.

    Parameters
    ----------
    run : RunLog
        The run log.
    title : str
        The page's title.

    Returns
    -------
    str or None
    """
    if not available():
        return None
    layers = map_layers(run)
    if layers is None or not any(layers.values()):
        return None
    import folium

    o = run.origin or (0.0, 0.0, 0.0)  # map_layers had one
    fmap = folium.Map(location=[o[0], o[1]], zoom_start=19, max_zoom=22, tiles=None,
                      control_scale=True)
    fmap.get_root().header.add_child(folium.Element(f"<title>{html.escape(title)}</title>"))
    folium.TileLayer("OpenStreetMap", max_zoom=22, max_native_zoom=19).add_to(fmap)
    bounds = []
    for name, shapes in layers.items():
        if not shapes:
            continue
        colour, fill = _STYLE[name]
        group = folium.FeatureGroup(name=name)
        for s in shapes:
            bounds += s["latlon"]
            if s["kind"] == "polygon":
                rings = [s["latlon"], *s.get("holes", [])] if s.get("holes") else s["latlon"]
                folium.Polygon(rings, color=colour, weight=2, fill=True,
                               fill_color=colour, fill_opacity=fill).add_to(group)
            elif s["kind"] == "line":
                folium.PolyLine(s["latlon"], color=colour, weight=3).add_to(group)
            else:
                for i, q in enumerate(s["latlon"]):
                    folium.CircleMarker(q, radius=3, color=colour, fill=True,
                                        tooltip=f"waypoint {i}").add_to(group)
        group.add_to(fmap)
    folium.LayerControl(collapsed=False).add_to(fmap)
    if bounds:
        lat = [q[0] for q in bounds]
        lon = [q[1] for q in bounds]
        fmap.fit_bounds([[min(lat), min(lon)], [max(lat), max(lon)]])
    page = fmap.get_root().render()
    # Offline: Leaflet did not load, so show the geometry as SVG instead.
    fallback = (f'<div id="{_FALLBACK_ID}" style="display:none;font-family:sans-serif">'
                f"<h2>{html.escape(title)}</h2><p>Leaflet or the map tiles could not be "
                "loaded (no network?): the mission's geometry on a blank background.</p>"
                f"{_fallback_svg(layers)}</div>"
                "<script>window.addEventListener('load',function(){if(typeof L==='undefined')"
                f"{{document.getElementById('{_FALLBACK_ID}').style.display='block';"
                "document.querySelectorAll('.folium-map').forEach("
                "function(e){e.style.display='none';});}});"
                "</script>")
    return page.replace("</body>", fallback + "</body>", 1)


def write_map_page(run: RunLog, folder: Path, title: str, name: str = MAP_NAME
                   ) -> Path | None:
    """Write ``folder/name`` (atomically); None when no page can be made.

    Parameters
    ----------
    run : RunLog
        The run log.
    folder : pathlib.Path
        The report folder.
    title : str
        The page's title.
    name : str
        The file's name.

    Returns
    -------
    pathlib.Path or None
    """
    from uavmission.util.atomic import atomic_write_text

    page = render_map_page(run, title)
    if page is None:
        return None
    path = Path(folder) / name
    atomic_write_text(path, page)
    return path
