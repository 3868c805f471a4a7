"""What the MPC sees beyond its horizon, and its memory of where it has been.

* ``UncoveredField``: the uncovered map mass (the coverage grid's remaining cell masses)
  binned on a coarse grid of pitch σ and smoothed by a Gaussian of std σ,
  F(p) = Σ_b a_b exp(−|p − c_b|² / 2σ²). Only the heaviest bins are passed to the NLP (a
  fixed number of parameter slots), so F stays a smooth sum of exponentials for IPOPT; the
  NLP gets F as a density (units of h), the attractor's gate F / max F. The field also
  picks the attractor target: the component whose uncovered mass, discounted by distance,
  is largest, and inside it the coarse bin where the smoothed uncovered mass peaks.
* ``PastMemory``: past positions for P^B (2.14). ``reference`` keeps every position in its
  own slot (the thesis, 2.3.3); ``bounded`` merges a position into a kept one closer than
  the merge distance (the slot weight counts them) and hands the NLP only the kept points
  within reach of the horizon, nearest first, in a fixed number of slots.
"""

from __future__ import annotations

import math

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture

# Where unused slots sit: far enough that every exp() underflows to exactly 0.
FAR = 1.0e6


class UncoveredField:
    """Coarse, smoothed uncovered-mass field and attractor target from a CoverageGrid."""

    def __init__(self, grid: CoverageGrid, mixture: GaussianMixture, sigma: float,
                 n_bumps: int) -> None:
        self.sigma = float(sigma)
        self.n_bumps = int(n_bumps)
        ny, nx = grid.shape
        pitch = self.sigma
        per = max(1, int(round(pitch / grid.cell_size)))  # fine cells per coarse bin side
        self._col_starts = np.arange(0, nx, per)
        self._row_starts = np.arange(0, ny, per)
        cx = grid.bounds[0] + grid.cell_size * (self._col_starts + 0.5 * np.minimum(
            per, nx - self._col_starts))
        cy = grid.bounds[1] + grid.cell_size * (self._row_starts + 0.5 * np.minimum(
            per, ny - self._row_starts))
        gx, gy = np.meshgrid(cx, cy)
        self.centres = np.stack([gx.ravel(), gy.ravel()], axis=1)  # (nb, 2)
        # Each bin belongs to the component with the largest weighted density at its centre.
        self.labels = np.argmax(mixture.component_pdfs(self.centres), axis=1)
        self.n_components = mixture.n_components
        # The Gaussian smoothing of a regular grid is separable: K_y @ M @ K_x^T.
        self._kx = np.exp(-((cx[:, None] - cx[None, :]) ** 2) / (2.0 * self.sigma**2))
        self._ky = np.exp(-((cy[:, None] - cy[None, :]) ** 2) / (2.0 * self.sigma**2))
        self.masses = np.zeros(len(self.centres))
        self.smoothed = np.zeros(len(self.centres))
        self.scale = 0.0  # 1 / max smoothed (0 when nothing is left)

    def refresh(self, grid: CoverageGrid) -> None:
        """Rebin the grid's remaining mass (call after the grid changed)."""
        rem = grid.remaining()
        rows = np.add.reduceat(rem, self._row_starts, axis=0)
        coarse = np.add.reduceat(rows, self._col_starts, axis=1)
        self.masses = coarse.ravel()
        self.smoothed = (self._ky @ coarse @ self._kx.T).ravel()
        peak = float(np.max(self.smoothed)) if self.smoothed.size else 0.0
        self.scale = 1.0 / peak if peak > 0.0 else 0.0

    def bumps(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (n_bumps, 2), heights (n_bumps,)) for the NLP.

        Heights are densities, mass / (2π σ²): the bumps sum to the uncovered mass
        smoothed by the normalised Gaussian kernel, in the units of h.
        """
        order = np.argsort(-self.masses, kind="stable")[: self.n_bumps]
        xy = np.full((self.n_bumps, 2), FAR)
        a = np.zeros(self.n_bumps)
        xy[: len(order)] = self.centres[order]
        a[: len(order)] = self.masses[order] / (2.0 * np.pi * self.sigma**2)
        return xy, a

    def peak_density(self) -> float:
        """Largest smoothed uncovered density (mass / m²) over the bins."""
        if not self.smoothed.size:
            return 0.0
        return float(np.max(self.smoothed)) / (2.0 * np.pi * self.sigma**2)

    def value(self, points: np.ndarray) -> np.ndarray:
        """F at points (..., 2) using every bin (normalised, max over bins = 1)."""
        p = np.asarray(points, float)
        d2 = np.sum((p[..., None, :] - self.centres) ** 2, axis=-1)
        return np.exp(-d2 / (2.0 * self.sigma**2)) @ self.masses * self.scale

    def target(self, position: np.ndarray, distance_scale: float) -> np.ndarray | None:
        """Attractor target: best component by uncovered mass / (1 + d / scale)."""
        comp_mass = np.bincount(self.labels, weights=self.masses, minlength=self.n_components)
        if not np.any(comp_mass > 0):
            return None
        best_score, best_xy = -1.0, None
        for i in np.flatnonzero(comp_mass > 0):
            sel = self.labels == i
            m = self.masses[sel]
            centroid = m @ self.centres[sel] / m.sum()
            d = float(np.linalg.norm(centroid - position))
            score = comp_mass[i] / (1.0 + d / distance_scale)
            if score > best_score:
                # Inside the component aim at the smoothed peak, not the centroid: the
                # centroid of a ring of uncovered mass is the covered middle.
                idx = np.flatnonzero(sel)[np.argmax(self.smoothed[sel])]
                best_score, best_xy = score, self.centres[idx].copy()
        return best_xy


def _sq_dist(pts: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(len(centres), len(pts)) squared distances (x and y apart: a sum over a last axis of
    length 2 is several times slower)."""
    c = np.asarray(centres, float)
    dx = pts[None, :, 0] - c[:, None, 0]
    dy = pts[None, :, 1] - c[:, None, 1]
    return dx * dx + dy * dy


