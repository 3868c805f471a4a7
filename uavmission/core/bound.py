"""A physical upper bound on the coverage H(t) (2.20) any planner can reach.

After flying a path of length L the union of the footprints (discs of radius r along the
path) has area at most π r² + 2 r L: the Minkowski sum of a curve of length L with a disc.
From the start speed s₀ the path length after time t is at most d(t), the distance of
accelerating at a_max until v_max and then cruising:

    d(t) = s₀ t + a t²/2                          while s₀ + a t ≤ v_max,
    d(t) = d(t₁) + v_max (t − t₁),  t₁ = (v_max − s₀)/a,   after.

(From rest: a t²/2, then v_max (t − v_max/(2a)).) No set of area A holds more map mass
than the top level set of the density with area A, so

    H(t) ≤ M(π r² + 2 r d(t)),   M(A) = mass of the densest region of area A.

M is computed on the coverage grid (cell masses sorted in decreasing order, cumulated,
and interpolated linearly inside the last cell), i.e. for the density averaged over each
cell, which is what the grid metric H measures. The bound ignores the travel between
separated components and the footprints' overlap, so it is not reachable on a map with
several components; it is still a true upper bound.
"""

from __future__ import annotations

import math

import numpy as np

from uavmission.core.coverage import CoverageGrid


def reach_distance(t: np.ndarray, max_speed: float, max_accel: float,
                   start_speed: float = 0.0) -> np.ndarray:
    """Longest path length d(t) flown in time ``t`` within v_max and a_max.

    Parameters
    ----------
    t : array
        Times (s), ≥ 0.
    max_speed, max_accel : float
        v_max (m/s) and a_max (m/s²), both > 0.
    start_speed : float
        Speed at t = 0 (m/s), clipped to [0, v_max].

    Returns
    -------
    array
        d(t) (m), the same shape as ``t``.
    """
    tt = np.maximum(np.asarray(t, float), 0.0)
    v, a = float(max_speed), float(max_accel)
    s0 = min(max(float(start_speed), 0.0), v)
    t1 = (v - s0) / a  # time to reach v_max
    d1 = s0 * t1 + 0.5 * a * t1 * t1
    return np.where(tt <= t1, s0 * tt + 0.5 * a * tt * tt, d1 + v * (tt - t1))


def top_mass(cell_mass: np.ndarray, cell_area: float, areas: np.ndarray) -> np.ndarray:
    """Mass of the densest region of each area: the top level set of a piecewise-constant
    density (cells of equal area), interpolated linearly inside the last cell.

    Parameters
    ----------
    cell_mass : array
        Mass of each cell (any shape), ≥ 0.
    cell_area : float
        Area of one cell (m²).
    areas : array
        Region areas A (m²).

    Returns
    -------
    array
        M(A), the same shape as ``areas``, non-decreasing in A and at most the total mass.
    """
    m = np.sort(np.asarray(cell_mass, float).ravel())[::-1]
    cum = np.concatenate([[0.0], np.cumsum(m)])
    n = np.asarray(areas, float) / float(cell_area)  # cells' worth of area
    n = np.clip(n, 0.0, float(len(m)))
    return np.interp(n, np.arange(len(cum), dtype=float), cum)


def _setup(problem) -> tuple[CoverageGrid, np.ndarray, float]:
    """The problem's metric grid, its sample times and its start speed."""
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    t = problem.sample_time * np.arange(problem.steps + 1)
    return grid, t, float(np.hypot(problem.start[2], problem.start[3]))


def _nearest_distance(grid: CoverageGrid, start: np.ndarray) -> np.ndarray:
    """Distance from ``start`` to each cell's nearest point, at most (grid-shaped): the
    centre's distance less half the cell's diagonal."""
    gx, gy = np.meshgrid(grid.xs, grid.ys)
    return np.hypot(gx - start[0], gy - start[1]) - grid.cell_size / math.sqrt(2.0)


