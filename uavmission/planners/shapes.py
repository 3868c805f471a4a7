"""True shapes for the planners: navigation-margin offsets, convex decomposition of the
obstacles and the free space, with Shapely (a component, so ``core/`` stays numpy only).

- **Offsets** (:func:`offset_shapes`): the area shrinks and every hole and no-fly polygon
  grows by the margin m with Shapely's ``buffer`` and *round* joins.  A mitred join is
  exact for a convex area moved inward, but at a reflex corner of a non-convex area
  (the inside corner of an L) its sharp corner comes nearer than m to the corner, so it is
  not conservative; the round join is the exact Minkowski offset.  Shapely draws each arc
  with ``QUAD_SEGS`` chords per quarter turn and the chords lie inside the arc, so the
  buffer distance is m / cos(π / (4 · QUAD_SEGS)) (+0.5 % for 8): every chord is then at
  least m from the shape.
- **Convex pieces** (:func:`convex_pieces`): a polygon (non-convex allowed) is
  triangulated (``shapely.constrained_delaunay_triangles``) and adjacent pieces are merged
  while their union stays convex (Hertel–Mehlhorn), which leaves at most four times the
  optimal number of pieces.
- **Obstacles of the MPC** (:func:`obstacle_pieces`): the holes, the no-fly polygons and
  the pockets of a non-convex area (its convex hull minus the area), each as convex
  pieces; with the hull's half-planes these describe the free space exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from uavmission.core.geometry import ensure_ccw, is_convex

QUAD_SEGS = 8
# Relative tolerance of the convexity test of a merged piece (area of its hull vs its own).
_CONVEX_RTOL = 1e-9


def _shapely() -> Any:
    try:
        import shapely
    except ImportError as exc:  # pragma: no cover - shapely is a dependency
        raise RuntimeError("non-convex areas, holes and no-fly polygons need shapely "
                           "(pip install shapely)") from exc
    return shapely


def _ring(geom: Any) -> np.ndarray:
    """A polygon's exterior as a counter-clockwise (V, 2) array without the closing
    vertex, collinear vertices dropped."""
    shapely = _shapely()
    geom = shapely.remove_repeated_points(shapely.simplify(geom, 0.0))
    xy = np.asarray(geom.exterior.coords, dtype=float)[:-1]
    return ensure_ccw(xy)


def _polygons(geom: Any) -> list[Any]:
    """The polygons of a (Multi)Polygon or GeometryCollection, empty ones dropped."""
    shapely = _shapely()
    if geom.is_empty:
        return []
    if isinstance(geom, shapely.Polygon):
        return [geom]
    return [g for part in getattr(geom, "geoms", []) for g in _polygons(part)]


def buffer_distance(margin: float) -> float:
    """The buffer distance whose round-join chords stay ≥ ``margin`` from the shape.

    Parameters
    ----------
    margin : float
        The wanted clearance (m).

    Returns
    -------
    float
        ``margin / cos(π / (4 · QUAD_SEGS))``.
    """
    return float(margin) / math.cos(math.pi / (4 * QUAD_SEGS))


def offset_shapes(area: np.ndarray | None, holes: Sequence[np.ndarray],
                  polygons: Sequence[np.ndarray], margin: float
                  ) -> tuple[np.ndarray | None, tuple[np.ndarray, ...], tuple[np.ndarray, ...],
                             str | None]:
    """The area shrunk, its holes and the no-fly polygons grown by ``margin``.

    Parameters
    ----------
    area : numpy.ndarray or None
        (V, 2) outer ring.
    holes : sequence of numpy.ndarray
        The area's holes.
    polygons : sequence of numpy.ndarray
        No-fly polygons.
    margin : float
        The margin (m), > 0.

    Returns
    -------
    tuple
        ``(area, holes, polygons, problem)``: the shrunk area (a grown hole that reaches
        the boundary becomes a dent of it), the grown holes left inside, the grown
        polygons, and None — or, when the margin empties or splits the area, the area
        None and the problem in words.
    """
    shapely = _shapely()
    dist = buffer_distance(margin)
    grown = tuple(_ring(shapely.Polygon(p).buffer(dist, quad_segs=QUAD_SEGS))
                  for p in polygons)
    if area is None:
        return None, (), grown, None
    free = shapely.Polygon(area, [np.asarray(h) for h in holes]).buffer(
        -dist, quad_segs=QUAD_SEGS)
    parts = _polygons(free)
    if not parts:
        return None, (), grown, "leaves nothing of the area"
    if len(parts) > 1:
        big = sorted((p.area for p in parts), reverse=True)
        return None, (), grown, (f"splits the area into {len(parts)} parts "
                                 f"({', '.join(f'{a:.0f}' for a in big[:4])} m²)")
    poly = shapely.Polygon(parts[0].exterior)
    inner = tuple(_ring(shapely.Polygon(r)) for r in parts[0].interiors)
    return _ring(poly), inner, grown, None


def convex_pieces(vertices: np.ndarray) -> list[np.ndarray]:
    """A simple polygon as convex pieces (Hertel–Mehlhorn merge of a constrained
    Delaunay triangulation); a convex polygon is its own piece.

    Parameters
    ----------
    vertices : numpy.ndarray
        (V, 2) simple polygon.

    Returns
    -------
    list of numpy.ndarray
        Counter-clockwise convex pieces whose union is the polygon.
    """
    v = ensure_ccw(np.asarray(vertices, dtype=float))
    if is_convex(v):
        return [v]
    shapely = _shapely()
    return [_ring(p) for p in _merge(_polygons(
        shapely.constrained_delaunay_triangles(shapely.Polygon(v))))]


def _merge(pieces: list[Any]) -> list[Any]:
    shapely = _shapely()
    pieces = list(pieces)
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                a, b = pieces[i], pieces[j]
                if a.intersection(b).length <= 0.0:
                    continue
                u = shapely.union(a, b)
                if not isinstance(u, shapely.Polygon) or u.interiors:
                    continue
                if u.convex_hull.area - u.area <= _CONVEX_RTOL * u.area:
                    pieces[i] = u
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def pockets(area: np.ndarray) -> list[np.ndarray]:
    """The pockets of a non-convex area: its convex hull minus the area.

    Parameters
    ----------
    area : numpy.ndarray
        (V, 2) simple polygon.

    Returns
    -------
    list of numpy.ndarray
        The pockets' rings (empty for a convex area).
    """
    v = ensure_ccw(np.asarray(area, dtype=float))
    if is_convex(v):
        return []
    shapely = _shapely()
    poly = shapely.Polygon(v)
    rest = poly.convex_hull.difference(poly)
    return [_ring(p) for p in _polygons(rest) if p.area > 1e-9 * poly.area]


def obstacle_pieces(area: np.ndarray | None, holes: Sequence[np.ndarray],
                    polygons: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Every region a planner keeping to the area's convex hull must stay out of, as
    convex pieces: the area's pockets, its holes and the no-fly polygons.

    Parameters
    ----------
    area : numpy.ndarray or None
        (V, 2) outer ring.
    holes : sequence of numpy.ndarray
        The area's holes.
    polygons : sequence of numpy.ndarray
        No-fly polygons.

    Returns
    -------
    list of numpy.ndarray
        Convex counter-clockwise pieces.
    """
    rings = ([] if area is None else pockets(area)) + list(holes) + list(polygons)
    return [piece for ring in rings for piece in convex_pieces(ring)]


def free_space(area: np.ndarray | None, holes: Sequence[np.ndarray],
               circles: Sequence[tuple[float, float, float]],
               polygons: Sequence[np.ndarray]) -> Any:
    """The free space as a Shapely geometry: the area minus holes and zones (circles as
    64-gons around the true circle).

    Parameters
    ----------
    area : numpy.ndarray or None
        (V, 2) outer ring (None: not allowed here).
    holes : sequence of numpy.ndarray
        The area's holes.
    circles : sequence of (cx, cy, r)
        No-fly circles.
    polygons : sequence of numpy.ndarray
        No-fly polygons.

    Returns
    -------
    shapely.Polygon or shapely.MultiPolygon
    """
    shapely = _shapely()
    if area is None:
        raise ValueError("the free space needs an area")
    out = shapely.Polygon(area, [np.asarray(h) for h in holes])
    blocked = [shapely.Polygon(p) for p in polygons]
    blocked += [shapely.Point(cx, cy).buffer(r / math.cos(math.pi / 64), quad_segs=16)
                for cx, cy, r in circles]
    if blocked:
        out = out.difference(shapely.union_all(blocked))
    return out
