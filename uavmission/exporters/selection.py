"""Which trajectory samples become waypoints (pure numpy, no I/O).

Two rules, both keeping the first and the last sample:

* :func:`select_every` — one waypoint every ``seconds`` of mission time (the thesis' field
  trials sent a waypoint every five 0.1 s steps, 2.6.6);
* :func:`select_rdp` — Ramer–Douglas–Peucker: the samples whose straight segments stay
  within ``tolerance`` metres of every planned position between them.

:func:`max_deviation` measures, for any selection, how far the planned positions stray
from the straight segment between the two waypoints that bracket them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavmission.core.geometry import distance_point_to_segment


def select_every(t: np.ndarray, seconds: float) -> np.ndarray:
    """Indices of the samples nearest to t[0], t[0] + s, t[0] + 2 s, ... plus the last one."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError("t must be a non-empty 1-D array")
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError("seconds must be a positive number")
    if len(t) == 1:
        return np.array([0])
    # A hair of slack so float sample times (k * 0.1) do not drop the final target.
    targets = np.arange(t[0], t[-1] + 1e-9 * max(1.0, abs(t[-1])), seconds)
    right = np.clip(np.searchsorted(t, targets), 1, len(t) - 1)
    left = right - 1
    nearest = np.where(targets - t[left] <= t[right] - targets, left, right)
    return np.unique(np.concatenate([[0], nearest, [len(t) - 1]])).astype(int)


def _segment_spread(points: np.ndarray, i: int, j: int) -> tuple[float, int]:
    """Largest distance of points[i+1:j] from the segment points[i]->points[j], and where."""
    if j - i < 2:
        return 0.0, i
    d = distance_point_to_segment(points[i + 1 : j], points[i], points[j])
    k = int(np.argmax(d))
    return float(d[k]), i + 1 + k


def select_rdp(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer–Douglas–Peucker on a polyline (K, 2): sorted indices of the kept vertices.

    Distances are to the *segment* (not its infinite line), so a path that doubles back
    on itself keeps its turning point.  Iterative (an explicit stack), so long
    trajectories cannot hit Python's recursion limit.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise ValueError("points must be a non-empty (K, 2) array")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError("tolerance must be a non-negative number")
    n = len(p)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        spread, k = _segment_spread(p, i, j)
        if spread > tolerance:
            keep[k] = True
            stack.append((i, k))
            stack.append((k, j))
    return np.flatnonzero(keep)


def max_deviation(points: np.ndarray, kept: np.ndarray) -> float:
    """Largest distance (m) of any planned position from the waypoint polyline segment
    that covers it in time (between the kept indices bracketing it)."""
    p = np.asarray(points, dtype=float)
    kept = np.asarray(kept, dtype=int)
    worst = 0.0
    for i, j in zip(kept[:-1], kept[1:], strict=True):
        worst = max(worst, _segment_spread(p, int(i), int(j))[0])
    return worst


def refine(kept: np.ndarray, segment_ok: Callable[[int, int], bool]) -> np.ndarray:
    """Insert trajectory samples into every waypoint segment ``segment_ok`` refuses.

    A segment i -> j that fails is split at the sample halfway between, recursively,
    until each piece passes or joins two consecutive samples (the plan itself, which is
    then left for the safety check to report). Used so a straight segment does not cut a
    no-fly zone the planned path went round (a chord across a curved fence).
    """
    kept = np.asarray(kept, dtype=int)

    def split(i: int, j: int) -> list[int]:
        if j - i < 2 or segment_ok(i, j):
            return [j]
        m = (i + j) // 2
        return split(i, m) + split(m, j)

    out = [int(kept[0])]
    for i, j in zip(kept[:-1], kept[1:], strict=True):
        out += split(int(i), int(j))
    return np.array(out, dtype=int)