def coverage_bound_curve(grid: CoverageGrid, t: np.ndarray, max_speed: float,
                         max_accel: float, start_speed: float = 0.0) -> np.ndarray:
    """H_bound(t) = M(π r² + 2 r d(t)) on ``grid`` (its cell masses and footprint radius).

    Parameters
    ----------
    grid : CoverageGrid
        The metric grid (its ``mass``, ``cell_size`` and ``radius`` are used; its covered
        cells are ignored).
    t : array
        Times (s).
    max_speed, max_accel, start_speed : float
        As for :func:`reach_distance`.

    Returns
    -------
    array
        Upper bound on H (map mass units) at each time.
    """
    r = grid.radius
    area = math.pi * r * r + 2.0 * r * reach_distance(t, max_speed, max_accel, start_speed)
    return top_mass(grid.mass, grid.cell_size**2, area)


def coverage_bound_reach(problem) -> tuple[np.ndarray, np.ndarray]:
    """A tighter bound that also counts the travel from the start: after time t every
    footprint lies within d(t) + r of the start, so H(t) is at most the mass of the
    densest region of area π r² + 2 r d(t) *inside that disc*.

    Still a true upper bound (it ignores the travel between components and the overlap
    of footprints), and never above :func:`coverage_bound`.

    Parameters
    ----------
    problem : CoverageProblem
        As for :func:`coverage_bound`.

    Returns
    -------
    t : array
        Sample times (s).
    H_bound : array
        Upper bound on H(t_k).
    """
    grid, t, s0 = _setup(problem)
    d = reach_distance(t, problem.max_speed, problem.max_accel, s0)
    r = grid.radius
    area = math.pi * r * r + 2.0 * r * d
    mass = grid.mass.ravel()
    # A cell counts as reachable if any of it lies within d + r of the start.
    dist = _nearest_distance(grid, problem.start).ravel()
    order = np.argsort(dist, kind="stable")
    dist, mass = dist[order], mass[order]
    out = np.empty(len(t))
    cell_area = grid.cell_size**2
    last_n, cum = -1, np.zeros(1)
    for k, (dk, ak) in enumerate(zip(d, area, strict=True)):
        n = int(np.searchsorted(dist, dk + r, side="right"))
        if n != last_n:  # the reachable cells changed: re-sort their masses
            cum = np.concatenate([[0.0], np.cumsum(np.sort(mass[:n])[::-1])])
            last_n = n
        out[k] = float(np.interp(min(ak / cell_area, n), np.arange(n + 1.0), cum))
    return t, np.minimum(out, coverage_bound_curve(grid, t, problem.max_speed,
                                                   problem.max_accel, s0))


def travel_bound_curve(cell_mass: np.ndarray, cell_dist: np.ndarray, cell_area: float,
                       radius: float, path_length: np.ndarray, shell: float = 0.5,
                       tail: float = 1e-7) -> np.ndarray:
    r"""A bound that charges the travel out from the start: the most map mass a path of
    length L from the start can cover, when mass far from the start costs the flight to it.

    Every point of the path that lies farther than ρ − r from the start comes after the
    path's first crossing of that circle, on a sub-path of length at most L − (ρ − r), so
    the covered ground beyond ρ has area at most

    .. math:: g(ρ) = π r² + 2 r \max(0, L − ρ + r)

    (and none beyond L + r). With the plain bound's total area π r² + 2 r L this is a
    chain of nested capacity constraints on the covered area of each cell; the most mass
    under a chain of capacities is taken greedily in decreasing density (a polymatroid),
    which is what this function does, every L at once.

    Cells count at their nearest point to the start (``cell_dist``), and the capacities at
    every ``shell`` metres of ρ, both of which only loosen the bound: it stays a true upper
    bound. Cells lighter than ``tail`` of the total, lightest first, are not placed and
    their mass is added instead (a bound again, at most ``tail`` above).

    Parameters
    ----------
    cell_mass : array
        Mass of each cell (any shape), ≥ 0.
    cell_dist : array
        Distance from the start to each cell's nearest point (m), the shape of ``cell_mass``.
    cell_area : float
        Area of one cell (m²).
    radius : float
        Footprint radius r (m).
    path_length : array
        Path lengths L (m), one per time.
    shell : float
        Spacing of the capacity radii ρ (m), > 0.
    tail : float
        Fraction of the total mass left unplaced (added to the bound), ≥ 0.

    Returns
    -------
    array
        Upper bound on the covered mass for each L, the shape of ``path_length``.
    """
    m = np.asarray(cell_mass, float).ravel()
    dist = np.maximum(np.asarray(cell_dist, float).ravel(), 0.0)
    L = np.maximum(np.asarray(path_length, float), 0.0)
    order = np.argsort(m, kind="stable")[::-1]
    m, dist = m[order], dist[order]
    total = float(m.sum())
    # The lightest cells whose mass sums to at most tail·total are added, not placed.
    from_end = np.cumsum(m[::-1])[::-1]
    keep = int(np.searchsorted(-from_end, -tail * total, side="left")) if total > 0 else 0
    slack = float(from_end[keep]) if keep < len(m) else 0.0
    r = float(radius)
    # Row 0: the total area; row j ≥ 1: ground beyond ρ_j = (j − 1)·shell.
    n_shell = int(np.ceil((float(dist[:keep].max(initial=0.0))) / shell)) + 1
    rho = shell * np.arange(n_shell)
    full = math.pi * r * r + 2.0 * r * L
    cap = np.empty((n_shell + 1, len(L)))
    cap[0] = full
    cap[1:] = np.minimum(full[None, :], math.pi * r * r
                         + 2.0 * r * np.maximum(0.0, L[None, :] - rho[:, None] + r))
    # A cell lies in the sets ρ_j < its distance: rows 1 .. ceil(dist / shell).
    rows = np.minimum(np.ceil(dist / shell).astype(np.int64), n_shell)
    out = np.zeros(len(L))
    a = float(cell_area)
    for i in range(keep):
        take = np.minimum(a, cap[: rows[i] + 1].min(axis=0))
        take[dist[i] > L + r] = 0.0  # out of reach: no footprint gets there
        np.maximum(take, 0.0, out=take)
        cap[: rows[i] + 1] -= take
        out += (m[i] / a) * take
    return np.minimum(out + slack, total)


