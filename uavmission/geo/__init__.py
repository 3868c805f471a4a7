"""Geographic mission inputs: polygons from GeoJSON / KML / QGC ``.plan`` files and lon/lat
rings, probability maps from rasters, points and a last-known-position model, all turned
into the mission's local ENU metres through its origin (:mod:`uavmission.exporters.geodesy`,
the conversions the exporters use, so every exported file goes back through the same
origin).  The readers raise :class:`GeoFileError`; :mod:`uavmission.geo.resolve` turns a
mission's geographic sections into the local forms the mission model validates.
"""

from uavmission.geo.errors import GeoFileError, require

__all__ = ["GeoFileError", "require"]
