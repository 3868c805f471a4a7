"""The coverage metric H_k (2.20) on a grid: map mass over the union of footprints.

The map h is integrated exactly (or nearly so) over each grid cell once; a footprint then
covers the cells whose centre lies inside its disc.  Adding a position only looks at the
cells of one disc's bounding window, so the cost per step does not grow with the grid or
with the mission length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.special import ndtr

from uavmission.core.mixture import GaussianMixture

Bounds = tuple[float, float, float, float]

# Refuse grids whose arrays would exceed a few hundred MB (bool + float64 per cell).
MAX_CELLS = 25_000_000
# Gauss-Legendre nodes per sub-interval for the x integral of a correlated component,
# the most sub-intervals per cell, and the largest temporary array (elements).
_GL_NODES = 4
_MAX_SUB = 64
_CHUNK_ELEMENTS = 4_000_000


def default_bounds(
    mixture: GaussianMixture,
    radius: float,
    points: np.ndarray | None = None,
    n_sigma: float = 3.0,
) -> Bounds:
    """Box holding every component's ``n_sigma`` ellipse and the given points, padded by r.

    The ``n_sigma`` ellipse of N(μ, Σ) reaches exactly μ_x ± n_sigma √Σ_xx in x (and likewise
    in y), so the box is tight around the ellipses.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    radius : float
        Footprint radius r (m), the padding on every side.
    points : numpy.ndarray or None, optional
        Positions (K, 2) the box must also hold (e.g. the start and the area's vertices).
    n_sigma : float, optional
        How many standard deviations of each component the box holds (default 3).

    Returns
    -------
    tuple of float
        ``(xmin, ymin, xmax, ymax)`` in metres.

    Raises
    ------
    ValueError
        If the mixture is not 2-D.
    """
    _check_2d(mixture)
    half = n_sigma * np.sqrt(np.stack([mixture.covs[:, 0, 0], mixture.covs[:, 1, 1]], axis=1))
    lo = np.min(mixture.means - half, axis=0)
    hi = np.max(mixture.means + half, axis=0)
    if points is not None:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if pts.size:
            lo = np.minimum(lo, pts.min(axis=0))
            hi = np.maximum(hi, pts.max(axis=0))
    r = float(radius)
    return float(lo[0] - r), float(lo[1] - r), float(hi[0] + r), float(hi[1] + r)


def _check_2d(mixture: GaussianMixture) -> None:
    if mixture.dim != 2:
        raise ValueError(f"coverage needs a 2-D map, got dimension {mixture.dim}")


def _grid_shape(bounds: Sequence[float], cell_size: float) -> tuple[int, int]:
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    if not all(math.isfinite(b) for b in (xmin, ymin, xmax, ymax)):
        raise ValueError("grid bounds must be finite")
    if not (xmax > xmin and ymax > ymin):
        raise ValueError("grid bounds need xmax > xmin and ymax > ymin")
    if not (math.isfinite(cell_size) and cell_size > 0):
        raise ValueError("cell_size must be positive")
    # The small slack keeps (xmax - xmin) an exact multiple from adding a sliver column.
    nx = max(1, math.ceil((xmax - xmin) / cell_size - 1e-9))
    ny = max(1, math.ceil((ymax - ymin) / cell_size - 1e-9))
    if nx * ny > MAX_CELLS:
        raise ValueError(
            f"coverage grid of {nx} x {ny} cells is too large (max {MAX_CELLS}); increase cell_size"
        )
    return ny, nx


def _component_cell_mass(
    mean: np.ndarray, cov: np.ndarray, x_edges: np.ndarray, y_edges: np.ndarray
) -> np.ndarray:
    """Probability of each grid cell under one Gaussian, shape (ny, nx).

    Uncorrelated: exact, a product of 1-D ndtr differences.
    Correlated: y | x is Gaussian, so the inner integral over [y0, y1] is an exact ndtr
    difference and only the outer x integral is numerical: Gauss-Legendre on sub-intervals
    no wider than half the scale on which the integrand varies in x (sigma_x, and
    sigma_{y|x} / |slope| for needle-like components).  Against dblquad: < 1e-10 of the
    component's mass typically, < 1e-6 for needles a thousandth of the cell wide.
    """
    sx = math.sqrt(cov[0, 0])
    sy = math.sqrt(cov[1, 1])
    if cov[0, 1] == 0.0:
        px = np.diff(ndtr((x_edges - mean[0]) / sx))
        py = np.diff(ndtr((y_edges - mean[1]) / sy))
        return np.outer(py, px)
    slope = cov[0, 1] / cov[0, 0]
    s_cond = math.sqrt(max(cov[1, 1] - cov[0, 1] * slope, 0.0))
    scale = min(sx, s_cond / abs(slope))
    widths = np.diff(x_edges)
    n_sub = min(_MAX_SUB, max(1, math.ceil(2.0 * float(np.max(widths)) / scale)))
    gx, gw = np.polynomial.legendre.leggauss(_GL_NODES)
    # Nodes in [0, 1] for every sub-interval of a cell, with weights summing to 1.
    u = ((np.arange(n_sub)[:, None] + 0.5 * (gx[None, :] + 1.0)) / n_sub).reshape(-1)
    uw = np.tile(0.5 * gw / n_sub, n_sub)
    out = np.empty((len(y_edges) - 1, len(widths)))
    cols = max(1, _CHUNK_ELEMENTS // (len(y_edges) * u.size))
    for i0 in range(0, len(widths), cols):
        w = widths[i0 : i0 + cols]
        x_nodes = x_edges[i0 : i0 + len(w), None] + w[:, None] * u[None, :]  # (c, q)
        z = (x_nodes - mean[0]) / sx
        dens_x = np.exp(-0.5 * z * z) / (sx * math.sqrt(2.0 * math.pi))
        m_cond = mean[1] + slope * (x_nodes - mean[0])
        cdf = ndtr((y_edges[:, None, None] - m_cond[None, :, :]) / s_cond)  # (ny+1, c, q)
        inner = np.diff(cdf, axis=0)
        out[:, i0 : i0 + cols] = np.einsum("jiq,iq,q->ji", inner, dens_x, uw) * w
    return out


def cell_masses(mixture: GaussianMixture, x_edges: np.ndarray, y_edges: np.ndarray) -> np.ndarray:
    r"""Integral of the (unnormalised) map over each grid cell.

    .. math::

        m_{ji} = \sum_{c=1}^{M} w_c \int_{x_i}^{x_{i+1}} \int_{y_j}^{y_{j+1}}
                 \mathcal{N}(\mathbf{p}; \boldsymbol{\mu}_c, \boldsymbol{\Sigma}_c)
                 \, dy \, dx

    Uncorrelated components are integrated exactly (products of normal CDF differences);
    correlated ones exactly in y given x and by Gauss-Legendre quadrature in x.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    x_edges : numpy.ndarray
        Cell edges in x, shape (nx + 1,), strictly increasing.
    y_edges : numpy.ndarray
        Cell edges in y, shape (ny + 1,), strictly increasing.

    Returns
    -------
    numpy.ndarray
        Cell masses, shape (ny, nx) (row j is y, column i is x).

    Raises
    ------
    ValueError
        If the edges do not increase or the mixture is not 2-D.
    """
    if np.any(np.diff(x_edges) <= 0) or np.any(np.diff(y_edges) <= 0):
        raise ValueError("cell edges must be strictly increasing")
    _check_2d(mixture)
    total = np.zeros((len(y_edges) - 1, len(x_edges) - 1))
    for w, mu, cov in zip(mixture.weights, mixture.means, mixture.covs, strict=True):
        total += w * _component_cell_mass(mu, cov, x_edges, y_edges)
    return total


class CoverageGrid:
    r"""Incremental coverage metric H_k (2.20): the map mass over the union of footprints.

    .. math::

        H_k(\boldsymbol{\Phi}_k) = \int_{\bigcup_{i=0}^{k} \mathcal{B}_r(\boldsymbol{\varphi}_i)}
                                   h(\mathbf{p}) \, d\mathbf{p}

    Cells of side ``cell_size`` tile ``bounds`` from (xmin, ymin) (the last row/column may
    reach past xmax/ymax).  ``mass`` (ny, nx) holds each cell's exact map mass; a position
    covers the cells whose centre is strictly within ``radius`` (the open disc (2.3)).
    The discretisation error of H therefore comes only from cells cut by the boundary of
    the union of footprints: every misclassified point lies within cell_size / √2 of it, so
    |H_grid − H| ≤ √2 · cell_size · L · max h (L the boundary length, at most 2πr per
    footprint, max h on the boundary); in practice lattice errors largely cancel and the
    error is far below this bound (both are tested).

    Positions may lie anywhere: a footprint partly or wholly outside the grid covers only
    its cells inside.  ``add`` touches only the cells of one disc's bounding window
    (``last_touched`` reports how many), never the whole grid.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1); its cell masses are integrated once, here.
    bounds : sequence of float
        ``(xmin, ymin, xmax, ymax)`` of the grid (m), e.g. from :func:`default_bounds`.
    cell_size : float
        Side of a square cell (m); the default in a mission is r / 10.
    radius : float
        Footprint radius r (m).

    Raises
    ------
    ValueError
        For a mixture that is not 2-D, bounds that are not finite or empty, a non-positive
        cell size or radius, or a grid of more than ``MAX_CELLS`` cells.
    """

    def __init__(
        self,
        mixture: GaussianMixture,
        bounds: Sequence[float],
        cell_size: float,
        radius: float,
    ) -> None:
        _check_2d(mixture)
        ny, nx = _grid_shape(bounds, cell_size)
        xmin, ymin = float(bounds[0]), float(bounds[1])
        x_edges = xmin + cell_size * np.arange(nx + 1)
        y_edges = ymin + cell_size * np.arange(ny + 1)
        self._setup(cell_masses(mixture, x_edges, y_edges), bounds, cell_size, radius)

    @classmethod
    def from_mass(
        cls, mass: np.ndarray, bounds: Sequence[float], cell_size: float, radius: float
    ) -> CoverageGrid:
        """A grid over an injected cell-mass array instead of a mixture (e.g. a uniform map).

        Parameters
        ----------
        mass : numpy.ndarray
            Cell masses, shape (ny, nx) as :func:`cell_masses` returns for ``bounds``; finite
            and non-negative.
        bounds : sequence of float
            ``(xmin, ymin, xmax, ymax)`` of the grid (m).
        cell_size : float
            Side of a square cell (m).
        radius : float
            Footprint radius r (m).

        Returns
        -------
        CoverageGrid
            A grid with nothing covered yet.

        Raises
        ------
        ValueError
            If ``mass`` does not have the grid's shape or holds a negative or non-finite value.
        """
        m = np.array(mass, dtype=float)
        shape = _grid_shape(bounds, cell_size)
        if m.shape != shape:
            raise ValueError(f"mass must have shape {shape} for these bounds, got {m.shape}")
        if not np.all(np.isfinite(m)) or np.any(m < 0):
            raise ValueError("cell masses must be finite and non-negative")
        grid = cls.__new__(cls)
        grid._setup(m, bounds, cell_size, radius)
        return grid

    def _setup(
        self, mass: np.ndarray, bounds: Sequence[float], cell_size: float, radius: float
    ) -> None:
        r = float(radius)
        if not (math.isfinite(r) and r > 0):
            raise ValueError("radius must be positive")
        self.bounds: Bounds = tuple(float(b) for b in bounds)  # type: ignore[assignment]
        self.cell_size = float(cell_size)
        self.radius = r
        self.mass = mass
        self.mass.setflags(write=False)
        ny, nx = mass.shape
        self.xs = self.bounds[0] + self.cell_size * (np.arange(nx) + 0.5)
        self.ys = self.bounds[1] + self.cell_size * (np.arange(ny) + 0.5)
        self.total_mass = float(np.sum(mass))
        # Half-width of the window of cells whose centre may lie within r of a position.
        self._half = math.ceil(r / self.cell_size) + 1
        self.covered = np.zeros(mass.shape, dtype=bool)
        self.covered_mass = 0.0
        self.last_touched = 0  # cells examined by the last add() (for cost tests)

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return self.mass.shape  # type: ignore[return-value]

    def _window(self, position: np.ndarray) -> tuple[slice, slice, np.ndarray] | None:
        """Slices of the cells that may be covered and their mask (centre within r)."""
        px, py = float(position[0]), float(position[1])
        ny, nx = self.mass.shape
        i = math.floor((px - self.bounds[0]) / self.cell_size)
        j = math.floor((py - self.bounds[1]) / self.cell_size)
        i0, i1 = max(i - self._half, 0), min(i + self._half + 1, nx)
        j0, j1 = max(j - self._half, 0), min(j + self._half + 1, ny)
        if i0 >= i1 or j0 >= j1:
            return None
        dx = self.xs[i0:i1] - px
        dy = self.ys[j0:j1] - py
        mask = dy[:, None] ** 2 + dx[None, :] ** 2 < self.radius**2
        return slice(j0, j1), slice(i0, i1), mask

    def add(self, position: np.ndarray) -> float:
        """Cover the footprint at ``position`` and return the mass it newly covers.

        H_k = H_{k−1} + (mass of the cells inside B_r(φ_k) not covered before), so the return
        value is H_k − H_{k−1} (2.20).

        Parameters
        ----------
        position : numpy.ndarray
            Horizontal position φ_k (2,), m.

        Returns
        -------
        float
            The newly covered mass (≥ 0).

        Raises
        ------
        ValueError
            If ``position`` is not a finite (2,) array.
        """
        p = np.asarray(position, dtype=float).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError("position must be a finite (2,) array")
        win = self._window(p)
        if win is None:
            self.last_touched = 0
            return 0.0
        rows, cols, mask = win
        self.last_touched = mask.size
        fresh = mask & ~self.covered[rows, cols]
        gained = float(np.sum(self.mass[rows, cols][fresh]))
        self.covered[rows, cols] |= mask
        self.covered_mass += gained
        return gained

    def add_path(self, positions: np.ndarray) -> np.ndarray:
        """Add positions in order and return H after each.

        Parameters
        ----------
        positions : numpy.ndarray
            Positions φ_0 … φ_{K−1}, shape (K, 2), m.

        Returns
        -------
        numpy.ndarray
            Cumulative covered mass H_k (2.20) after each position, shape (K,).
        """
        pts = np.asarray(positions, dtype=float).reshape(-1, 2)
        out = np.empty(len(pts))
        for k, p in enumerate(pts):
            self.add(p)
            out[k] = self.covered_mass
        return out

    def remaining(self) -> np.ndarray:
        """Map mass not yet covered, per cell.

        Returns
        -------
        numpy.ndarray
            Shape (ny, nx): ``mass`` where a cell is not covered, 0 where it is.
        """
        return np.where(self.covered, 0.0, self.mass)

    def copy(self) -> CoverageGrid:
        """An independent copy (it shares the read-only mass array).

        Returns
        -------
        CoverageGrid
            A grid with the same covered cells, which later ``add`` calls do not share.
        """
        other = CoverageGrid.__new__(CoverageGrid)
        other.__dict__.update(self.__dict__)
        other.covered = self.covered.copy()
        return other

    def reset(self) -> None:
        """Forget every covered cell (H back to 0)."""
        self.covered[:] = False
        self.covered_mass = 0.0
        self.last_touched = 0


def coverage_metric(
    mixture: GaussianMixture,
    positions: np.ndarray,
    radius: float,
    cell_size: float,
    bounds: Sequence[float] | None = None,
) -> np.ndarray:
    """Cumulative coverage H_k (2.20) of a trajectory, computed on a fresh grid.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    positions : numpy.ndarray
        Positions φ_0 … φ_{K−1}, shape (K, 2), m.
    radius : float
        Footprint radius r (m).
    cell_size : float
        Side of a grid cell (m).
    bounds : sequence of float or None, optional
        ``(xmin, ymin, xmax, ymax)`` of the grid; by default :func:`default_bounds` of the
        map and the positions.

    Returns
    -------
    numpy.ndarray
        H_k after each position, shape (K,).
    """
    pts = np.asarray(positions, dtype=float).reshape(-1, 2)
    if bounds is None:
        bounds = default_bounds(mixture, radius, pts)
    return CoverageGrid(mixture, bounds, cell_size, radius).add_path(pts)
