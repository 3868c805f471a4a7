"""A mission's geographic sections turned into the local forms the mission model reads.

:func:`resolve_geo` is called by the loader on the parsed YAML before validation: it
validates each section written in a geographic form (:mod:`uavmission.config.geo`),
reads the files it names (relative to the mission file, inside its folder), converts
every coordinate to local ENU metres through the origin — the mission's ``origin`` or,
when it has none, the area's centroid at altitude 0, written back into the data — and
returns the local data with a :class:`GeoResolution` saying where each part came from.
Every problem is one :class:`~uavmission.errors.Problem` naming the mission file, the
field, the geographic file, the feature and what is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from uavmission.config import limits as lim
from uavmission.config.geo import (
    GEO_AREA_KEYS,
    GEO_MAP_KEYS,
    GeoArea,
    GeoMap,
    GeoNoFly,
    GeoStart,
    is_geographic,
)
from uavmission.core import geometry
from uavmission.errors import Problem
from uavmission.geo.errors import GeoFileError
from uavmission.geo.frame import GeoOrigin, centroid_origin, to_local
from uavmission.geo.mapfit import MapFit, components_data, fit_map
from uavmission.geo.vector import GeoShape, check_lonlat, check_valid, read_shapes

Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class AreaSource:
    """Where the area came from and how large it is.

    Parameters
    ----------
    file : str or None
        The file as written (None for an inline ``lonlat`` ring).
    feature : str
        Which polygon of it.
    area_m2 : float
        Its area (m²), holes removed.
    holes : int
        How many holes (inner rings) it has.
    convex : bool
        Whether its outer ring is convex.
    """

    file: str | None
    feature: str
    area_m2: float
    holes: int = 0
    convex: bool = True


@dataclass(frozen=True)
class GeoResolution:
    """What the geographic sections resolved to.

    Parameters
    ----------
    origin : GeoOrigin
        The local frame's origin.
    origin_chosen : bool
        True when it is the area's centroid (the mission gave none).
    area : AreaSource or None
        The area's source, if geographic.
    no_fly : tuple of str
        One line per zone read from a file or ring.
    map_fit : MapFit or None
        The fitted map, if the map was a raster, points or a LKP.
    sources : tuple of pathlib.Path
        Every file read, relative to the mission's folder (a run folder copies them).
    """

    origin: GeoOrigin
    origin_chosen: bool
    area: AreaSource | None = None
    no_fly: tuple[str, ...] = ()
    map_fit: MapFit | None = None
    sources: tuple[Path, ...] = field(default_factory=tuple)


class _FailError(Exception):
    def __init__(self, problems: list[Problem]):
        self.problems = problems


def _fmt_loc(loc: Loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


class _Resolver:
    def __init__(self, file: str, base: Path, lines: dict[Loc, int], allow_any: bool):
        self.file = file
        self.base = base
        self.root = base.resolve()
        self.lines = lines
        self.allow_any = allow_any
        self.sources: list[Path] = []

    def line(self, loc: Loc) -> int | None:
        for n in range(len(loc), -1, -1):
            if loc[:n] in self.lines:
                return self.lines[loc[:n]]
        return None

    def problem(self, loc: Loc, message: str) -> Problem:
        return Problem(self.file, message, _fmt_loc(loc), self.line(loc))

    def fail(self, loc: Loc, message: str) -> _FailError:
        return _FailError([self.problem(loc, message)])

    def spec(self, model: type[BaseModel], value: Any, loc: Loc) -> Any:
        try:
            return model.model_validate(value)
        except ValidationError as exc:
            out = []
            for err in exc.errors():
                where = (*loc, *err["loc"])
                if err["type"] == "extra_forbidden":
                    names = ", ".join(model.model_fields)
                    msg = f"unknown key '{err['loc'][-1]}' (expected one of: {names})"
                elif err["type"] == "missing":
                    msg = "missing required field"
                else:
                    msg = str(err["msg"]).removeprefix("Value error, ")
                out.append(self.problem(where, msg))
            raise _FailError(out) from None

    def path(self, name: str, loc: Loc) -> Path:
        given = Path(name).expanduser()
        path = (given if given.is_absolute() else self.base / given).resolve()
        if not self.allow_any and not path.is_relative_to(self.root):
            raise self.fail(loc, f"{name!r} lies outside the mission's folder; copy it next "
                                 "to the mission (a run folder keeps a copy of it there)")
        if path.is_relative_to(self.root):
            rel = path.relative_to(self.root)
            if rel not in self.sources:
                self.sources.append(rel)
        return path

    def shapes(self, name: str, loc: Loc) -> list[GeoShape]:
        try:
            return read_shapes(self.path(name, loc), name)
        except GeoFileError as exc:
            raise self.fail(loc, exc.text()) from None

    def local_ring(self, ring: np.ndarray, origin: GeoOrigin, loc: Loc, what: str
                   ) -> np.ndarray:
        xy = to_local(ring, origin)
        far = float(np.max(np.hypot(xy[:, 0], xy[:, 1])))
        if far > lim.MAX_GEO_DISTANCE:
            swapped = to_local(ring[:, ::-1], origin) if np.all(np.abs(ring[:, 0]) <= 90) \
                else None
            hint = ""
            if swapped is not None and float(np.max(np.hypot(*swapped.T))) <= \
                    lim.MAX_GEO_DISTANCE:
                hint = "; longitude and latitude look swapped"
            raise self.fail(loc, f"{what} lies {far / 1000:.0f} km from the origin, farther "
                                 f"than the limit of {lim.MAX_GEO_DISTANCE / 1000:g} km{hint}")
        area_km2 = abs(float(geometry.polygon_signed_area(xy))) / 1e6
        if area_km2 > lim.MAX_GEO_AREA_KM2:
            raise self.fail(loc, f"{what} covers {area_km2:.4g} km², more than the limit of "
                                 f"{lim.MAX_GEO_AREA_KM2:g} km²")
        return xy


def _pick(shapes: list[GeoShape], feature: str | int | None, name: str
          ) -> tuple[list[GeoShape], str | None]:
    if feature is None:
        return shapes, None
    if isinstance(feature, int):
        if 0 <= feature < len(shapes):
            return [shapes[feature]], None
        return [], f"{name}: has {len(shapes)} polygon(s); no feature index {feature}"
    found = [s for s in shapes if s.name == feature]
    if not found:
        names = ", ".join(repr(s.name) for s in shapes if s.name) or "none has a name"
        return [], f"{name}: no polygon named {feature!r} ({names})"
    return found, None


def _xy_list(xy: np.ndarray) -> list[list[float]]:
    return [[float(f"{x:.6f}"), float(f"{y:.6f}")] for x, y in xy]


def resolve_geo(data: dict[str, Any], *, file: str, base: Path, lines: dict[Loc, int],
                allow_any: bool = False) -> tuple[dict[str, Any], GeoResolution | None,
                                                  list[Problem]]:
    """The mission data with every geographic section in its local form.

    Parameters
    ----------
    data : dict
        The parsed mission (not modified).
    file : str
        The mission file's name for problems.
    base : pathlib.Path
        The mission's folder (relative paths start here).
    lines : dict
        Line of each YAML node by location, for problems.
    allow_any : bool
        Accept files outside ``base`` (``mission new`` reads what the user named).

    Returns
    -------
    tuple of (dict, GeoResolution or None, list of Problem)
        The local data, what it came from (None when nothing was geographic), and the
        problems (when any, the data is not to be validated further).
    """
    if not is_geographic(data):
        return data, None, []
    r = _Resolver(file, base, lines, allow_any)
    out = dict(data)
    try:
        return _resolve(r, out)
    except _FailError as fail:
        return data, None, fail.problems


def _resolve(r: _Resolver, out: dict[str, Any]) -> tuple[dict[str, Any], GeoResolution,
                                                          list[Problem]]:
    from uavmission.config.model import Origin

    origin: GeoOrigin | None = None
    if out.get("origin") is not None:
        o = r.spec(Origin, out["origin"], ("origin",))
        origin = GeoOrigin(o.lat, o.lon, o.alt)
    chosen = False
    area_src: AreaSource | None = None
    area_xy: np.ndarray | None = None
    area = out.get("area")
    if isinstance(area, dict) and any(k in area for k in GEO_AREA_KEYS):
        spec = r.spec(GeoArea, area, ("area",))
        loc: Loc = ("area", "file") if spec.file else ("area", "lonlat")
        if spec.file is not None:
            shapes = r.shapes(spec.file, loc)
            if shapes[0].inclusion is not None:  # a .plan: its inclusion fences
                shapes = [s for s in shapes if s.inclusion]
                if not shapes:
                    raise r.fail(loc, f"{spec.file}: the .plan's geoFence has no inclusion "
                                      "polygon or circle")
            shapes, why = _pick(shapes, spec.feature, spec.file)
            if why:
                raise r.fail(("area", "feature"), why)
            if len(shapes) > 1:
                listed = ", ".join(s.label for s in shapes[:4]) + (" ..." if len(shapes) > 4
                                                                   else "")
                raise r.fail(loc, f"{spec.file}: has {len(shapes)} polygons ({listed}); one "
                                  "area is one polygon — select it with area.feature (name "
                                  "or index), or make the others no-fly zones")
            shape = shapes[0]
            what = f"area from {spec.file} ({shape.label})"
        else:
            ring = np.asarray(spec.lonlat, dtype=float)
            shape = GeoShape("area.lonlat", None, ring)
            try:
                check_lonlat(ring, r.file, "area.lonlat")
                check_valid(shape, "area.lonlat")
            except GeoFileError as exc:
                raise r.fail(loc, exc.message) from None
            what = "area from area.lonlat"
        if shape.circle is not None:
            lon, lat, radius = shape.circle
            ring = None
            if origin is None:
                origin, chosen = GeoOrigin(round(lat, 8), round(lon, 8), 0.0), True
            centre = to_local(np.array([[lon, lat]]), origin)[0]
            area_xy = geometry.circle_polygon(centre, radius, 64)
            holes_xy = []
        else:
            if origin is None:
                assert shape.exterior is not None
                origin, chosen = centroid_origin(shape.exterior), True
            assert shape.exterior is not None
            area_xy = r.local_ring(shape.exterior, origin, loc, what)
            holes_xy = [r.local_ring(h, origin, loc, f"{what} hole {k}")
                        for k, h in enumerate(shape.holes)]
        area_m2 = abs(float(geometry.polygon_signed_area(area_xy))) - sum(
            abs(float(geometry.polygon_signed_area(h))) for h in holes_xy)
        area_src = AreaSource(spec.file, shape.label, area_m2, len(holes_xy),
                              bool(geometry.is_convex(geometry.ensure_ccw(area_xy))))
        out["area"] = {"polygon": _xy_list(area_xy)}
        if holes_xy:
            out["area"]["holes"] = [_xy_list(h) for h in holes_xy]
    elif isinstance(area, dict):
        try:
            if "box" in area and isinstance(area["box"], dict):
                b = area["box"]
                area_xy = geometry.box_polygon(*b["min"], *b["max"])
            elif "polygon" in area:
                area_xy = np.asarray(area["polygon"], dtype=float)
        except (TypeError, ValueError, KeyError):
            area_xy = None  # the model reports it
    if origin is None:
        raise r.fail(("origin",), "a mission with geographic inputs needs an 'origin' (or a "
                                  "geographic area, whose centroid becomes the origin)")
    if chosen:
        out["origin"] = {"lat": origin.lat, "lon": origin.lon, "alt": origin.alt}
    no_fly_lines: list[str] = []
    zones = out.get("no_fly")
    if isinstance(zones, list):
        new: list[Any] = list(zones)
        extra: list[Any] = []
        for i, zone in enumerate(zones):
            if not (isinstance(zone, dict) and any(k in zone for k in GEO_AREA_KEYS)):
                continue
            spec = r.spec(GeoNoFly, zone, ("no_fly", i))
            made = _no_fly(r, spec, origin, i, no_fly_lines)
            new[i] = made[0]
            extra += made[1:]
        out["no_fly"] = new + extra
        if len(out["no_fly"]) > lim.MAX_NO_FLY_ZONES:
            raise r.fail(("no_fly",), f"{len(out['no_fly'])} zones after reading the files, "
                                      f"more than the limit of {lim.MAX_NO_FLY_ZONES}")
    start = out.get("start")
    if isinstance(start, dict) and "lonlat" in start:
        s = r.spec(GeoStart, start, ("start",))
        pos = to_local(np.array([s.lonlat]), origin)[0]
        out["start"] = {"position": [float(f"{pos[0]:.6f}"), float(f"{pos[1]:.6f}")],
                        "velocity": list(s.velocity)}
    elif start is None and area_src is not None and area_xy is not None:
        c = _centroid(area_xy)
        out["start"] = {"position": [float(f"{c[0]:.6f}"), float(f"{c[1]:.6f}")]}
    fit: MapFit | None = None
    mp = out.get("map")
    if isinstance(mp, dict) and any(k in mp for k in GEO_MAP_KEYS):
        if "components" in mp:
            raise r.fail(("map",), "give exactly one of 'components', 'raster', 'points' or "
                                   "'lkp'")
        spec_map = r.spec(GeoMap, mp, ("map",))
        key = next(k for k in GEO_MAP_KEYS if getattr(spec_map, k) is not None)
        loc = ("map", key)
        if key != "lkp":
            r.path(getattr(spec_map, key), loc)  # the folder rule, and the copy
        try:
            fit = fit_map(spec_map, origin, area_xy, r.base)
        except GeoFileError as exc:
            raise r.fail(loc, exc.text()) from None
        new_map: dict[str, Any] = {"components": components_data(fit.mixture)}
        if spec_map.cell_size is not None:
            new_map["cell_size"] = spec_map.cell_size
        out["map"] = new_map
    res = GeoResolution(origin, chosen, area_src, tuple(no_fly_lines), fit, tuple(r.sources))
    return out, res, []


def _centroid(xy: np.ndarray) -> np.ndarray:
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = cross.sum() / 2.0
    if abs(a) <= 0:
        return xy.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * a)


def _no_fly(r: _Resolver, spec: GeoNoFly, origin: GeoOrigin, i: int, lines: list[str]
            ) -> list[dict[str, Any]]:
    loc: Loc = ("no_fly", i, "file") if spec.file else ("no_fly", i, "lonlat")
    if spec.file is not None:
        shapes = r.shapes(spec.file, loc)
        if shapes[0].inclusion is not None or any(s.inclusion is not None for s in shapes):
            shapes = [s for s in shapes if s.inclusion is False]
            if not shapes:
                raise r.fail(loc, f"{spec.file}: the .plan's geoFence has no exclusion "
                                  "polygon or circle")
        shapes, why = _pick(shapes, spec.feature, spec.file)
        if why:
            raise r.fail(("no_fly", i, "feature"), why)
        source = spec.file
    else:
        ring = np.asarray(spec.lonlat, dtype=float)
        shape = GeoShape(f"no_fly[{i}].lonlat", None, ring)
        try:
            check_valid(shape, "lonlat")
        except GeoFileError as exc:
            raise r.fail(loc, exc.message) from None
        shapes, source = [shape], "lonlat"
    out: list[dict[str, Any]] = []
    for k, shape in enumerate(shapes):
        default = shape.name or f"{Path(source).name} {shape.label}"
        name = spec.name if spec.name and len(shapes) == 1 else (
            f"{spec.name} {k}" if spec.name else default)
        what = f"no-fly zone from {source} ({shape.label})"
        if shape.circle is not None:
            lon, lat, radius = shape.circle
            c = to_local(np.array([[lon, lat]]), origin)[0]
            if math.hypot(*c) > lim.MAX_GEO_DISTANCE:
                raise r.fail(loc, f"{what} lies {math.hypot(*c) / 1000:.0f} km from the "
                                  f"origin, farther than the limit of "
                                  f"{lim.MAX_GEO_DISTANCE / 1000:g} km")
            out.append({"name": name, "center": [float(c[0]), float(c[1])],
                        "radius": float(radius)})
            lines.append(f"{name}: circle r = {radius:g} m from {source}")
            continue
        if shape.holes:
            raise r.fail(loc, f"{what} has holes; a no-fly zone is one ring (the holes would "
                              "be flyable islands)")
        assert shape.exterior is not None
        xy = r.local_ring(shape.exterior, origin, loc, what)
        out.append({"name": name, "polygon": _xy_list(xy)})
        lines.append(f"{name}: {len(xy)} vertices, "
                     f"{abs(geometry.polygon_signed_area(xy)):.0f} m² from {source}")
    return out
