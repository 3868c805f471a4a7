"""Planar geometry for areas and no-fly zones (pure numpy).

Polygons are (V, 2) vertex arrays; a repeated closing vertex (as in GeoJSON rings) is
dropped.  "Inside" tests treat
the boundary as inside (a UAV on the fence line is still within its area) except
``points_in_circle``, which is strict like the footprint (2.3).
"""

from __future__ import annotations

import numpy as np

# Relative tolerance for "on the boundary" decisions, scaled by the polygon's size.
_REL_TOL = 1e-9
# Largest (points x edges) block evaluated at once.
_CHUNK_PAIRS = 2_000_000


def _as_polygon(vertices: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"polygon vertices must be (V >= 3, 2), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("polygon vertices must be finite")
    if v.shape[0] > 3 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    return v


def _tol(v: np.ndarray) -> float:
    span = float(np.max(np.ptp(v, axis=0)))
    return _REL_TOL * max(span, 1.0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def box_polygon(xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
    """The axis-aligned box as a counter-clockwise polygon.

    Parameters
    ----------
    xmin, ymin : float
        Lower-left corner (m).
    xmax, ymax : float
        Upper-right corner (m), with xmax > xmin and ymax > ymin.

    Returns
    -------
    numpy.ndarray
        Vertices, shape (4, 2), counter-clockwise from (xmin, ymin).

    Raises
    ------
    ValueError
        If the box is empty.
    """
    if not (xmax > xmin and ymax > ymin):
        raise ValueError("box needs xmax > xmin and ymax > ymin")
    return np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], dtype=float)


def polygon_signed_area(vertices: np.ndarray) -> float:
    r"""Signed area of a polygon by the shoelace formula.

    .. math::

        A = \tfrac12 \sum_{i} (x_i y_{i+1} - x_{i+1} y_i)

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    float
        The area (m²): positive for counter-clockwise vertex order, negative for clockwise.
    """
    v = _as_polygon(vertices)
    return 0.5 * float(np.sum(_cross(v, np.roll(v, -1, axis=0))))


def ensure_ccw(vertices: np.ndarray) -> np.ndarray:
    """The polygon with counter-clockwise orientation.

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    numpy.ndarray
        A copy of the vertices, reversed if they were clockwise.
    """
    v = _as_polygon(vertices)
    return v[::-1].copy() if polygon_signed_area(v) < 0 else v.copy()


def is_convex(vertices: np.ndarray) -> bool:
    """Whether a polygon is (weakly) convex and simple; collinear vertices are allowed.

    All turns must have the same sign and the turning must add up to one full revolution
    (which rules out self-intersecting stars whose turns all share a sign).

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    bool
        True for a convex polygon; False for a non-convex, self-intersecting, degenerate
        (all collinear) one or one with a repeated vertex.
    """
    v = _as_polygon(vertices)
    e = np.roll(v, -1, axis=0) - v
    e_next = np.roll(e, -1, axis=0)
    if np.any(np.hypot(e[:, 0], e[:, 1]) <= _tol(v)):
        return False  # repeated vertex
    turns = _cross(e, e_next)
    # Relative to |e||e_next| so the collinearity test does not depend on the scale.
    tol = _REL_TOL * np.hypot(e[:, 0], e[:, 1]) * np.hypot(e_next[:, 0], e_next[:, 1])
    signs = np.sign(np.where(np.abs(turns) <= tol, 0.0, turns))
    if np.any(signs > 0) and np.any(signs < 0):
        return False
    if not np.any(signs != 0):
        return False  # degenerate: all vertices collinear
    angles = np.arctan2(turns, np.sum(e * e_next, axis=-1))
    return bool(abs(abs(np.sum(angles)) - 2.0 * np.pi) < 1e-6)


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float) -> np.ndarray:
    """Sign of the turn a -> b -> c (-1, 0, +1), zero within ``tol`` (an area)."""
    o = _cross(b - a, c - a)
    return np.where(np.abs(o) <= tol, 0.0, np.sign(o))


