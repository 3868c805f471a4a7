"""Use case: write a complete mission file from geographic inputs (``mission new``).

The area (GeoJSON, KML or a ``.plan``'s inclusion fence), the no-fly zones and the map
(a raster, weighted points or a last-known-position model) are read and resolved exactly
as the loader does (:func:`uavmission.geo.resolve.resolve_geo`); the file written holds
the result in local metres — the origin, the area's and the zones' vertices, the fitted
components — with the source files and the fit's quality in comments, so it is
self-contained: ``validate`` accepts it and ``plan`` runs it as is, wherever it is copied.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.config import limits as lim
from uavmission.config.loader import LoadedMission, load_mission_text
from uavmission.core import geometry
from uavmission.errors import InputError, Problem
from uavmission.geo.mapfit import MapFit, draw_fit
from uavmission.geo.rasters import RASTER_SUFFIXES
from uavmission.geo.resolve import GeoResolution, resolve_geo
from uavmission.util.atomic import atomic_write_text

CLI = "command line"
_OPTION = {"area": "--area", "no_fly": "--no-fly", "map": "--map", "origin": "--area",
           "start": "--area"}


@dataclass(frozen=True)
class NewMission:
    """What ``mission new`` wrote.

    Parameters
    ----------
    path : pathlib.Path
        The mission file.
    loaded : LoadedMission
        The file read back and validated.
    geo : GeoResolution
        Where each part came from (area size, the fit and its quality).
    figure : pathlib.Path or None
        The PNG of the map's input beside its fit (None without a fitted map).
    """

    path: Path
    loaded: LoadedMission
    geo: GeoResolution
    figure: Path | None


# The attractor gate a written mission sets (planner.attractor.threshold; our choice,
# measured on the bundled L field and lost-person search, docs/benchmarks.md).
FIELD_ATTRACTOR_THRESHOLD = 5.0

def _problems_for_cli(problems: list[Problem]) -> InputError:
    out = []
    for p in problems:
        option = _OPTION.get(p.path.split(".")[0].split("[")[0], p.path)
        if p.path.startswith("map.lkp"):
            option = "--lkp"
        out.append(Problem(CLI, p.message, option))
    return InputError(out)


def _num(x: float) -> str:
    return f"{float(x):.10g}"


def _xy(p: Sequence[float]) -> str:
    return f"[{_num(p[0])}, {_num(p[1])}]"


def _start(area: np.ndarray, zones: list[dict[str, Any]]) -> np.ndarray:
    """The point inside the area and outside every zone nearest the area's centroid."""
    x, y = area[:, 0], area[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    c = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (3.0 * cross.sum())
    lo, hi = area.min(axis=0), area.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 81), np.linspace(lo[1], hi[1], 81))
    cand = np.vstack([c, np.stack([gx.ravel(), gy.ravel()], axis=1)])
    ok = geometry.points_in_polygon(cand, area)
    # Keep a margin of 1 % of the area's size from the edges and zones.
    margin = 0.01 * float(np.max(hi - lo))
    ok &= geometry.distance_to_polygon_boundary(cand, area) > margin
    for z in zones:
        if "polygon" in z:
            poly = np.asarray(z["polygon"], float)
            ok &= ~geometry.points_in_polygon(cand, poly)
            ok &= geometry.distance_to_polygon_boundary(cand, poly) > margin
        else:
            ok &= np.hypot(*(cand - np.asarray(z["center"])).T) > z["radius"] + margin
    if not np.any(ok):
        raise InputError(Problem(CLI, "no start position: the no-fly zones cover the whole "
                                      "area", "--no-fly"))
    good = cand[ok]
    return good[int(np.argmin(np.hypot(*(good - c).T)))]