def coverage_bound_travel(problem, shell: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The bound with the travel out from the start charged (:func:`travel_bound_curve`),
    at every sample of a coverage problem; never above :func:`coverage_bound_reach`.

    Parameters
    ----------
    problem : CoverageProblem
        As for :func:`coverage_bound`.
    shell : float
        Spacing of the capacity radii (m); smaller is tighter and slower.

    Returns
    -------
    t : array
        Sample times (s).
    H_bound : array
        Upper bound on H(t_k).
    """
    grid, t, s0 = _setup(problem)
    dist = _nearest_distance(grid, problem.start)
    # The bound is non-decreasing in t: evaluated every 0.5 s and held from the next
    # evaluation back, it stays an upper bound at the samples in between.
    stride = max(1, int(round(0.5 / problem.sample_time)))
    idx = np.unique(np.concatenate([np.arange(0, len(t), stride), [len(t) - 1]]))
    L = reach_distance(t[idx], problem.max_speed, problem.max_accel, s0)
    coarse = travel_bound_curve(grid.mass, dist, grid.cell_size**2, grid.radius, L, shell)
    held = coarse[np.searchsorted(idx, np.arange(len(t)), side="left")]
    _, reach = coverage_bound_reach(problem)
    return t, np.minimum(held, reach)


def coverage_bound(problem) -> tuple[np.ndarray, np.ndarray]:
    """The bound on H at every sample of a coverage problem.

    Parameters
    ----------
    problem : CoverageProblem
        Map, footprint, limits, start, duration and metric grid
        (:class:`uavmission.planners.base.CoverageProblem`).

    Returns
    -------
    t : array
        Sample times k Ts, k = 0 .. K (s).
    H_bound : array
        Upper bound on H(t_k) (map mass on the metric grid, the units of H).
    """
    grid, t, s0 = _setup(problem)
    return t, coverage_bound_curve(grid, t, problem.max_speed, problem.max_accel, s0)


def coverage_bound_mean(problem) -> float:
    """Mean of the bound over [0, T] (trapezoid rule over the samples, divided by T), the
    same average as the run's mean coverage.

    Parameters
    ----------
    problem : CoverageProblem
        As for :func:`coverage_bound`.

    Returns
    -------
    float
        (1/T) ∫₀ᵀ H_bound(t) dt in map mass units.
    """
    t, h = coverage_bound(problem)
    if len(t) < 2:
        return float(h[0]) if len(h) else 0.0
    return float(np.trapezoid(h, t)) / float(problem.duration)


__all__ = ["coverage_bound", "coverage_bound_curve", "coverage_bound_mean",
           "coverage_bound_reach", "coverage_bound_travel", "travel_bound_curve",
           "reach_distance", "top_mass"]