def _on_box(a: np.ndarray, b: np.ndarray, p: np.ndarray, tol: float) -> np.ndarray:
    """p within the bounding box of [a, b] (used for collinear p)."""
    lo, hi = np.minimum(a, b) - tol, np.maximum(a, b) + tol
    return np.all((p >= lo) & (p <= hi), axis=-1)


def segments_intersect(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, tol: float = 0.0
) -> np.ndarray:
    """Whether closed segments [a, b] and [c, d] meet (touching counts), broadcast over (..., 2).

    Parameters
    ----------
    a, b : numpy.ndarray
        Ends of the first segments, shape (..., 2).
    c, d : numpy.ndarray
        Ends of the second segments, shape (..., 2).
    tol : float, optional
        Area tolerance for the collinearity decisions (0, the default: exact sign tests).

    Returns
    -------
    numpy.ndarray
        Boolean, shape of the broadcast (...).
    """
    a, b, c, d = (np.asarray(x, dtype=float) for x in (a, b, c, d))
    o1, o2 = _orient(a, b, c, tol), _orient(a, b, d, tol)
    o3, o4 = _orient(c, d, a, tol), _orient(c, d, b, tol)
    lin = np.sqrt(tol) if tol > 0 else 0.0
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    touch = (
        ((o1 == 0) & _on_box(a, b, c, lin))
        | ((o2 == 0) & _on_box(a, b, d, lin))
        | ((o3 == 0) & _on_box(c, d, a, lin))
        | ((o4 == 0) & _on_box(c, d, b, lin))
    )
    return proper | touch


def is_simple_polygon(vertices: np.ndarray) -> bool:
    """Whether no two edges meet except neighbours at their shared vertex.

    Rejects self-intersections (bow-ties, stars), repeated vertices and spikes that fold
    back along the previous edge.  O(V²) vectorised, fine for fences of a few hundred
    vertices.

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    bool
        True for a simple polygon.
    """
    v = _as_polygon(vertices)
    n = v.shape[0]
    a, b = v, np.roll(v, -1, axis=0)
    e = b - a
    if np.any(np.hypot(e[:, 0], e[:, 1]) <= _tol(v)):
        return False
    tol = (_REL_TOL * max(float(np.max(np.ptp(v, axis=0))), 1.0)) ** 2
    # Neighbouring edges may only share their vertex: no fold-back along the same line.
    e_next = np.roll(e, -1, axis=0)
    collinear = np.abs(_cross(e, e_next)) <= _REL_TOL * np.hypot(*e.T) * np.hypot(*e_next.T)
    if np.any(collinear & (np.sum(e * e_next, axis=1) < 0)):
        return False
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # first and last edges are neighbours
    i, j = i[keep], j[keep]
    if i.size == 0:
        return True
    return not bool(np.any(segments_intersect(a[i], b[i], a[j], b[j], tol)))