def _area_moments(area: np.ndarray, holes: Sequence[np.ndarray] = ()
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of the uniform density over a polygon minus its holes (on a
    fine grid)."""
    lo, hi = area.min(axis=0), area.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 200), np.linspace(lo[1], hi[1], 200))
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    keep = geometry.points_in_polygon(pts, area)
    for hole in holes:
        keep &= ~geometry.points_in_polygon(pts, hole)
    pts = pts[keep]
    return pts.mean(axis=0), np.cov(pts.T)


def _yaml(name: str, geo: GeoResolution, data: dict[str, Any], sources: dict[str, str],
          radius: float, max_speed: float, max_accel: float, altitude: float,
          duration: float, sample_time: float, cell_size: float | None) -> str:
    o = geo.origin
    area = data["area"]["polygon"]
    fit = geo.map_fit
    lines = [
        "# Written by `uavmission mission new` from geographic inputs; every coordinate is",
        "# local ENU metres around `origin` (WGS84), so exports go back through it.",
        f"#   area:   {sources['area']}",
        *[f"#   no-fly: {s}" for s in sources.get("no_fly", [])],
        f"#   map:    {sources.get('map', 'none given: one component with the area’s moments')}",
        f"name: {name}",
        "description: >",
        f"  Generated from {sources['area']}"
        + (f" with the map from {sources['map']}." if "map" in sources else "."),
        "vehicle:",
        f"  max_speed: {_num(max_speed)}      # m/s",
        f"  max_accel: {_num(max_accel)}      # m/s²",
        f"  altitude: {_num(altitude)}       # m above home",
        "sensor:",
        f"  footprint_radius: {_num(radius)}   # m",
        "start:",
        f"  position: {_xy(data['start']['position'])}   # m, inside the area, clear of "
        "every zone",
        "origin:" + ("   # the area's centroid" if geo.origin_chosen else ""),
        f"  lat: {o.lat:.8f}",
        f"  lon: {o.lon:.8f}",
        f"  alt: {_num(o.alt)}   # m AMSL: set the home altitude for absolute-altitude exports",
        "area:",
    ]
    if geo.area is not None:
        shape = "convex" if geo.area.convex else "non-convex"
        if geo.area.holes:
            shape += f", {geo.area.holes} hole(s)"
        lines.append(f"  # from {geo.area.file} ({geo.area.feature}): {geo.area.area_m2:,.0f} "
                     f"m² ({geo.area.area_m2 / 1e4:.4g} ha, holes removed), {shape}")
    lines.append("  polygon:   # m")
    lines += [f"    - {_xy(p)}" for p in area]
    holes = data["area"].get("holes") or []
    if holes:
        lines.append("  holes:   # m, never flown over")
        for ring in holes:
            lines.append(f"    - - {_xy(ring[0])}")
            lines += [f"      - {_xy(p)}" for p in ring[1:]]
    zones = data.get("no_fly") or []
    if zones:
        lines.append("no_fly:")
        for z in zones:
            lines.append(f"  - name: {_quote(z['name'])}")
            if "polygon" in z:
                lines.append("    polygon:   # m")
                lines += [f"      - {_xy(p)}" for p in z["polygon"]]
            else:
                lines += [f"    center: {_xy(z['center'])}   # m",
                          f"    radius: {_num(z['radius'])}   # m"]
    lines.append("map:")
    if fit is not None:
        q = fit.quality
        lines += [
            f"  # Fitted by weighted EM to {fit.source}: {fit.n_components} component(s)",
            f"  # chosen by BIC (cap {fit.max_components}); L1 distance input/fit {q.l1:.3f},",
            f"  # mass of the fit outside the area {q.mass_outside:.1%}, input mass outside "
            f"the area {q.clipped:.1%}.",
        ]
    if cell_size is not None:
        lines.append(f"  cell_size: {_num(cell_size)}   # m, coarser than r/10 to keep the "
                     "coverage grid within its limit")
    lines.append("  components:")
    for c in data["map"]["components"]:
        cov = c["covariance"]
        lines += [f"    - weight: {_num(c['weight'])}",
                  f"      mean: {_xy(c['mean'])}   # m",
                  f"      covariance: [{_xy(cov[0])}, {_xy(cov[1])}]   # m²"]
    lines += [
        "planner:",
        "  kind: mpc",
        f"  sample_time: {_num(sample_time)}   # s",
        "  horizon: 15        # steps",
        f"  duration: {_num(duration)}   # s",
        "  attractor:",
        "    # Keep the pull toward uncovered mass beyond the horizon on (the default 0.3",
        "    # engages it only once the plan gains little): on a field many footprints",
        "    # wide the horizon sees little of the map, and with 0.3 the MPC circled its",
        "    # first peak (docs/benchmarks.md, the L-shaped field).",
        f"    threshold: {_num(FIELD_ATTRACTOR_THRESHOLD)}",
        "",
    ]
    return "\n".join(lines)


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def new_mission(
    area: Path,
    output: Path,
    *,
    no_fly: Sequence[Path] = (),
    map_source: Path | None = None,
    map_bounds: tuple[float, float, float, float] | None = None,
    point_radius: float = 25.0,
    lkp: tuple[float, float] | None = None,
    elapsed_min: float | None = None,
    lkp_speed_kmh: tuple[float, float] | None = None,
    max_components: int = lim.DEFAULT_FIT_COMPONENTS,
    radius: float = 10.0,
    max_speed: float = 5.0,
    max_accel: float = 3.0,
    altitude: float = 30.0,
    duration: float = 300.0,
    name: str | None = None,
    force: bool = False,
) -> NewMission:
    """Read the inputs, fit the map, write and check the mission file (and the map's PNG).

    Parameters
    ----------
    area : pathlib.Path
        The area: a GeoJSON / KML file with one polygon, or a ``.plan`` (its inclusion
        fence).
    output : pathlib.Path
        The mission file to write.
    no_fly : sequence of pathlib.Path
        Files whose polygons (a ``.plan``: exclusion fences) are no-fly zones.
    map_source : pathlib.Path or None
        A raster (``.tif``, or ``.png`` / ``.npy`` with ``map_bounds``) or points
        (``.csv``, ``.geojson``).
    map_bounds : tuple of float or None
        [west, south, east, north] (deg) of a PNG / ``.npy`` raster.
    point_radius : float
        1σ radius (m) of a point without its own ``radius_m``.
    lkp : tuple of float or None
        A last known position (lat, lon) (deg), with ``elapsed_min`` and ``lkp_speed_kmh``.
    elapsed_min : float or None
        Minutes since the subject was last seen.
    lkp_speed_kmh : tuple of float or None
        The subject's speed, mean and standard deviation (km/h).
    max_components : int
        Cap on the fitted components.
    radius : float
        Sensor footprint radius r (m).
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    altitude : float
        Flight altitude above home (m).
    duration : float
        Mission duration T (s).
    name : str or None
        The mission's name (default: from the area file's name).
    force : bool
        Overwrite an existing ``output``.

    Returns
    -------
    NewMission

    Raises
    ------
    InputError
        A bad input file or option (one line each, naming the option, file and feature),
        or an existing ``output`` without ``force``.
    OSError
        When the file cannot be written.
    """
    if output.exists() and not force:
        raise InputError(Problem(str(output), "exists already; give --force to replace it",
                                 "-o"))
    if (map_source is not None) and (lkp is not None):
        raise InputError(Problem(CLI, "give either --map or --lkp, not both", "--lkp"))
    data: dict[str, Any] = {"area": {"file": str(area)},
                            "no_fly": [{"file": str(p)} for p in no_fly]}
    sources = {"area": str(area), "no_fly": [str(p) for p in no_fly]}
    if map_source is not None:
        key = "raster" if map_source.suffix.lower() in RASTER_SUFFIXES else "points"
        spec: dict[str, Any] = {key: str(map_source), "max_components": max_components}
        if key == "raster" and map_bounds is not None:
            spec["bounds"] = list(map_bounds)
        if key == "points":
            spec["radius_m"] = point_radius
        data["map"] = spec
        sources["map"] = str(map_source)
    elif lkp is not None:
        if elapsed_min is None or lkp_speed_kmh is None:
            raise InputError(Problem(CLI, "--lkp needs --elapsed MIN and --lkp-speed KMH",
                                     "--lkp"))
        data["map"] = {"lkp": {"lat": lkp[0], "lon": lkp[1], "elapsed_min": elapsed_min,
                               "speed_kmh": {"mean": lkp_speed_kmh[0],
                                             "sd": lkp_speed_kmh[1]}},
                       "max_components": max_components}
        sources["map"] = (f"last known position {lkp[0]:g}, {lkp[1]:g}, {elapsed_min:g} min "
                          f"ago, {lkp_speed_kmh[0]:g} ± {lkp_speed_kmh[1]:g} km/h")
    local, geo, problems = resolve_geo(data, file=CLI, base=Path.cwd(), lines={},
                                       allow_any=True)
    if problems:
        raise _problems_for_cli(problems)
    assert geo is not None
    area_xy = np.asarray(local["area"]["polygon"], dtype=float)
    holes = [{"polygon": h} for h in local["area"].get("holes", [])]
    if "map" not in local:
        mean, cov = _area_moments(area_xy, [np.asarray(h["polygon"], float) for h in holes])
        local["map"] = {"components": [{"weight": 1.0, "mean": mean.tolist(),
                                        "covariance": cov.tolist()}]}
    local["start"] = {"position": np.round(_start(area_xy, local["no_fly"] + holes), 3).tolist()}
    sample_time = max(lim.MIN_SAMPLE_TIME, min(0.25, float(f"{radius / (2 * max_speed):.3g}")))
    lo, hi = area_xy.min(axis=0) - radius, area_xy.max(axis=0) + radius
    cells = float(np.prod(hi - lo)) / (radius / lim.DEFAULT_CELLS_PER_RADIUS) ** 2
    budget = 0.5 * lim.DEFAULT_LIMITS.max_grid_cells
    cell_size = (float(f"{math.sqrt(float(np.prod(hi - lo)) / budget):.3g}")
                 if cells > budget else None)
    text = _yaml(name or area.stem.replace("_", " ").replace("-", " "), geo, local, sources,
                 radius, max_speed, max_accel, altitude, duration, sample_time, cell_size)
    loaded = load_mission_text(text, file=str(output), path=output)
    atomic_write_text(output, text)
    figure = None
    if geo.map_fit is not None:
        figure = draw_fit(geo.map_fit, output.with_suffix(".map.png"), area_xy,
                          [np.asarray(z["polygon"]) for z in local["no_fly"] if "polygon" in z])
    return NewMission(output, loaded, geo, figure)


__all__ = ["MapFit", "NewMission", "new_mission"]
