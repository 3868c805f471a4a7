"""The lawnmower's sweep of a free space that is not convex: boustrophedon cells.

The free space F (the area minus its holes and the no-fly zones, shrunk by the path's
clearance, a Shapely polygon) is cut by the sweep lines y_i, 2r' apart (r' ≤ r, the
swath of the sampled footprints).  Each line meets F in a few intervals; walking the lines
in order, an interval continues the cell of the interval above it when each overlaps only
the other (the boustrophedon decomposition: a cell ends where the number of intervals on
a line changes — at a split or merge event of the sweep).  Each cell is swept back and
forth with U-turns where they fit inside F (else a straight or shortest connector), the
cells are visited nearest-first, and every connection between cells is the shortest path
inside F (a visibility graph over F's boundary vertices, Dijkstra).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

Lane = tuple[float, tuple[float, float]]  # (y, (x_lo, x_hi)) in the work frame


def _shapely() -> Any:
    import shapely

    return shapely


def lane_intervals(free: Any, y: float, x_lo: float, x_hi: float) -> list[tuple[float, float]]:
    """The x-intervals of the line at height y inside ``free``, left to right.

    Parameters
    ----------
    free : shapely.Polygon or shapely.MultiPolygon
        The free space (work frame).
    y : float
        The line's height.
    x_lo, x_hi : float
        A range containing ``free``.

    Returns
    -------
    list of (float, float)
    """
    shapely = _shapely()
    cut = free.intersection(shapely.LineString([(x_lo - 1.0, y), (x_hi + 1.0, y)]))
    parts = [cut] if isinstance(cut, shapely.LineString) else list(getattr(cut, "geoms", []))
    out = []
    for g in parts:
        if isinstance(g, shapely.LineString) and g.length > 1e-9:
            xs = np.asarray(g.coords)[:, 0]
            out.append((float(xs.min()), float(xs.max())))
    return sorted(out)


def boustrophedon_cells(free: Any, spacing_max: float) -> tuple[list[list[Lane]], float]:
    """The cells of ``free`` (work frame, lanes along x), each a list of lanes bottom-up.

    Parameters
    ----------
    free : shapely.Polygon or shapely.MultiPolygon
        The free space the lanes stay in.
    spacing_max : float
        The widest lane spacing (m).

    Returns
    -------
    tuple of (list of list of Lane, float)
        The cells and the lane spacing used.
    """
    xmin, ymin, xmax, ymax = free.bounds
    height = ymax - ymin
    n = max(1, math.ceil(height / spacing_max - 1e-9))
    spacing = height / n
    rows = []
    for i in range(n):
        y = ymin + (i + 0.5) * spacing
        rows.append((y, lane_intervals(free, y, xmin, xmax)))
    cells: list[list[Lane]] = []
    open_cells: dict[int, int] = {}  # interval index on the previous row -> cell
    prev: list[tuple[float, float]] = []
    for y, ivs in rows:
        now: dict[int, int] = {}
        for k, (a, b) in enumerate(ivs):
            up = [m for m, (c, d) in enumerate(prev) if c < b and a < d]
            if len(up) == 1:
                m = up[0]
                down = [q for q, (c, d) in enumerate(ivs) if c < prev[m][1] and prev[m][0] < d]
                if len(down) == 1 and m in open_cells:
                    cell = open_cells[m]
                    cells[cell].append((y, (a, b)))
                    now[k] = cell
                    continue
            cells.append([(y, (a, b))])
            now[k] = len(cells) - 1
        open_cells, prev = now, ivs
    return cells, spacing


class FreeSpacePaths:
    """Shortest paths inside a free space (visibility graph + Dijkstra).

    Parameters
    ----------
    free : shapely.Polygon or shapely.MultiPolygon
        The free space (any frame).
    """

    def __init__(self, free: Any) -> None:
        shapely = _shapely()
        self.free = free
        # Lines along the boundary must count as inside: check against a hair-wider F.
        self._check = free.buffer(1e-7 * max(1.0, math.sqrt(free.area)))
        shapely.prepare(self._check)
        nodes = []
        for poly in getattr(free, "geoms", [free]):
            for ring in [poly.exterior, *poly.interiors]:
                nodes.append(np.asarray(ring.coords)[:-1])
        self.nodes = np.vstack(nodes) if nodes else np.zeros((0, 2))
        n = len(self.nodes)
        self._dist = np.full((n, n), np.inf)
        if n:
            i, j = np.triu_indices(n, k=1)
            lines = shapely.linestrings(np.stack([self.nodes[i], self.nodes[j]], axis=1))
            ok = shapely.covers(self._check, lines)
            d = np.hypot(*(self.nodes[i] - self.nodes[j]).T)
            self._dist[i[ok], j[ok]] = d[ok]
            self._dist[j[ok], i[ok]] = d[ok]

    def visible(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight segment a–b lies in the free space.

        Parameters
        ----------
        a, b : numpy.ndarray
            (2,) points.

        Returns
        -------
        bool
        """
        shapely = _shapely()
        return bool(shapely.covers(self._check, shapely.LineString([a, b])))

    def path(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The shortest polyline from a to b inside the free space (a, b inside it).

        Parameters
        ----------
        a, b : numpy.ndarray
            (2,) points.

        Returns
        -------
        numpy.ndarray
            (n, 2) vertices from a to b (the straight segment when it is free, or when
            no path is found).
        """
        from scipy.sparse.csgraph import dijkstra

        shapely = _shapely()
        a, b = np.asarray(a, float), np.asarray(b, float)
        if self.visible(a, b) or not len(self.nodes):
            return np.array([a, b])
        n = len(self.nodes)
        ends = np.array([a, b])
        lines = shapely.linestrings(np.stack(
            [np.repeat(ends, n, axis=0), np.tile(self.nodes, (2, 1))], axis=1))
        ok = shapely.covers(self._check, lines).reshape(2, n)
        d = np.hypot(*(np.repeat(ends, n, axis=0) - np.tile(self.nodes, (2, 1))).T
                     ).reshape(2, n)
        full = np.full((n + 2, n + 2), np.inf)
        full[:n, :n] = self._dist
        full[n, :n] = np.where(ok[0], d[0], np.inf)
        full[:n, n] = full[n, :n]
        full[n + 1, :n] = np.where(ok[1], d[1], np.inf)
        full[:n, n + 1] = full[n + 1, :n]
        graph = np.where(np.isfinite(full), full, 0.0)
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return np.array([a, b])
        pts = [b]
        k = int(pred[n + 1])
        while k != n and k >= 0:
            pts.append(self.nodes[k])
            k = int(pred[k])
        pts.append(a)
        return np.array(pts[::-1])
