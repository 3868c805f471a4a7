"""The MPC's obstacles as convex pieces and their per-solve separating half-planes.

Holes, no-fly polygons and the pockets of a non-convex area are split into convex pieces
(:func:`uavmission.planners.shapes.obstacle_pieces`).  Before each solve, stage j of the
previous plan (shifted, re-rolled from the measured state) gives the predicted position
φ̂_j; for each of the M pieces nearest to it that φ_j can reach at all, the NLP gets the
half-plane a·φ_j ≥ b through the piece's nearest point q with a = (φ̂_j − q)/‖φ̂_j − q‖
(the projection onto a convex set: the whole piece lies in a·z ≤ a·q), so a plan that
satisfies it is outside the piece.  A φ̂_j inside a piece gets the half-plane of the
piece's edge it is least deep behind.  A piece farther from the measured position than
stage j can travel (min(v_max t_j, ‖v‖ t_j + a_max t_j² / 2)) cannot be reached and takes
no slot; when more pieces are reachable than there are slots, the nearest are kept and
the plan is checked against every piece afterwards.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavmission.core.geometry import convex_halfplanes, ensure_ccw, is_convex

# A disabled slot: 0·φ − (−1) = 1 ≥ 0 always holds.
_OFF = (0.0, 0.0, -1.0)
# Below this distance to a piece the nearest-point direction is ill-conditioned: the
# outward normal of the nearest edge is used instead.
_TINY = 1e-7


class ObstacleSet:
    """Convex pieces with what a solve needs of them.

    Parameters
    ----------
    pieces : list of numpy.ndarray
        Convex counter-clockwise polygons (V, 2).
    """

    def __init__(self, pieces: list[np.ndarray]) -> None:
        self.pieces = [np.asarray(p, dtype=float) for p in pieces]
        self._planes = [convex_halfplanes(p) for p in self.pieces]
        self._lo = np.array([p.min(axis=0) for p in self.pieces]).reshape(-1, 2)
        self._hi = np.array([p.max(axis=0) for p in self.pieces]).reshape(-1, 2)

    def near(self, lo: np.ndarray, hi: np.ndarray, pad: float) -> np.ndarray:
        """Indices of the pieces whose bounding box comes within ``pad`` of the box
        [lo, hi] (the others are farther than ``pad`` from anything in it).

        Parameters
        ----------
        lo, hi : numpy.ndarray
            (2,) corners of the query box.
        pad : float
            Distance (m).

        Returns
        -------
        numpy.ndarray
            Piece indices.
        """
        ok = np.all((self._lo <= np.asarray(hi) + pad) & (self._hi >= np.asarray(lo) - pad),
                    axis=1)
        return np.flatnonzero(ok)

    def subset(self, which: np.ndarray) -> ObstacleSet:
        """The pieces ``which`` as their own set.

        Parameters
        ----------
        which : numpy.ndarray
            Piece indices.

        Returns
        -------
        ObstacleSet
        """
        return ObstacleSet([self.pieces[int(k)] for k in which])

    def __len__(self) -> int:
        return len(self.pieces)

    def _nearest(self, k: int, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(signed distance (n,), nearest boundary points (n, 2), index of the nearest
        edge, or of the least-deep one for a point inside (n,)) of points to piece k."""
        v = self.pieces[k]
        normals, offsets = self._planes[k]
        a, b = v, np.roll(v, -1, axis=0)
        ab = b - a
        t = np.clip(np.einsum("ned,ed->ne", pts[:, None, :] - a[None], ab)
                    / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
        q = a[None] + t[..., None] * ab[None]
        d2 = np.sum((pts[:, None, :] - q) ** 2, axis=2)
        e = np.argmin(d2, axis=1)
        rows = np.arange(len(pts))
        dist = np.sqrt(d2[rows, e])
        s = pts @ normals.T - offsets[None]
        inside = np.max(s, axis=1) <= 0.0
        # convex_halfplanes orders its edges like the vertices (edge i: v_i → v_i+1)
        least = np.argmax(s, axis=1)
        edge = np.where(inside, least, e)
        return np.where(inside, -dist, dist), q[rows, e], edge

    def distances(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of points (n, 2) to every piece (n, P): < 0 inside.

        Parameters
        ----------
        pts : numpy.ndarray
            (n, 2) positions.

        Returns
        -------
        numpy.ndarray
            (n, P) distances (m).
        """
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        if not self.pieces:
            return np.zeros((len(pts), 0))
        return np.stack([self._nearest(k, pts)[0] for k in range(len(self))], axis=1)

    def any_inside(self, pts: np.ndarray, tol: float = 0.0) -> bool:
        """Whether a point (n, 2) lies deeper than ``tol`` inside a piece.

        Parameters
        ----------
        pts : numpy.ndarray
            (n, 2) positions.
        tol : float
            Depth tolerated (m).

        Returns
        -------
        bool
        """
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        for normals, offsets in self._planes:
            if np.any(np.max(pts @ normals.T - offsets[None], axis=1) < -tol):
                return True
        return False

    def halfplanes(self, x0: np.ndarray, plan: np.ndarray, reach: np.ndarray, slots: int
                   ) -> tuple[np.ndarray, int]:
        """The obstacle parameters of one solve.

        Parameters
        ----------
        x0 : numpy.ndarray
            (4,) measured state.
        plan : numpy.ndarray
            (N, 2) predicted positions φ̂_1..φ̂_N of the guess.
        reach : numpy.ndarray
            (N,) how far φ_j can be from x0 (m).
        slots : int
            M, the slots per stage.

        Returns
        -------
        tuple of (numpy.ndarray, int)
            (3 N M,) values [ax, ay, b] stage-major, and the number of reachable pieces
            that found no slot (summed over the stages).
        """
        n = len(plan)
        out = np.tile(np.array(_OFF), (n, slots, 1))
        dropped = 0
        if not self.pieces:
            return out.ravel(), 0
        d0 = self.distances(x0[None, :2])[0]
        near = [self._nearest(k, plan) for k in range(len(self))]
        dist = np.stack([d for d, _, _ in near], axis=1)  # (N, P)
        for j in range(n):
            cand = np.flatnonzero(d0 <= reach[j])
            if len(cand) == 0:
                continue
            cand = cand[np.argsort(dist[j, cand], kind="stable")]
            dropped += max(len(cand) - slots, 0)
            for m, k in enumerate(cand[:slots]):
                d, q, e = near[k][0][j], near[k][1][j], int(near[k][2][j])
                if d > _TINY:
                    a = (plan[j] - q) / d
                    b = float(a @ q)
                else:  # on or inside the piece: the nearest / least-deep edge's line
                    a = self._planes[k][0][e]
                    b = float(self._planes[k][1][e])
                out[j, m] = (a[0], a[1], b)
        return out.ravel(), dropped


def mpc_obstacles(problem: Any) -> ObstacleSet:
    """The convex pieces the MPC keeps every predicted position out of: the pockets of a
    non-convex area, its holes and the no-fly polygons.

    Parameters
    ----------
    problem : uavmission.planners.base.CoverageProblem
        The problem (its shapes after any navigation margin).

    Returns
    -------
    ObstacleSet
    """
    if problem.area is not None and is_convex(np.asarray(problem.area, float)):
        area = None
    else:
        area = problem.area
    rings = list(problem.holes) + list(problem.no_fly_polygons)
    if area is None and all(is_convex(np.asarray(r, float)) for r in rings):
        return ObstacleSet([ensure_ccw(np.asarray(r, float)) for r in rings])
    from uavmission.planners.shapes import obstacle_pieces

    return ObstacleSet(obstacle_pieces(area, problem.holes, problem.no_fly_polygons))


def detour_paths(problem: Any) -> Any:
    """Shortest paths around the obstacles, for the attractor: the free space (area less
    holes and zones) shrunk by half a footprint radius so the corners it aims at keep
    clear of the boundary (the unshrunk free space if that empties or splits it).

    Parameters
    ----------
    problem : uavmission.planners.base.CoverageProblem
        The problem (its shapes after any navigation margin).

    Returns
    -------
    uavmission.planners._cells.FreeSpacePaths or None
        None without an area.
    """
    if problem.area is None:
        return None
    from uavmission.planners._cells import FreeSpacePaths
    from uavmission.planners.shapes import free_space

    free = free_space(problem.area, problem.holes, problem.no_fly_circles,
                      problem.no_fly_polygons)
    inner = free.buffer(-0.5 * problem.radius)
    if inner.is_empty or inner.geom_type != free.geom_type:
        inner = free
    return FreeSpacePaths(inner)


def detour_target(paths: Any, position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The first corner of the shortest free path from ``position`` to ``target`` (the
    target itself when it is in sight); either end outside the shrunk free space is
    first moved to its nearest point.

    Parameters
    ----------
    paths : uavmission.planners._cells.FreeSpacePaths
        From :func:`detour_paths`.
    position, target : numpy.ndarray
        (2,) points (m).

    Returns
    -------
    numpy.ndarray
        (2,) the point to aim at.
    """
    import shapely
    from shapely.ops import nearest_points

    def inside(p: np.ndarray) -> np.ndarray:
        pt = shapely.Point(p)
        if paths.free.covers(pt):
            return p
        return np.asarray(nearest_points(paths.free, pt)[0].coords[0], float)

    route = paths.path(inside(position), inside(target))
    return route[1] if len(route) > 2 else target


def reach_distances(x0: np.ndarray, max_speed: float, max_accel: float,
                    times: np.ndarray) -> np.ndarray:
    """How far the position can be from x0 after each time t: min(v_max t, ‖v‖ t +
    a_max t² / 2), plus a millimetre.

    Parameters
    ----------
    x0 : numpy.ndarray
        (4,) state.
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    times : numpy.ndarray
        (N,) t_j (s).

    Returns
    -------
    numpy.ndarray
        (N,) distances (m).
    """
    v = float(np.hypot(x0[2], x0[3]))
    return np.minimum(max_speed * times, v * times + 0.5 * max_accel * times**2) + 1e-3


def segment_piece_distances(obstacles: ObstacleSet, a: np.ndarray, b: np.ndarray
                            ) -> np.ndarray:
    """Distance from the segment a–b to every piece (0 where they meet).

    Parameters
    ----------
    obstacles : ObstacleSet
        The pieces.
    a, b : numpy.ndarray
        (2,) segment ends.

    Returns
    -------
    numpy.ndarray
        (P,) distances (m).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    d = b - a
    out = np.empty(len(obstacles))
    ends = obstacles.distances(np.stack([a, b]))  # (2, P)
    for k, (piece, (normals, offsets)) in enumerate(zip(obstacles.pieces, obstacles._planes,
                                                        strict=True)):
        # Cyrus–Beck: the part of the segment inside every half-plane n·p ≤ c.
        num = offsets - normals @ a
        den = normals @ d
        lo, hi = 0.0, 1.0
        for nu, de in zip(num, den, strict=True):
            if abs(de) < 1e-15:
                if nu < 0.0:
                    lo, hi = 1.0, 0.0
                    break
            elif de > 0.0:
                hi = min(hi, nu / de)
            else:
                lo = max(lo, nu / de)
        if lo <= hi:
            out[k] = 0.0
            continue
        dd = float(d @ d)
        t = np.clip(((piece - a) @ d) / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(piece))
        q = a[None] + t[:, None] * d[None]
        out[k] = min(float(np.min(np.hypot(*(piece - q).T))), float(ends[0, k]),
                     float(ends[1, k]))
    return out
