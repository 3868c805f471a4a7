"""The geographic forms of a mission's sections (pydantic v2, unknown keys forbidden).

They are read before the mission model: :mod:`uavmission.geo.resolve` validates a
section written in one of these forms, reads its files, converts it to local ENU metres
through the origin and hands the local form (``area.polygon``, ``no_fly[i].polygon`` /
``center`` + ``radius``, ``map.components``, ``start.position``) to
:class:`uavmission.config.model.Mission`.  File paths are relative to the mission file
and must lie inside its folder (a run folder keeps a copy of them beside its mission).

.. code-block:: yaml

    origin: {lat: 47.3977, lon: 8.5456}    # optional: the area's centroid, alt 0
    area: {file: field.geojson}            # or {file: f.kml, feature: "North"} or
                                           # {lonlat: [[lon, lat], ...]}
    no_fly:
      - {file: powerline.geojson}          # every polygon in it (a .plan: its exclusions)
      - {lonlat: [[lon, lat], ...], name: mast}
    start: {lonlat: [lon, lat]}            # optional: the area's centroid
    map: {raster: risk.tif, max_components: 8}
    # map: {raster: risk.png, bounds: [west, south, east, north]}
    # map: {points: sightings.csv, radius_m: 20}
    # map: {lkp: {lat: 47.39, lon: 8.54, elapsed_min: 45, speed_kmh: {mean: 3, sd: 1}}}
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from uavmission.config import limits as lim

Lon = Annotated[float, Field(ge=-180.0, le=180.0)]
Lat = Annotated[float, Field(ge=-90.0, le=90.0)]
LonLat = tuple[Lon, Lat]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class GeoArea(_Strict):
    """``area`` from a file (GeoJSON, KML, ``.plan`` inclusion fence) or a lon/lat ring."""

    file: str | None = Field(None, description="A .geojson/.json, .kml or .plan file.")
    feature: str | int | None = Field(
        None, description="Which polygon of the file: its name or index (when it has more).")
    lonlat: list[LonLat] | None = Field(
        None, description="Vertices [[lon, lat], ...] (deg WGS84), ≥ 3.")

    @model_validator(mode="after")
    def _one(self) -> GeoArea:
        if (self.file is None) == (self.lonlat is None):
            raise ValueError("give exactly one of 'file' or 'lonlat'")
        if self.feature is not None and self.file is None:
            raise ValueError("'feature' selects a polygon of a 'file'")
        return self


class GeoNoFly(_Strict):
    """A ``no_fly`` entry from a file (every polygon; a ``.plan``'s exclusion fences) or a
    lon/lat ring."""

    file: str | None = Field(None, description="A .geojson/.json, .kml or .plan file.")
    feature: str | int | None = Field(None, description="Only this polygon (name or index).")
    lonlat: list[LonLat] | None = Field(None, description="Vertices [[lon, lat], ...].")
    name: str | None = Field(None, description="Label (default: the feature's name).")

    @model_validator(mode="after")
    def _one(self) -> GeoNoFly:
        if (self.file is None) == (self.lonlat is None):
            raise ValueError("give exactly one of 'file' or 'lonlat'")
        return self


class GeoStart(_Strict):
    """``start`` as a lon/lat position."""

    lonlat: LonLat = Field(description="Initial position [lon, lat] (deg WGS84).")
    velocity: tuple[float, float] = Field((0.0, 0.0), description="[vx, vy] (m/s).")


class Speed(_Strict):
    """A speed distribution, normal truncated at 0 (km/h)."""

    mean: Annotated[float, Field(ge=0.0, le=lim.MAX_LKP_SPEED_KMH)]
    sd: Annotated[float, Field(gt=0.0, le=lim.MAX_LKP_SPEED_KMH)]


class Lkp(_Strict):
    """A last known position: where and how long ago, and how fast the subject moves."""

    lat: Lat
    lon: Lon
    elapsed_min: Annotated[float, Field(gt=0.0, le=lim.MAX_LKP_ELAPSED_MIN)]
    speed_kmh: Speed


class GeoMap(_Strict):
    """``map`` fitted from a raster, weighted points or a last-known-position model."""

    raster: str | None = Field(None, description="GeoTIFF (.tif), or .png / .npy with bounds.")
    bounds: tuple[Lon, Lat, Lon, Lat] | None = Field(
        None, description="[west, south, east, north] (deg) of a .png / .npy raster.")
    points: str | None = Field(None, description="CSV (lon,lat[,weight][,radius_m]) or "
                               "GeoJSON points (properties weight, radius_m).")
    radius_m: Annotated[float, Field(gt=0.0, le=lim.MAX_COORDINATE)] | None = Field(
        None, description="1σ uncertainty of a point without its own radius_m (m).")
    lkp: Lkp | None = None
    max_components: Annotated[int, Field(ge=1, le=lim.MAX_FIT_COMPONENTS)] = Field(
        lim.DEFAULT_FIT_COMPONENTS, description="Cap on the fitted components (BIC picks).")
    cell_size: Annotated[float, Field(gt=0.0, le=lim.MAX_COORDINATE)] | None = Field(
        None, description="Passed on to the mission's map.cell_size.")

    @model_validator(mode="after")
    def _one(self) -> GeoMap:
        given = [k for k in ("raster", "points", "lkp") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'components', 'raster', 'points' or 'lkp'")
        if self.bounds is not None and self.raster is None:
            raise ValueError("'bounds' belongs to a 'raster'")
        if self.radius_m is not None and self.points is None:
            raise ValueError("'radius_m' belongs to 'points'")
        return self


GEO_AREA_KEYS = ("file", "lonlat")
GEO_MAP_KEYS = ("raster", "points", "lkp")


def is_geographic(data: Any) -> bool:
    """Whether a parsed mission uses any geographic form.

    Parameters
    ----------
    data : Any
        The parsed YAML document.

    Returns
    -------
    bool
    """
    if not isinstance(data, dict):
        return False
    area, start, mp = data.get("area"), data.get("start"), data.get("map")
    no_fly = data.get("no_fly") if isinstance(data.get("no_fly"), list) else []
    return bool(
        (isinstance(area, dict) and any(k in area for k in GEO_AREA_KEYS))
        or any(isinstance(z, dict) and any(k in z for k in GEO_AREA_KEYS) for z in no_fly)
        or (isinstance(mp, dict) and any(k in mp for k in GEO_MAP_KEYS))
        or (isinstance(start, dict) and "lonlat" in start)
    )