def polygon_bounds(vertices: np.ndarray) -> tuple[float, float, float, float]:
    """Bounding box of the vertices.

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    tuple of float
        ``(xmin, ymin, xmax, ymax)`` (m).
    """
    v = _as_polygon(vertices)
    lo, hi = v.min(axis=0), v.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def distance_point_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance from points to segments, broadcast over (..., 2).

    Parameters
    ----------
    p : numpy.ndarray
        Points, shape (..., 2).
    a, b : numpy.ndarray
        Segment ends, shape (..., 2); a = b is a point.

    Returns
    -------
    numpy.ndarray
        Distances (m), shape of the broadcast (...).
    """
    p = np.asarray(p, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ab = b - a
    denom = np.sum(ab * ab, axis=-1)
    safe = np.where(denom > 0, denom, 1.0)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / safe, 0.0, 1.0)
    t = np.where(denom > 0, t, 0.0)
    closest = a + t[..., None] * ab
    return np.sqrt(np.sum((p - closest) ** 2, axis=-1))


def points_in_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test, vectorised over points.

    Points on the boundary (within a relative tolerance) count as inside: a UAV on the fence
    line is still within its area.

    Parameters
    ----------
    points : numpy.ndarray
        Points, shape (..., 2).
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    numpy.ndarray
        Boolean, shape (...).

    Raises
    ------
    ValueError
        For points whose last axis is not 2 or a polygon with fewer than 3 finite vertices.
    """
    v = _as_polygon(vertices)
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 2:
        raise ValueError("points must have shape (..., 2)")
    flat = p.reshape(-1, 2)
    out = np.empty(flat.shape[0], dtype=bool)
    # Chunk the (points x edges) work so large grids do not need huge temporaries.
    step = max(1, _CHUNK_PAIRS // v.shape[0])
    for start in range(0, flat.shape[0], step):
        out[start : start + step] = _points_in_polygon_flat(flat[start : start + step], v)
    return out.reshape(p.shape[:-1])


def _points_in_polygon_flat(flat: np.ndarray, v: np.ndarray) -> np.ndarray:
    a = v[None, :, :]
    b = np.roll(v, -1, axis=0)[None, :, :]
    px = flat[:, None, 0]
    py = flat[:, None, 1]
    straddles = (a[..., 1] > py) != (b[..., 1] > py)
    dy = b[..., 1] - a[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[..., 0] + (py - a[..., 1]) * (b[..., 0] - a[..., 0]) / dy
    crossings = np.sum(straddles & (px < x_cross), axis=1)
    inside = (crossings % 2) == 1
    on_edge = np.min(distance_point_to_segment(flat[:, None, :], a, b), axis=1) <= _tol(v)
    return inside | on_edge


def points_in_circle(points: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    r"""Whether points lie strictly inside the open disc (2.3).

    .. math::

        \mathcal{B}_r(\mathbf{c}) = \{\mathbf{p} : \|\mathbf{p} - \mathbf{c}\| < r\}

    Parameters
    ----------
    points : numpy.ndarray
        Points, shape (..., 2).
    center : numpy.ndarray
        Disc centre c, shape (2,).
    radius : float
        Disc radius r (m).

    Returns
    -------
    numpy.ndarray
        Boolean, shape (...).
    """
    d = np.asarray(points, dtype=float) - np.asarray(center, dtype=float)
    return np.sum(d * d, axis=-1) < float(radius) ** 2


def convex_halfplanes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes of a convex polygon: p is inside exactly when A p ≤ b.

    Rows of A are unit outward edge normals, so (A p − b)_i is the signed distance from p to
    the line through edge i (negative inside); the MPC keeps the UAV in the area with these
    linear constraints.  Either orientation is accepted.

    Parameters
    ----------
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    A : numpy.ndarray
        Unit outward normals, shape (V, 2).
    b : numpy.ndarray
        Offsets, shape (V,).

    Raises
    ------
    ValueError
        If the polygon is not convex.
    """
    v = ensure_ccw(vertices)
    if not is_convex(v):
        raise ValueError("convex_halfplanes needs a convex polygon")
    e = np.roll(v, -1, axis=0) - v
    length = np.hypot(e[:, 0], e[:, 1])
    normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / length[:, None]  # outward for CCW
    return normals, np.sum(normals * v, axis=1)


def _segment_edge_params(p0: np.ndarray, p1: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Parameters t in [0, 1] along p0->p1 where the segment meets any polygon edge.

    Includes transversal intersections, vertices lying on the segment and the ends of
    collinear overlaps.
    """
    d = p1 - p0
    a = v
    e = np.roll(v, -1, axis=0) - v
    tol = _tol(np.vstack([v, p0, p1]))
    denom = _cross(d[None, :], e)  # (V,)
    ap = a - p0
    ts: list[np.ndarray] = []
    e_len = np.hypot(e[:, 0], e[:, 1])
    nonpar = np.abs(denom) > _REL_TOL * float(np.linalg.norm(d)) * e_len
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(ap, e) / denom
        s = _cross(ap, d[None, :]) / denom
    seg_len = max(float(np.linalg.norm(d)), 1e-300)
    t_tol = tol / seg_len
    s_tol = tol / np.maximum(e_len, 1e-300)
    hit = nonpar & (t >= -t_tol) & (t <= 1 + t_tol) & (s >= -s_tol) & (s <= 1 + s_tol)
    ts.append(np.clip(t[hit], 0.0, 1.0))
    # Collinear overlaps: both edge ends projected onto the segment.
    par = ~nonpar
    if np.any(par):
        dd = float(np.dot(d, d))
        for i in np.flatnonzero(par):
            if abs(float(_cross(ap[i], d))) > tol * seg_len:
                continue  # parallel, not collinear
            if dd == 0:
                continue
            for q in (a[i], a[i] + e[i]):
                tq = float(np.dot(q - p0, d)) / dd
                if -t_tol <= tq <= 1 + t_tol:
                    ts.append(np.array([min(max(tq, 0.0), 1.0)]))
            # The segment's own ends may lie on the collinear edge.
            for tq in (0.0, 1.0):
                pt = p0 + tq * d
                if distance_point_to_segment(pt, a[i], a[i] + e[i]) <= tol:
                    ts.append(np.array([tq]))
    return np.concatenate(ts) if ts else np.zeros(0)


def segment_intersects_polygon(p0: np.ndarray, p1: np.ndarray, vertices: np.ndarray) -> bool:
    """Whether the closed segment [p0, p1] meets the closed polygon.

    Parameters
    ----------
    p0, p1 : numpy.ndarray
        Segment ends, shape (2,).
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    bool
        True when the segment crosses or touches an edge or lies inside the polygon.
    """
    v = _as_polygon(vertices)
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    ts = _segment_edge_params(p0, p1, v)
    if ts.size:
        return True
    return bool(points_in_polygon(p0, v))


def segment_inside_polygon(p0: np.ndarray, p1: np.ndarray, vertices: np.ndarray) -> bool:
    """Whether the whole segment [p0, p1] lies in the closed polygon (convex or not).

    The segment is cut at every point where it meets the boundary; it is inside exactly when
    both ends and the midpoint of every piece are inside (a piece between two consecutive
    boundary contacts is entirely inside or entirely outside).

    Parameters
    ----------
    p0, p1 : numpy.ndarray
        Segment ends, shape (2,).
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), m; a repeated closing vertex is dropped.

    Returns
    -------
    bool
        True when every point of the segment is inside or on the boundary.
    """
    v = _as_polygon(vertices)
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    ends = np.stack([p0, p1])
    if not np.all(points_in_polygon(ends, v)):
        return False
    ts = _segment_edge_params(p0, p1, v)
    cuts = np.unique(np.concatenate([[0.0, 1.0], ts]))
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    pts = p0 + mids[:, None] * (p1 - p0)
    return bool(np.all(points_in_polygon(pts, v)))


def segment_intersects_circle(
    p0: np.ndarray, p1: np.ndarray, center: np.ndarray, radius: float
) -> bool:
    """Whether the segment [p0, p1] passes strictly inside the open disc.

    Parameters
    ----------
    p0, p1 : numpy.ndarray
        Segment ends, shape (2,).
    center : numpy.ndarray
        Disc centre, shape (2,).
    radius : float
        Disc radius (m).

    Returns
    -------
    bool
        True when the segment's distance to the centre is < radius.
    """
    return bool(distance_point_to_segment(center, p0, p1) < float(radius))


def circle_polygon(center: np.ndarray, radius: float, n: int = 32) -> np.ndarray:
    """A regular n-gon (counter-clockwise) that contains the disc.

    Its vertices lie at radius / cos(π/n), so its edges are tangent to the circle and
    avoiding the polygon avoids the disc.

    Parameters
    ----------
    center : numpy.ndarray
        Disc centre, shape (2,).
    radius : float
        Disc radius (m).
    n : int, optional
        Number of vertices (≥ 3, default 32).

    Returns
    -------
    numpy.ndarray
        Vertices, shape (n, 2).

    Raises
    ------
    ValueError
        If n < 3.
    """
    if n < 3:
        raise ValueError("need n >= 3")
    c = np.asarray(center, dtype=float).reshape(2)
    rho = float(radius) / np.cos(np.pi / n)
    theta = 2.0 * np.pi * np.arange(n) / n
    return c + rho * np.stack([np.cos(theta), np.sin(theta)], axis=1)


def distance_to_polygon_boundary(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Euclidean distance from points to the nearest edge of a polygon.

    With :func:`points_in_polygon` this gives the depth of a point inside a zone or its
    distance outside an area.

    Parameters
    ----------
    points : numpy.ndarray
        Points, shape (..., 2).
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), either orientation.

    Returns
    -------
    numpy.ndarray
        Distances (m), shape (...).
    """
    v = _as_polygon(vertices)
    p = np.asarray(points, dtype=float)[..., None, :]
    d = distance_point_to_segment(p, v, np.roll(v, -1, axis=0))
    return np.min(d, axis=-1)


def inset_convex_polygon(vertices: np.ndarray, distance: float) -> np.ndarray | None:
    """A convex polygon with every edge moved ``distance`` inward (outward when negative).

    The result is the intersection of the moved half-planes A p ≤ b − d, whose vertices
    are the intersections of consecutive moved edge lines; an edge whose length reaches
    zero is dropped.  Moving outward by −d this way gives the mitred offset, which
    contains the round one (the Minkowski sum with a disc), so it is conservative for a
    zone that grows.

    Parameters
    ----------
    vertices : numpy.ndarray
        Convex polygon vertices, shape (V ≥ 3, 2), either orientation.
    distance : float
        How far to move each edge inward (m).

    Returns
    -------
    numpy.ndarray or None
        Counter-clockwise vertices (V', 2), or None when nothing is left.
    """
    normals, offsets = convex_halfplanes(vertices)
    offsets = offsets - float(distance)
    for _ in range(len(normals)):
        n = len(normals)
        if n < 3:
            return None
        pts = []
        for i in range(n):  # corner between edge i-1 and edge i
            j = (i - 1) % n
            m = np.array([normals[j], normals[i]])
            det = float(np.linalg.det(m))
            if abs(det) < 1e-12:
                pts.append(None)
                continue
            pts.append(np.linalg.solve(m, np.array([offsets[j], offsets[i]])))
        # edge i runs from corner i to corner i+1; it survives when it keeps its direction
        keep = []
        for i in range(n):
            a, b = pts[i], pts[(i + 1) % n]
            tangent = np.array([-normals[i][1], normals[i][0]])
            keep.append(a is not None and b is not None and float(tangent @ (b - a)) > 1e-12)
        if all(keep):
            poly = np.array(pts)
            slack = 1e-9 * (1.0 + np.abs(offsets[:, None]))
            return poly if bool(np.all(normals @ poly.T <= offsets[:, None] + slack)) else None
        normals, offsets = normals[np.array(keep)], offsets[np.array(keep)]
    return None


def convex_hull(vertices: np.ndarray) -> np.ndarray:
    """The convex hull of points, counter-clockwise (scipy's Qhull).

    Parameters
    ----------
    vertices : numpy.ndarray
        Points, shape (V ≥ 3, 2), not all on one line.

    Returns
    -------
    numpy.ndarray
        Hull vertices (H, 2), counter-clockwise.
    """
    from scipy.spatial import ConvexHull

    v = _as_polygon(vertices)
    return ensure_ccw(v[ConvexHull(v).vertices])


def nearest_boundary_point(point: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The point of a polygon's boundary nearest to ``point``.

    Parameters
    ----------
    point : numpy.ndarray
        (2,) query point.
    vertices : numpy.ndarray
        Polygon vertices, shape (V ≥ 3, 2), either orientation.

    Returns
    -------
    numpy.ndarray
        (2,) nearest boundary point.
    """
    v = _as_polygon(vertices)
    p = np.asarray(point, dtype=float).reshape(2)
    a, b = v, np.roll(v, -1, axis=0)
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    t = np.clip(np.sum((p - a) * ab, axis=1) / den, 0.0, 1.0)
    q = a + t[:, None] * ab
    return q[int(np.argmin(np.sum((q - p) ** 2, axis=1)))]