class PastMemory:
    """Past positions φ_0..φ_k for P^B (2.14), reference or bounded."""

    def __init__(self, mode: str, slots: int, merge_distance: float, reach: float,
                 capacity: int) -> None:
        self.mode = mode
        self.slots = int(slots)
        self.merge2 = float(merge_distance) ** 2 if mode == "bounded" else -1.0
        self.reach2 = float(reach) ** 2
        self._xy = np.empty((max(capacity, 16), 2))
        self._w = np.empty(max(capacity, 16))
        self.count = 0

    def add(self, position: np.ndarray) -> None:
        p = np.asarray(position, float)[:2]
        n = self.count
        if n and self.merge2 >= 0.0:
            d2 = np.sum((self._xy[:n] - p) ** 2, axis=1)
            i = int(np.argmin(d2))
            if d2[i] < self.merge2:
                self._w[i] += 1.0
                return
        if n == len(self._w):
            self._xy = np.concatenate([self._xy, np.empty_like(self._xy)])
            self._w = np.concatenate([self._w, np.empty_like(self._w)])
        self._xy[n] = p
        self._w[n] = 1.0
        self.count = n + 1

    def kept(self) -> tuple[np.ndarray, np.ndarray]:
        return self._xy[: self.count], self._w[: self.count]

    def stage_parameters(self, centres: np.ndarray, radii: np.ndarray, counts: tuple[int, ...],
                         near_to: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray, int]:
        """Per-stage slots (bounded mode): for stage j the kept points within radii[j] of
        centres[j] (the centre of φ_j's reachable disc), nearest first, counts[j] of them.
        "Nearest" is to ``near_to[j]`` when given (the warm start's φ_j, where the
        solution's φ_j most likely lies), else to centres[j].

        Returns (positions (Σ counts, 2), weights (Σ counts,), points dropped for lack of
        slots, summed over stages).
        """
        total = int(sum(counts))
        xy = np.full((total, 2), FAR)
        w = np.zeros(total)
        n = self.count
        if n == 0:
            return xy, w, 0
        pts = self._xy[:n]
        cnt = np.asarray(counts, int)
        # One (stages × points) pass: points outside stage j's disc get an infinite key.
        d2 = _sq_dist(pts, centres)
        inside = d2 <= np.asarray(radii)[:, None] ** 2
        key = d2 if near_to is None else _sq_dist(pts, near_to)
        key = np.where(inside, key, np.inf)
        width = min(int(cnt.max()), n)
        if width < n:
            take = np.argpartition(key, width - 1, axis=1)[:, :width]
        else:
            take = np.broadcast_to(np.arange(n), (len(cnt), n))
        ktake = np.take_along_axis(key, take, axis=1)
        order = np.argsort(ktake, axis=1, kind="stable")
        take = np.take_along_axis(take, order, axis=1)
        ktake = np.take_along_axis(ktake, order, axis=1)
        rank = np.arange(width)[None, :]
        keep = np.isfinite(ktake) & (rank < cnt[:, None])
        dropped = int(np.sum(np.maximum(inside.sum(axis=1) - cnt, 0)))
        starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        rows, cols = np.nonzero(keep)
        dest = starts[rows] + cols
        src = take[rows, cols]
        xy[dest] = pts[src]
        w[dest] = self._w[src]
        return xy, w, dropped

    def parameters(self, position: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(slot positions (S, 2), slot weights (S,), dropped count) for the NLP."""
        xy = np.full((self.slots, 2), FAR)
        w = np.zeros(self.slots)
        n = self.count
        if self.mode == "reference":
            if n > self.slots:
                raise ValueError("reference mode needs a slot per past position")
            xy[:n] = self._xy[:n]
            w[:n] = self._w[:n]
            return xy, w, 0
        d2 = np.sum((self._xy[:n] - np.asarray(position, float)[:2]) ** 2, axis=1)
        near = np.flatnonzero(d2 <= self.reach2)
        if len(near) > self.slots:
            near = near[np.argpartition(d2[near], self.slots - 1)[: self.slots]]
            dropped = int(np.count_nonzero(d2 <= self.reach2)) - self.slots
        else:
            dropped = 0
        xy[: len(near)] = self._xy[near]
        w[: len(near)] = self._w[near]
        return xy, w, dropped


def union_gain(grid: CoverageGrid, positions: np.ndarray) -> float:
    """Uncovered mass under the union of the footprints at ``positions`` (K, 2): what
    adding them to ``grid`` one by one would gain, without copying the grid (one
    vectorised pass over the cells near each position)."""
    pts = np.asarray(positions, float).reshape(-1, 2)
    ny, nx = grid.shape
    cs, r = grid.cell_size, grid.radius
    half = math.ceil(r / cs) + 1  # cells whose centre may lie within r (as CoverageGrid)
    off = np.arange(-half, half + 1)
    ci = np.floor((pts[:, 0] - grid.bounds[0]) / cs).astype(np.int64)[:, None] + off
    cj = np.floor((pts[:, 1] - grid.bounds[1]) / cs).astype(np.int64)[:, None] + off
    oki = (ci >= 0) & (ci < nx)
    okj = (cj >= 0) & (cj < ny)
    ci = np.clip(ci, 0, nx - 1)
    cj = np.clip(cj, 0, ny - 1)
    dx = grid.xs[ci] - pts[:, :1]
    dy = grid.ys[cj] - pts[:, 1:]
    inside = (dy[:, :, None] ** 2 + dx[:, None, :] ** 2 < r * r)
    inside &= okj[:, :, None] & oki[:, None, :]
    # The union, inside the bounding window of the cells touched (no sort, no grid copy).
    j0, i0 = int(cj.min()), int(ci.min())
    win = np.zeros((int(cj.max()) - j0 + 1, int(ci.max()) - i0 + 1), bool)
    win[np.broadcast_to((cj - j0)[:, :, None], inside.shape)[inside],
        np.broadcast_to((ci - i0)[:, None, :], inside.shape)[inside]] = True
    rows = slice(j0, j0 + win.shape[0])
    cols = slice(i0, i0 + win.shape[1])
    win &= ~grid.covered[rows, cols]
    return float(np.sum(grid.mass[rows, cols][win]))


def reach_radius(max_speed: float, horizon: int, sample_time: float, radius: float) -> float:
    """Distance within which a past footprint can overlap a predicted one: v N Ts + 2r."""
    return max_speed * horizon * sample_time + 2.0 * radius + 1e-9 * math.fabs(radius)
