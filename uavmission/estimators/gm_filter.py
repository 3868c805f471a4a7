"""Gaussian-mixture Bayes filter of the thesis, chapter 3 (pure numpy, no I/O).

- :func:`detection_update` — the target was seen: (3.17)–(3.18) with the measurement
  model (3.31), weights in the log domain (logsumexp), so a component far from the
  measurement gets a tiny weight instead of a 0/0.
- :func:`not_seen_update` — the target was not in the footprint: the ideal likelihood
  (3.32) is approximated by a grid of equal Gaussians (3.33) on the cells of the
  rectangle that bounds every component's confidence ellipse (3.34), leaving out the
  cells whose centre lies in the footprint. Bypassed when no cell centre is inside.
- :func:`predict_linear` (3.21) with a process-noise mixture (M components → M·K) and
  :func:`predict_linearised` (3.28)–(3.29) for a nonlinear motion function.

Structure used for speed: every component of one measurement model shares C and R, so
the innovation covariance S, gain K and posterior covariance P⁺ are computed once per
prior component ("parent") and shared by its children (one per grid cell).

Array functions take and return ``(weights, means, covs)``; the public functions take
and return :class:`~uavmission.core.mixture.GaussianMixture`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import logsumexp
from scipy.stats import chi2

from uavmission.core.mixture import GaussianMixture
from uavmission.estimators import (
    DEFAULT_INSCRIBED_MASS,
    DEFAULT_NOT_SEEN_CELL_RADII,
    DEFAULT_NOT_SEEN_SECTORS,
)
from uavmission.estimators.reduction import (
    Components,
    logdet_entries,
    runnalls_reduce,
)

_LOG_2PI = float(np.log(2.0 * np.pi))
# The not-seen update does the reduction limit's merges among siblings down to this
# multiple of the limit; the global reduction does the rest in its exact order. 1.0: all of
# them (λ = 0, 200 components: filter 26.9 ms against 34.4 ms at 1.2; the search's P(found)
# on prior-drawn targets 0.328 / 0.578 against 0.335 / 0.579, within the ±0.01 a 1 mm
# change of the start gives, bench/bench_track.py).
LIMIT_HEADROOM = 1.0


def _sym(c: np.ndarray) -> np.ndarray:
    return 0.5 * (c + np.swapaxes(c, -1, -2))


def position_matrix(dim: int = 4) -> np.ndarray:
    """The position selector C_e = [I₂ 0] (3.42) for a state [x, y, vx, vy, ...].

    Parameters
    ----------
    dim : int, optional
        Dimension of the state (default 4).

    Returns
    -------
    numpy.ndarray
        Shape (2, dim).
    """
    c = np.zeros((2, dim))
    c[0, 0] = c[1, 1] = 1.0
    return c


# ----------------------------------------------------------------------------- Kalman core
@dataclass(frozen=True)
class ParentGains:
    r"""Per-parent quantities of the Kalman update (3.17), shared by all children of a parent.

    .. math::

        \mathbf{S} = \mathbf{C}\mathbf{P}\mathbf{C}^\top + \mathbf{R}, \quad
        \mathbf{K} = \mathbf{P}\mathbf{C}^\top\mathbf{S}^{-1}, \quad
        \mathbf{P}^+ = \mathbf{P} - \mathbf{K}\mathbf{S}\mathbf{K}^\top

    Parameters
    ----------
    S : numpy.ndarray
        Innovation covariances C P Cᵀ + R, shape (M, ny, ny).
    K : numpy.ndarray
        Gains P Cᵀ S⁻¹, shape (M, d, ny).
    P_post : numpy.ndarray
        Posterior covariances P⁺ (Joseph form), shape (M, d, d).
    S_chol : numpy.ndarray
        Cholesky factors of S, shape (M, ny, ny).
    log_norm : numpy.ndarray
        −½ log|2π S|, shape (M,).
    Cmu : numpy.ndarray
        Predicted measurements C μ, shape (M, ny).
    """

    S: np.ndarray  # (M, ny, ny) innovation covariance C P Cᵀ + R
    K: np.ndarray  # (M, d, ny) gain P Cᵀ S⁻¹
    P_post: np.ndarray  # (M, d, d) posterior covariance (Joseph form)
    S_chol: np.ndarray  # (M, ny, ny) Cholesky factor of S
    log_norm: np.ndarray  # (M,) −½ log|2π S|
    Cmu: np.ndarray  # (M, ny) predicted measurement C μ


def parent_gains(means: np.ndarray, covs: np.ndarray, C: np.ndarray, R: np.ndarray
                 ) -> ParentGains:
    """S, K and P⁺ of (3.17) once per component (vectorised).

    P⁺ is computed in Joseph form, (I − KC) P (I − KC)ᵀ + K R Kᵀ, which equals P − K S Kᵀ in
    exact arithmetic but stays symmetric positive definite under round-off.

    Parameters
    ----------
    means : numpy.ndarray
        Prior component means μ_l, shape (M, d).
    covs : numpy.ndarray
        Prior component covariances P_l, shape (M, d, d).
    C : numpy.ndarray
        Measurement matrix, shape (ny, d).
    R : numpy.ndarray
        Measurement noise covariance, shape (ny, ny).

    Returns
    -------
    ParentGains
        The per-component quantities.
    """
    P = np.asarray(covs, float)
    PCt = P @ C.T  # (M, d, ny)
    S = _sym(C @ PCt + R)
    L = np.linalg.cholesky(S)
    # K = P Cᵀ S⁻¹, solved (S is symmetric: K = (S⁻¹ C P)ᵀ).
    K = np.swapaxes(np.linalg.solve(S, np.swapaxes(PCt, 1, 2)), 1, 2)
    # Joseph form (I − K C) P (I − K C)ᵀ + K R Kᵀ: = P − K S Kᵀ in exact arithmetic,
    # but stays symmetric positive definite under round-off.
    I_KC = np.eye(P.shape[-1]) - K @ C
    P_post = _sym(I_KC @ P @ np.swapaxes(I_KC, 1, 2) + K @ R @ np.swapaxes(K, 1, 2))
    log_det = 2.0 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)
    ny = C.shape[0]
    return ParentGains(S, K, P_post, L, -0.5 * (ny * _LOG_2PI + log_det),
                       np.asarray(means, float) @ C.T)


def child_log_weights(weights: np.ndarray, gains: ParentGains, z: np.ndarray,
                      log_gamma: np.ndarray) -> np.ndarray:
    r"""Unnormalised log weights of the updated components (3.18).

    .. math::

        \log \bar{w}^s = \log w^l + \log \gamma^n
        + \log \mathcal{N}(\mathbf{z}_n; \mathbf{C}\boldsymbol{\mu}_l, \mathbf{S}_l),
        \qquad s = (l, n)

    Parameters
    ----------
    weights : numpy.ndarray
        Prior weights w^l, shape (M,).
    gains : ParentGains
        The parents' S, its Cholesky factor and C μ (:func:`parent_gains`).
    z : numpy.ndarray
        Effective measurements z_n = y − v̄_n, shape (N, ny).
    log_gamma : numpy.ndarray
        Log weights log γ^n of the likelihood's components, shape (N,).

    Returns
    -------
    numpy.ndarray
        Shape (M, N): row l, column n is child s = (l, n).
    """
    L = gains.S_chol
    if L.shape[-1] == 2:
        maha = _maha_2d(z, gains)
    else:
        e = z[None, :, :] - gains.Cmu[:, None, :]  # (M, N, ny) innovations e = z − Cμ
        sol = np.linalg.solve(L, np.swapaxes(e, 1, 2))  # (M, ny, N)
        maha = np.sum(sol * sol, axis=1)  # (M, N)
    with np.errstate(divide="ignore"):
        log_w = np.log(np.asarray(weights, float))
    return log_w[:, None] + log_gamma[None, :] + gains.log_norm[:, None] - 0.5 * maha


def _maha_2d(z: np.ndarray, gains: ParentGains) -> np.ndarray:
    """(z_n − Cμ_l)ᵀ S_l⁻¹ (z_n − Cμ_l), shape (M, N), for 2-D measurements.

    The quadratic form is expanded in the monomials [x², xy, y², x, y, 1] of z (taken about
    the centroid of z, so no large coordinates cancel): one (M, 6) @ (6, N) product instead
    of M·N element-wise solves — the not-seen update's hot spot (M parents × N cells).
    """
    ref = z.mean(axis=0)
    zr = z - ref
    m = gains.Cmu - ref  # (M, 2)
    # S⁻¹ = [[a, b], [b, c]] of the 2×2 innovation covariance.
    S = gains.S
    s00, s01, s11 = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = s00 * s11 - s01 * s01
    a, b, c = s11 / det, -s01 / det, s00 / det
    mx, my = m[:, 0], m[:, 1]
    coef = np.column_stack([a, 2.0 * b, c, -2.0 * (a * mx + b * my), -2.0 * (b * mx + c * my),
                            a * mx * mx + 2.0 * b * mx * my + c * my * my])  # (M, 6)
    x, y = zr[:, 0], zr[:, 1]
    mono = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)])  # (6, N)
    return np.maximum(coef @ mono, 0.0)


def kalman_mixture_update(weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
                          C: np.ndarray, R: np.ndarray, z: np.ndarray,
                          log_gamma: np.ndarray | None = None
                          ) -> tuple[Components, float]:
    r"""The Gaussian-mixture update (3.17)-(3.18) for a likelihood with common C and R.

    .. math::

        p(\mathbf{y} | \mathbf{x}) = \sum_{n=1}^{N} \gamma_n \,
        \mathcal{N}(\mathbf{z}_n; \mathbf{C}\mathbf{x}, \mathbf{R})

    Every prior component l and likelihood component n give the child s = N(l − 1) + n with
    mean μ_l + K_l (z_n − C μ_l), covariance P⁺_l and weight (3.18), normalised in the log
    domain.

    Parameters
    ----------
    weights : numpy.ndarray
        Prior weights, shape (M,).
    means : numpy.ndarray
        Prior means, shape (M, d).
    covs : numpy.ndarray
        Prior covariances, shape (M, d, d).
    C : numpy.ndarray
        Measurement matrix, shape (ny, d).
    R : numpy.ndarray
        Measurement noise covariance, shape (ny, ny).
    z : numpy.ndarray
        Effective measurements y − v̄_n, shape (N, ny) (or (ny,) for one).
    log_gamma : numpy.ndarray or None, optional
        log γ_n, shape (N,); None: all γ_n equal to 1.

    Returns
    -------
    components : Components
        The M·N posterior components, weights summing to one.
    log_evidence : float
        log p(y | Y_{k−1}), the log of the normaliser (3.9).
    """
    z = np.atleast_2d(np.asarray(z, float))
    lg = np.zeros(len(z)) if log_gamma is None else np.asarray(log_gamma, float)
    g = parent_gains(means, covs, C, R)
    lw = child_log_weights(weights, g, z, lg)  # (M, N)
    log_ev = float(logsumexp(lw))
    w = np.exp(lw - log_ev).reshape(-1)
    e = z[None, :, :] - g.Cmu[:, None, :]
    mu = np.asarray(means, float)[:, None, :] + np.einsum("mdy,mny->mnd", g.K, e)
    d = mu.shape[-1]
    P = np.broadcast_to(g.P_post[:, None], (len(g.S), len(z), d, d)).reshape(-1, d, d)
    return Components(w, mu.reshape(-1, d), P.copy()), log_ev


def detection_update(belief: GaussianMixture, measurement: np.ndarray, R: np.ndarray,
                     C: np.ndarray | None = None) -> GaussianMixture:
    r"""The update when the target was seen: (3.17)-(3.18) with the likelihood (3.31).

    .. math::

        p(\mathbf{y}_k | \boldsymbol{\varphi}_k^e) = \mathcal{N}(\mathbf{y}_k;
        \boldsymbol{\varphi}_k^e, \mathbf{R}_v)

    A one-component belief gives exactly the Kalman filter update.

    Parameters
    ----------
    belief : GaussianMixture
        The predicted belief over the target state.
    measurement : numpy.ndarray
        The measured target position y_k, shape (2,).
    R : numpy.ndarray
        Measurement noise covariance R_v, shape (2, 2).
    C : numpy.ndarray or None, optional
        Measurement matrix; None: :func:`position_matrix` of the belief's dimension.

    Returns
    -------
    GaussianMixture
        The updated belief, as many components as the prior.
    """
    C = position_matrix(belief.dim) if C is None else np.asarray(C, float)
    out, _ = kalman_mixture_update(belief.weights, belief.means, belief.covs, C,
                                   np.asarray(R, float), np.asarray(measurement, float)[None])
    return GaussianMixture(*out)


# ----------------------------------------------------------------------------- not seen
def inscribed_circle_cov(cell_size: float, inscribed_mass: float) -> float:
    r"""Variance σ² of the isotropic cell Gaussian whose inscribed circle holds a given mass.

    For N(0, σ² I₂), P(‖z‖ < ρ) = 1 − exp(−ρ²/2σ²); with ρ = cell/2 and the required mass q:

    .. math::

        \sigma^2 = \frac{\rho^2}{-2 \log(1 - q)}

    The thesis (3.5.1) chose q = 0.4 %.

    Parameters
    ----------
    cell_size : float
        Side s of a grid cell (m).
    inscribed_mass : float
        The mass q in (0, 1) inside the circle of radius s/2.

    Returns
    -------
    float
        σ² (m²).

    Raises
    ------
    ValueError
        If ``inscribed_mass`` is not in (0, 1).
    """
    if not 0.0 < inscribed_mass < 1.0:
        raise ValueError("inscribed_mass must be in (0, 1)")
    rho = 0.5 * cell_size
    return rho * rho / (-2.0 * np.log1p(-inscribed_mass))


def confidence_rectangle(means: np.ndarray, covs: np.ndarray, confidence: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    r"""Axis-aligned rectangle bounding every component's confidence ellipse (3.34).

    .. math::

        \mathcal{E}(\boldsymbol{\mu}, \boldsymbol{\Sigma}) = \{\mathbf{z} :
        (\mathbf{z} - \boldsymbol{\mu})^\top \boldsymbol{\Sigma}^{-1} (\mathbf{z} -
        \boldsymbol{\mu}) \le \chi^2_2\}

    Each ellipse reaches exactly μ_x ± √(χ²₂ Σ_xx) along x: the tightest axis-aligned box
    holding every ellipse (the thesis' Fig. 3.4 takes the vertices of each ellipse's own-axes
    rectangle, a box at least as large).

    Parameters
    ----------
    means : numpy.ndarray
        Position means, shape (M, 2).
    covs : numpy.ndarray
        Position covariances, shape (M, 2, 2).
    confidence : float
        Probability 1 − ε of each ellipse, e.g. 0.95.

    Returns
    -------
    lo : numpy.ndarray
        Lower-left corner, shape (2,).
    hi : numpy.ndarray
        Upper-right corner, shape (2,).
    """
    k2 = float(chi2.ppf(confidence, df=2))
    half = np.sqrt(k2 * np.diagonal(covs, axis1=1, axis2=2))  # (M, 2)
    return np.min(means - half, axis=0), np.max(means + half, axis=0)


@dataclass(frozen=True)
class NotSeenModel:
    r"""Settings of the grid approximation (3.33) of the not-seen likelihood (3.32).

    .. math::

        p(\mathbf{y}_k | \boldsymbol{\varphi}_k^e) \approx \sum_{n=1}^{M_y} \gamma_k \,
        \mathcal{N}(\mathbf{y}_k; \boldsymbol{\varphi}_k^e + \bar{\mathbf{v}}_k^n, \mathbf{R})

    Parameters
    ----------
    radius : float
        Footprint radius r (m).
    cell_size : float or None, optional
        Grid cell side s (m); None: r/2 (the thesis, 3.5.1, uses r).
    inscribed_mass : float, optional
        Mass of a cell Gaussian in the cell's inscribed circle (default
        :data:`~uavmission.estimators.DEFAULT_INSCRIBED_MASS`, 0.4, the mission's default).
    confidence : float, optional
        Probability of each component's ellipse (3.34) (default 0.95).
    margin_cells : int or None, optional
        Extra rings of cells around the rectangle; None: ⌈3σ / s⌉ (see :attr:`margin`).
    window_radii : float, optional
        Half-width of the explicit grid around the sensor in units of max(r, s), plus the
        margin (default 4, see :attr:`window`).
    area_matched : bool, optional
        Take away only πr² of flat level in all: each left-out cell keeps 1 − α of its
        Gaussian (see :attr:`hole_fraction`). Off by default (the thesis' grid); with s = r
        the 4 left-out cells cover 4 m² against the disc's π m² (bench/bench_filter.py).
    sectors : int, optional
        Angular sectors around the sensor into which each parent's children between r and
        r + max(r, s) are merged (default
        :data:`~uavmission.estimators.DEFAULT_NOT_SEEN_SECTORS`, 8; the thesis merges no
        children, an earlier version of this update used 4).
    outer_sectors : int, optional
        The same for the children beyond that band (default 8).
    """

    radius: float  # footprint radius r (m)
    cell_size: float | None = None  # grid cell side (m); None = r (thesis 3.5.1)
    inscribed_mass: float = DEFAULT_INSCRIBED_MASS  # mass of a cell Gaussian in its cell's
    # inscribed circle (the one default shared with the mission model)
    confidence: float = 0.95  # probability of each component's ellipse (3.34)
    margin_cells: int | None = None  # extra rings of cells; None = ceil(3σ / s)
    window_radii: float = 4.0  # explicit grid's half-width around the sensor, × max(r, s)
    area_matched: bool = False  # left-out cells take away πr² of flat level in all
    sectors: int = DEFAULT_NOT_SEEN_SECTORS  # sectors of the children's inner band
    outer_sectors: int = DEFAULT_NOT_SEEN_SECTORS  # sectors of the children's outer band

    @property
    def cell(self) -> float:
        """Grid cell side s (m): ``cell_size``, or :data:`DEFAULT_NOT_SEEN_CELL_RADII` × r
        (r/2) when that is None."""
        return (DEFAULT_NOT_SEEN_CELL_RADII * self.radius if self.cell_size is None
                else float(self.cell_size))

    @property
    def margin(self) -> int:
        """Rings of cells added around the rectangle (3.34).

        The sum of the cell Gaussians (3.33) only approximates a constant more than about
        3σ inside the grid's edge; without a margin the likelihood would fall off across
        the confidence region and pull the belief toward the rectangle's centre (with wide
        cell Gaussians more than the footprint's hole pushes it away). Default ceil(3σ/s).
        """
        if self.margin_cells is not None:
            return int(self.margin_cells)
        return int(np.ceil(3.0 * np.sqrt(self.cell_var) / self.cell - 1e-9))

    @property
    def window(self) -> float:
        """Half-width (m) of the explicit grid around the sensor: ``window_radii`` ×
        max(r, s) plus :attr:`margin` cells. Beyond it the lattice's cells are summed in
        closed form (:func:`lattice_sums`) as one group per parent, so the grid's cost does
        not grow with the belief's spread."""
        return self.window_radii * max(self.radius, self.cell) + self.margin * self.cell

    @property
    def hole_fraction(self) -> float:
        """α, the fraction of each left-out cell's Gaussian taken away: 1, or with
        ``area_matched`` πr² / (H s²) when the H left-out cells cover more than the disc."""
        if not self.area_matched:
            return 1.0
        h = len(hole_cells(self))
        return 1.0 if h == 0 else min(1.0, np.pi * self.radius**2 / (h * self.cell**2))

    @property
    def cell_var(self) -> float:
        """Variance σ² of a cell Gaussian (:func:`inscribed_circle_cov`)."""
        return inscribed_circle_cov(self.cell, self.inscribed_mass)


def _lattice_index_range(lo: np.ndarray, hi: np.ndarray, s: float, margin: int
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j) of the sensor-anchored lattice s(i + ½, j + ½) spanning [lo, hi]."""
    i_lo = np.floor(lo / s - 0.5).astype(int) - margin
    i_hi = np.ceil(hi / s - 0.5).astype(int) + margin
    return i_lo, i_hi


def _lattice_cells(i_lo: np.ndarray, i_hi: np.ndarray, s: float) -> np.ndarray:
    gx = s * (np.arange(i_lo[0], i_hi[0] + 1) + 0.5)
    gy = s * (np.arange(i_lo[1], i_hi[1] + 1) + 0.5)
    cx, cy = np.meshgrid(gx, gy, indexing="ij")
    return np.column_stack([cx.ravel(), cy.ravel()])


def hole_cells(model: NotSeenModel) -> np.ndarray:
    """Centres of the lattice cells inside the footprint, relative to the sensor.

    The lattice is anchored on the sensor (centres at s(i + ½, j + ½)); these are the cells
    (3.33) leaves without a Gaussian, whatever the grid's extent.

    Parameters
    ----------
    model : NotSeenModel
        Grid settings (radius, cell side).

    Returns
    -------
    numpy.ndarray
        Shape (H, 2), possibly (0, 2).
    """
    r, s = model.radius, model.cell
    i_lo, i_hi = _lattice_index_range(np.full(2, -r), np.full(2, r), s, 0)
    c = _lattice_cells(i_lo, i_hi, s)
    return c[np.sum(c * c, axis=1) < r * r]


def not_seen_grid(pos_means: np.ndarray, pos_covs: np.ndarray, sensor: np.ndarray,
                  model: NotSeenModel, window: float | None = None) -> tuple[np.ndarray, int]:
    """Centres of the explicit grid's cells outside the footprint, and the number left out.

    The lattice is anchored on the sensor position (cell centres at sensor + s(i + ½, j + ½)),
    so the left-out cells sit symmetrically in the footprint; the explicit grid covers the
    confidence rectangle (3.34) expanded to whole cells plus ``model.margin`` rings. The
    lattice itself is unbounded: :func:`not_seen_update` gives the cells beyond this grid
    their flat level in closed form (:func:`lattice_sums`).

    Parameters
    ----------
    pos_means : numpy.ndarray
        Position means of the components, shape (M, 2).
    pos_covs : numpy.ndarray
        Position covariances, shape (M, 2, 2).
    sensor : numpy.ndarray
        The UAV's position φ_k^p, shape (2,).
    model : NotSeenModel
        Grid settings.
    window : float or None, optional
        Clip the rectangle to the square of this half-width around the sensor (m).

    Returns
    -------
    centres : numpy.ndarray
        Centres of the cells carrying a Gaussian, shape (N, 2).
    left_out : int
        Cells whose centre lies inside the footprint (no Gaussian there).
    """
    s = model.cell
    sensor = np.asarray(sensor, float)
    lo, hi = confidence_rectangle(pos_means, pos_covs, model.confidence)
    if window is not None:
        lo = np.clip(lo, sensor - window, sensor + window)
        hi = np.clip(hi, sensor - window, sensor + window)
    centres = _lattice_cells(*_lattice_index_range(lo - sensor, hi - sensor, s, model.margin), s)
    inside = np.sum(centres**2, axis=1) < model.radius**2
    return centres[~inside] + sensor, int(np.count_nonzero(inside))


@dataclass(frozen=True)
class _Grid:
    """The explicit grid of :func:`not_seen_grid` (sensor-relative) and what the update
    derives from its cells alone, computed once per grid extent (:func:`_grid`)."""

    centres: np.ndarray  # (N, 2) cells outside the footprint
    left_out: int  # cells inside it
    group: np.ndarray  # (N,) each cell's group (_sector_bands)
    n_groups: int
    mono: np.ndarray  # (N, 6) the monomials [1, x, y, x², xy, y²] of each cell (_moment_sums)
    order: np.ndarray  # (N,) the cells sorted by group
    starts: np.ndarray  # (G',) where each non-empty group starts in that order
    filled: np.ndarray  # (G',) those groups


def _grid(model: NotSeenModel, lo: np.ndarray, hi: np.ndarray) -> _Grid:
    """The :class:`_Grid` over the sensor-relative rectangle [lo, hi] (3.34), from a cache
    keyed by its cell index range: in a search the window clips the rectangle to the same
    grid step after step. (Only for rectangles within the window, so every cached grid is
    small: :func:`not_seen_grid` builds its unclipped grids itself.)"""
    i_lo, i_hi = _lattice_index_range(lo, hi, model.cell, model.margin)
    return _grid_of_range(model, tuple(int(i) for i in i_lo), tuple(int(i) for i in i_hi))


@functools.lru_cache(maxsize=32)
def _grid_of_range(model: NotSeenModel, i_lo: tuple[int, ...], i_hi: tuple[int, ...]
                   ) -> _Grid:
    s = model.cell
    centres = _lattice_cells(np.array(i_lo), np.array(i_hi), s)
    inside = np.sum(centres**2, axis=1) < model.radius**2
    centres = centres[~inside]
    group, n_groups = _sector_bands(centres, model)
    order = np.argsort(group, kind="stable")
    filled, starts = np.unique(group[order], return_index=True)
    grid = _Grid(centres, int(np.count_nonzero(inside)), group, n_groups, _monomials(centres),
                 order, starts, filled)
    for a in (grid.centres, grid.group, grid.mono, grid.order, grid.starts, grid.filled):
        a.setflags(write=False)
    return grid


def lattice_sums(pos_means: np.ndarray, S: np.ndarray, cell: float, order: int = 2
                 ) -> np.ndarray:
    r"""Sums over the whole unbounded lattice of N(c; m, S) times 1, c and c cᵀ.

    The lattice is {s(i + ½, j + ½)} (sensor-relative coordinates). By Poisson summation,
    with f̂(ξ) = exp(−2πi ξᵀm − 2π² ξᵀSξ) the Fourier transform of N(·; m, S),

    .. math::

        \sum_n g(\mathbf{c}_n) = \frac{1}{s^2} \sum_{\mathbf{k} \in \mathbb{Z}^2}
        \hat{g}(\mathbf{k}/s) \, e^{2\pi i \mathbf{k}^\top \mathbf{o}/s}, \quad
        \hat{g} = \hat{f}, \ (\mathbf{m} - 2\pi i \mathbf{S}\boldsymbol{\xi}) \hat{f}, \
        (\mathbf{S} + \mathbf{m}\mathbf{m}^\top - 2\pi i (\mathbf{m}\boldsymbol{\xi}^\top
        \mathbf{S} + \mathbf{S}\boldsymbol{\xi}\mathbf{m}^\top) - 4\pi^2 \mathbf{S}
        \boldsymbol{\xi}\boldsymbol{\xi}^\top\mathbf{S}) \hat{f}

    with o = (s/2, s/2). The k = 0 term is the flat level 1/s² times the Gaussian's moments;
    the others are the lattice's ripple, exp(−2π² kᵀSk/s²): with S ⪰ σ² I (the cell
    Gaussian, q = 0.4: σ² ≈ 0.245 s²) the terms beyond |k_i| ≤ 2 are below 1e-18.

    Parameters
    ----------
    pos_means : numpy.ndarray
        Means m relative to the sensor, shape (M, 2).
    S : numpy.ndarray
        Covariances, shape (M, 2, 2).
    cell : float
        Lattice spacing s (m).
    order : int, optional
        Largest |k_i| kept (default 2).

    Returns
    -------
    numpy.ndarray
        Shape (M, 6): the sums of N, N x, N y, N x², N xy, N y².
    """
    k = np.arange(-order, order + 1, dtype=float)
    xi = np.stack(np.meshgrid(k, k, indexing="ij"), -1).reshape(-1, 2) / cell  # (F, 2)
    m = np.asarray(pos_means, float)
    quad = np.einsum("fi,mij,fj->mf", xi, S, xi)
    phase = 2.0 * np.pi * (xi @ np.full(2, 0.5 * cell))[None, :] - 2.0 * np.pi * (m @ xi.T)
    fh = np.exp(-2.0 * np.pi**2 * quad) * np.exp(1j * phase)  # (M, F)
    Sxi = np.einsum("mij,fj->mfi", S, xi)  # (M, F, 2)
    g1 = m[:, None, :] - 2j * np.pi * Sxi
    g2 = ((S + m[:, :, None] * m[:, None, :])[:, None]
          - 2j * np.pi * (m[:, None, :, None] * Sxi[:, :, None, :]
                          + Sxi[:, :, :, None] * m[:, None, None, :])
          - 4.0 * np.pi**2 * Sxi[:, :, :, None] * Sxi[:, :, None, :])
    t0 = np.sum(fh, axis=1)
    t1 = np.einsum("mf,mfi->mi", fh, g1)
    t2 = np.einsum("mf,mfij->mij", fh, g2)
    out = np.column_stack([t0, t1[:, 0], t1[:, 1], t2[:, 0, 0], t2[:, 0, 1], t2[:, 1, 1]])
    return out.real / (cell * cell)


@dataclass(frozen=True)
class NotSeenInfo:
    """What :func:`not_seen_update` did (for logging and tests).

    Parameters
    ----------
    bypassed : bool
        True when no cell centre was in the footprint (the update changed nothing).
    cells : int
        Grid cells carrying a Gaussian.
    left_out : int
        Cells inside the footprint (no Gaussian).
    expanded_parents : int
        Parents whose children were kept apart.
    children : int
        Components after the update, before any reduction.
    """

    bypassed: bool
    cells: int  # grid cells carrying a Gaussian
    left_out: int  # cells inside the footprint (no Gaussian)
    expanded_parents: int  # parents whose children were kept apart
    children: int  # components after the update, before any reduction


def _normalised_children(lw: np.ndarray, lw_far: np.ndarray, prune_weight: float
                         ) -> tuple[np.ndarray, float]:
    """Children's weights normalised over all children, near and far (3.18), in the log
    domain; those below ``prune_weight`` set to zero.  Returns (weights, log normaliser)."""
    top = max(float(np.max(lw)), float(np.max(lw_far, initial=-np.inf)))
    wc = np.exp(lw - top)
    log_norm = top + float(np.log(wc.sum() + np.exp(lw_far - top).sum()))
    wc *= np.exp(top - log_norm)
    wc[wc < prune_weight] = 0.0
    return wc, log_norm


# The groups of the not-seen children: angular sectors around the sensor (``sectors`` in the
# band within BAND_WIDTH × max(r, s) of the footprint's edge, ``outer_sectors`` beyond it)
# and the cells beyond the explicit grid (one more group).
BAND_WIDTH = 1.0


def _sector_bands(centres: np.ndarray, model: NotSeenModel) -> tuple[np.ndarray, int]:
    """The group of each cell (sensor-relative centres): ``model.sectors`` sectors in the
    inner band, from r to r + BAND_WIDTH·max(r, s), and ``model.outer_sectors`` beyond.
    Returns (group per cell, groups)."""
    r, s = model.radius, model.cell
    outer = np.linalg.norm(centres, axis=1) >= r + BAND_WIDTH * max(r, s)
    angle = np.arctan2(centres[:, 1], centres[:, 0]) + np.pi
    n_in, n_out = int(model.sectors), int(model.outer_sectors)
    inner = np.floor(angle / (2.0 * np.pi / n_in)).astype(int) % n_in
    beyond = n_in + np.floor(angle / (2.0 * np.pi / n_out)).astype(int) % n_out
    return np.where(outer, beyond, inner), n_in + n_out


def not_seen_update(belief: GaussianMixture, sensor: np.ndarray, model: NotSeenModel,
                    C: np.ndarray | None = None, *, collapse_threshold: float = 1e-3,
                    prune_weight: float = 1e-9, max_components: int | None = None
                    ) -> tuple[GaussianMixture, NotSeenInfo]:
    """The target was not in the footprint B_r(sensor): (3.17)–(3.18) with (3.33).

    Pseudo-measurement y = 0 with offsets v̄_n = −c_n, i.e. effective measurements z_n = c_n,
    all with γ equal and R = σ² I (σ² from ``model.inscribed_mass``), on the *unbounded*
    lattice anchored on the sensor, every cell but those inside the footprint: away from
    the footprint the likelihood is the flat level 1/s² everywhere, however wide the
    belief. The weights (3.18) of the children are computed and normalised in the log
    domain.

    Children of one parent share P⁺ and differ only in z_n, so any group of them merges
    (3.22) in closed form from the group's sums of γN(z_n; Cμ, S)·[1, z_n, z_n z_nᵀ]: mean
    μ + K(z̄ − Cμ), covariance P⁺ + K Cov(z) Kᵀ. So

    - the cells of the explicit grid (:func:`not_seen_grid`) are summed one by one, and all
      the cells beyond it at once: the whole lattice's sums in closed form
      (:func:`lattice_sums`) minus the grid's and the hole's;
    - the children are merged into groups: ``model.sectors`` sectors around the sensor in
      the band within r + ``BAND_WIDTH``·max(r, s), ``model.outer_sectors`` in the rest of
      the grid (the likelihood is flat away from the footprint), and the cells beyond the
      grid. Each group is a moment-preserving merge, so one update keeps the grid
      posterior's mean and covariance whatever the groups; but a merged group is a
      Gaussian that reaches back into the searched disc, and the next looks take that mass
      again: with 4 sectors and s = r the search's mean drifted 1.7 m from a particle
      filter's in 150 looks (bench/bench_filter.py). The inner band is at least
      r wide whatever the cell: a band a cell wide merges into a Gaussian spread along the
      footprint's edge, half of it inside the hole;
    - (a) a parent whose 99.9 % ellipse clears the left-out cells by 3σ sees the flat
      lattice level: kept unchanged, weight × its lattice sum, without grid or gains;
    - a parent keeps one component, the merge of all its children, when (c) its largest
      position variance is ≤ s², or (b) Runnalls' bound (3.23) of merging its groups,
      ½ (W log|Σ_merged| − Σ_G W_G log|Σ_G|), is below ``collapse_threshold``; otherwise
      its non-empty groups are kept.
    Children of normalised weight < ``prune_weight`` are dropped; with ``max_components``
    the merges down to ``LIMIT_HEADROOM`` × that limit are done among siblings first
    (:func:`reduce_groups`), and (d) when the mixture would hold that many components even
    with every live parent collapsed, those merges would leave one component per parent:
    every parent is collapsed at once.

    Parameters
    ----------
    belief : GaussianMixture
        The predicted belief over the target state.
    sensor : numpy.ndarray
        The UAV's position φ_k^p, the footprint's centre, shape (2,).
    model : NotSeenModel
        Grid settings (cell side, cell Gaussian, confidence, margin).
    C : numpy.ndarray or None, optional
        Position selector; None: :func:`position_matrix` of the belief's dimension.
    collapse_threshold : float, optional
        Runnalls' bound below which a parent's groups collapse into one component (b).
    prune_weight : float, optional
        Children of smaller normalised weight are dropped.
    max_components : int or None, optional
        The reduction's limit M_max; None: no merges toward a limit here.

    Returns
    -------
    belief : GaussianMixture
        The updated belief, weights summing to one (the input itself when bypassed).
    info : NotSeenInfo
        What the update did.
    """
    C = position_matrix(belief.dim) if C is None else np.asarray(C, float)
    sensor = np.asarray(sensor, float)
    # Sensor-relative coordinates throughout: the moments Σ γN z zᵀ − z̄ z̄ᵀ cancel nothing
    # large. The state offset whose position is the sensor:
    offset = C.T @ np.linalg.solve(C @ C.T, sensor)
    w_all, mu_in, P_in = belief.weights, belief.means, belief.covs
    pos_mu_all = (mu_in - offset) @ C.T
    pos_P_all = _sym(C @ P_in @ C.T)
    var = model.cell_var
    s = model.cell
    hole = hole_cells(model)
    if len(hole) == 0:
        return belief, NotSeenInfo(True, 0, 0, 0, belief.n_components)
    # (a) Parents far from the footprint see a flat likelihood: the lattice sum of cell
    # Gaussians there (1/s² to within the ripple, 2 exp(−2π²σ²/s²), both in lattice_sums),
    # so they stay as they are with their weight times that sum, and need neither grid nor
    # gains.
    lam_all = np.linalg.eigvalsh(pos_P_all)[:, -1]
    hole_reach = model.radius + s / np.sqrt(2.0) + 3.0 * np.sqrt(var)
    ell = np.sqrt(float(chi2.ppf(0.999, df=2)) * lam_all)
    far = np.linalg.norm(pos_mu_all, axis=1) - ell > hole_reach
    near_idx = np.flatnonzero(~far)
    if len(near_idx) == 0:
        return belief, NotSeenInfo(True, 0, len(hole), 0, belief.n_components)
    S_all = pos_P_all + var * np.eye(2)
    with np.errstate(divide="ignore"):
        log_w_all = np.log(w_all)
        lw_far = log_w_all[far] + np.log(lattice_sums(pos_mu_all[far], S_all[far], s)[:, 0])
    w0, mu0, P0 = w_all[near_idx], mu_in[near_idx] - offset, P_in[near_idx]
    pos_mu, pos_P, lam_max = pos_mu_all[near_idx], pos_P_all[near_idx], lam_all[near_idx]
    lo, hi = confidence_rectangle(pos_mu, pos_P, model.confidence)
    grid = _grid(model, np.clip(lo, -model.window, model.window),
                 np.clip(hi, -model.window, model.window))  # not_seen_grid, cached
    centres = grid.centres
    g = parent_gains(mu0, P0, C, var * np.eye(C.shape[0]))
    # Per parent, relative to its weight: γN(c_n; Cμ, S) on the grid's cells and the hole's.
    lw_rel = child_log_weights(np.ones(len(w0)), g, centres, np.zeros(len(centres)))
    a_grid = np.exp(lw_rel)  # (M_near, N)
    a_hole = np.exp(child_log_weights(np.ones(len(w0)), g, hole, np.zeros(len(hole))))
    # The cells beyond the grid: the whole lattice minus the grid and the hole.
    beyond = (lattice_sums(pos_mu, g.S, s) - _moment_sums(a_grid, centres, grid.mono)
              - _moment_sums(a_hole, hole))
    total = np.sum(a_grid, axis=1) + beyond[:, 0]
    # Round-off of the subtraction: a few 1e-16 of the lattice's sum; below this it is none.
    beyond_ok = beyond[:, 0] > 1e-12 * (total + np.sum(a_hole, axis=1))
    keep_hole = 1.0 - model.hole_fraction
    if keep_hole > 0.0:
        # The hole's cells keep 1 − α of their Gaussian: children like the grid's.
        centres = np.concatenate([centres, hole])
        lw_rel = np.concatenate([lw_rel, np.log(keep_hole) + np.log(a_hole)], axis=1)
    with np.errstate(divide="ignore"):
        lw = np.log(w0)[:, None] + lw_rel
        lw_beyond = np.where(beyond_ok, np.log(w0) + np.log(np.where(beyond_ok, beyond[:, 0],
                                                                       1.0)), -np.inf)
    wc, log_norm = _normalised_children(lw, np.concatenate([lw_far, lw_beyond]), prune_weight)
    w_beyond = np.exp(lw_beyond - log_norm)
    w_beyond[w_beyond < prune_weight] = 0.0
    if keep_hole > 0.0:
        group, n_grid_groups = _sector_bands(centres, model)
        sums = _group_sums(wc, centres, group, n_grid_groups)  # (M_near, 6, G)
    else:
        sums = _grid_group_sums(wc, grid)
    # The beyond-the-grid group, its sums scaled to the normalised weight.
    scale = np.where(beyond_ok, w_beyond / np.where(beyond_ok, beyond[:, 0], 1.0), 0.0)
    sums = np.concatenate([sums, (beyond * scale[:, None])[:, :, None]], axis=2)

    W = sums[:, 0].sum(axis=1)
    smooth = lam_max <= s * s  # (c)
    live = W > 0
    _, mu_all, P_all = _sums_to_components(sums.sum(axis=2, keepdims=True), g, mu0)
    mu_all, P_all = mu_all[:, 0], P_all[:, 0]
    cand = np.flatnonzero(~smooth & live)
    w_far = np.exp(lw_far - log_norm)
    if (max_components is not None and len(w_far) + int(np.count_nonzero(live))
            >= int(np.ceil(LIMIT_HEADROOM * max_components))):
        # (d) Even with every live parent collapsed the mixture holds the limit or more:
        # the limit's merges among siblings (reduce_groups) would then merge every split
        # parent's groups, pair by pair, down to one (the excess is at least the number of
        # merges its rows allow). That one is the merge of all its children, collapsed here
        # at once: the same moments, equal up to round-off (the 150-step searches of the
        # two thesis examples at λ = 0: components within 4e-11 of the pairwise merges').
        cand = cand[:0]
    expand = np.zeros(0, int)
    if len(cand):
        gw, mu_g, P_g = _sums_to_components(sums[cand], g, mu0, cand)
        # (b) Runnalls' group bound of merging the groups into one, ½ (W log|Σ| − Σ W_G log|Σ_G|).
        _, ld_all = np.linalg.slogdet(P_all[cand])
        _, ld_g = np.linalg.slogdet(P_g)
        cost = 0.5 * (W[cand] * ld_all - np.sum(gw * np.where(gw > 0, ld_g, 0.0), axis=1))
        split = cost >= collapse_threshold
        expand = cand[split]
    collapse = live.copy()
    collapse[expand] = False
    out_w = [w_far, W[collapse]]
    out_mu = [mu_in[far], mu_all[collapse] + offset]
    out_P = [P_in[far], P_all[collapse]]
    if len(expand):
        # Algorithm 1's threshold rule inside each parent first (its groups, batched over
        # parents), and the limit's merges among siblings down to LIMIT_HEADROOM × the
        # limit: one vectorised pass instead of one O(M) update each.
        n_out = len(w_far) + int(np.count_nonzero(collapse)) + int(np.count_nonzero(gw[split]))
        excess = (0 if max_components is None
                  else max(n_out - int(np.ceil(LIMIT_HEADROOM * max_components)), 0))
        gw_e, mu_e, P_e = reduce_groups(gw[split], mu_g[split], P_g[split],
                                        collapse_threshold, excess)
        keep = gw_e > 0
        out_w.append(gw_e[keep])
        out_mu.append(mu_e[keep] + offset)
        out_P.append(P_e[keep])
    w = np.concatenate(out_w)
    ok = w > 0
    mix = GaussianMixture(w[ok] / w[ok].sum(), np.concatenate(out_mu)[ok],
                          np.concatenate(out_P)[ok])
    return mix, NotSeenInfo(False, len(centres), len(hole), len(expand), mix.n_components)


def reduce_groups(w: np.ndarray, mu: np.ndarray, P: np.ndarray, threshold: float,
                  excess: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runnalls' thresholded reduction within each row: weights (R, G), means (R, G, d),
    covariances (R, G, d, d); a zero weight marks an empty slot.

    Each pass merges, in every row at once, the row's least-cost pair (3.23) if that cost
    is below ``threshold`` (weights as given: normalised over the whole mixture, like the
    global reduction's) — and, while ``excess`` > 0 (the mixture holds that many components
    more than the reduction's limit), also the rows' cheapest pairs above the threshold,
    least cost first, one merge per unit of excess: the limit's merges done among siblings,
    in a vectorised pass, instead of one O(M) global merge each. It stops when no row
    merges.

    The slots are held field-major (:class:`_SlotFields`): every gather of a pass is one
    fancy-indexing call for all fields, and the costs and merges are the arithmetic of
    :func:`~uavmission.estimators.reduction.runnalls_cost` and
    :func:`~uavmission.estimators.reduction.pair_merge` entry by entry (the same numbers).

    Parameters
    ----------
    w : numpy.ndarray
        Weights, shape (R, G); 0 marks an empty slot.
    mu : numpy.ndarray
        Means, shape (R, G, d).
    P : numpy.ndarray
        Covariances, shape (R, G, d, d).
    threshold : float
        λ of Algorithm 1: pairs cheaper than this (3.23) are merged.
    excess : int, optional
        Merges still needed to reach the reduction's limit (default 0).

    Returns
    -------
    w, mu, P : numpy.ndarray
        Copies of the inputs after the merges: merged-away slots at weight 0, each merge
        (3.22) in its pair's first slot.
    """
    R, G = w.shape
    # Exactly symmetric covariances (the not-seen update's) need only their lower triangle.
    f = _SlotFields(mu.shape[-1], symmetric=bool(np.array_equal(P, np.swapaxes(P, -1, -2))))
    # Field-major and flat: slot (row r, group g) is column r·G + g, and every gather below
    # is one take of contiguous columns (strided entry views are many times slower).
    X = f.pack(w, mu, P).reshape(-1, R * G)  # (F, R·G)
    n_cost = f.n_cost
    ia, ib, pair, others = _pair_tables(G)
    rows = np.arange(R)
    active = np.ones(R, dtype=bool)
    live = X[0] > 0
    # log|Σ| per slot, kept up to date after each merge (not recomputed per pair).
    ld = np.zeros(R * G)
    ld[live] = f.logdet(X[:n_cost, live])
    # The table is built once, for the pairs of two live slots; after a merge into slot a
    # (slot b emptied) only a's pairs change and b's become inf: G − 1 costs per merge,
    # not all ½G(G − 1) again.
    si = (rows[:, None] * G + ia).ravel()
    sj = (rows[:, None] * G + ib).ravel()
    ok = live[si] & live[sj]
    si, sj = si[ok], sj[ok]
    cost = np.full((R, len(ia)), np.inf)
    cost.reshape(-1)[ok] = f.cost(X[:n_cost].take(si, axis=1), X[:n_cost].take(sj, axis=1),
                                  ld[si], ld[sj])
    for _ in range(G - 1):
        r = rows[active]
        if len(r) == 0:
            break
        k = np.argmin(cost[r], axis=1)
        best = cost[r, k]
        go = best < threshold
        if excess > int(np.count_nonzero(go)):
            # The limit still needs merges: the cheapest of the rows' best pairs as well.
            extra = np.flatnonzero(~go & np.isfinite(best))
            need = excess - int(np.count_nonzero(go))
            if len(extra) > need:
                extra = extra[np.argpartition(best[extra], need - 1)[:need]]
            go[extra] = True
        excess = max(excess - int(np.count_nonzero(go)), 0)
        active[r[~go]] = False
        r, k = r[go], k[go]
        if len(r) == 0:
            break
        a, b = ia[k], ib[k]
        sa, sb = r * G + a, r * G + b
        merged = f.merge(X.take(sa, axis=1), X.take(sb, axis=1))  # (3.22), into slot a
        X[:, sa] = merged
        ld[sa] = ld_a = f.logdet(merged)
        X[0, sb] = 0.0
        cost[r[:, None], pair[b[:, None], others[b]]] = np.inf
        # The new pairs (a, o) with the live slots o of each merged row, a first.
        oa = others[a]  # (n, G − 1)
        so = r[:, None] * G + oa
        ok = X[0].take(so) > 0
        n_row, so = np.nonzero(ok)[0], so[ok]
        new = np.full(oa.shape, np.inf)
        new[ok] = f.cost(merged[:n_cost].take(n_row, axis=1), X[:n_cost].take(so, axis=1),
                         ld_a[n_row], ld[so])
        cost[r[:, None], pair[a[:, None], oa]] = new
    return f.unpack(X.reshape(-1, R, G), P)


@functools.lru_cache(maxsize=8)
def _pair_tables(G: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The slot pairs of a row of G slots, for :func:`reduce_groups` (cached per G).

    Returns (ia, ib), the pairs i < j; pair (G, G), the column of the pair {i, j} in the
    cost table (the diagonal unused); others (G, G − 1), the slots other than each slot.
    """
    ia, ib = np.triu_indices(G, k=1)
    pair = np.zeros((G, G), dtype=int)
    pair[ia, ib] = pair[ib, ia] = np.arange(len(ia))
    others = np.array([np.delete(np.arange(G), i) for i in range(G)]).reshape(G, G - 1)
    for a in (ia, ib, pair, others):
        a.setflags(write=False)
    return ia, ib, pair, others


class _SlotFields:
    """Mixture slots stored field-major for :func:`reduce_groups`: one array (F, ...) whose
    fields are the weight, the d mean entries, the covariance's lower triangle (row by row)
    and then, unless the covariances are exactly symmetric, its strict upper triangle.

    The cost (3.23) reads only the first :attr:`n_cost` fields (weight, mean, lower
    triangle), as :func:`~uavmission.estimators.reduction.runnalls_cost` reads the lower
    triangle; the merge (3.22) reads both triangles, as
    :func:`~uavmission.estimators.reduction.pair_merge`'s symmetrisation does (of exactly
    symmetric matrices it gives the lower triangle's entries unchanged). Both work on all
    the triangle's entries at once (one operation on a (T, ...) block, not one per entry),
    with the element-wise arithmetic of those functions.
    """

    def __init__(self, d: int, symmetric: bool = False) -> None:
        self.d = d
        self.symmetric = symmetric
        low = [(k, l) for k in range(d) for l in range(k + 1)]
        off = [(k, l) for k, l in low if l != k]
        self.entries = low if symmetric else low + [(l, k) for k, l in off]
        self.n_cost = 1 + d + len(low)
        self.low = slice(1 + d, self.n_cost)  # the lower triangle's fields
        self.k = np.array([k for k, _ in low])  # each lower entry's row and column
        self.l = np.array([l for _, l in low])
        # The strict lower entries (positions within the triangle) and their mirror fields.
        self.off = np.array([n for n, (k, l) in enumerate(low) if l != k], dtype=int)
        self.up = slice(self.n_cost, 1 + d + len(self.entries))
        self.index = {kl: 1 + d + n for n, kl in enumerate(self.entries)}
        if symmetric:
            self.index.update({(l, k): self.index[(k, l)] for k, l in low})

    def pack(self, w: np.ndarray, mu: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The fields of slots given as weights (...), means (..., d), covariances (..., d, d)."""
        d = self.d
        X = np.empty((1 + d + len(self.entries), *w.shape))
        X[0] = w
        X[1:1 + d] = np.moveaxis(mu, -1, 0)
        for k, l in self.entries:
            X[self.index[(k, l)]] = P[..., k, l]
        return X

    def unpack(self, X: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights, means and covariances of the fields (a copy of ``P`` filled in)."""
        d = self.d
        Pout = np.empty_like(P)
        for (k, l), n in self.index.items():
            Pout[..., k, l] = X[n]
        return X[0].copy(), np.moveaxis(X[1:1 + d], 0, -1).copy(), Pout

    def logdet(self, X: np.ndarray) -> np.ndarray:
        """log|Σ| of the slots (:func:`~uavmission.estimators.reduction.spd_logdet`)."""
        return self._logdet_low(X[self.low])

    def _logdet_low(self, low: np.ndarray) -> np.ndarray:
        d = self.d
        return logdet_entries([[low[k * (k + 1) // 2 + l] if l <= k else None
                                for l in range(d)] for k in range(d)])

    def cost(self, Xi: np.ndarray, Xj: np.ndarray, ldi: np.ndarray, ldj: np.ndarray
             ) -> np.ndarray:
        """(3.23) of the slot pairs (i, j): runnalls_cost's arithmetic, entry by entry."""
        d = self.d
        wi, wj = Xi[0], Xj[0]
        wsum = wi + wj
        a = wi / wsum
        b = wj / wsum
        ab = a * b
        dm = Xi[1:1 + d] - Xj[1:1 + d]
        # a Σ_i + b Σ_j + a b (μ_i − μ_j)(μ_i − μ_j)ᵀ on the lower triangle (3.22)
        ldm = self._logdet_low(a * Xi[self.low] + b * Xj[self.low]
                               + ab * dm[self.k] * dm[self.l])
        return np.maximum(0.5 * ((wi + wj) * ldm - wi * ldi - wj * ldj), 0.0)

    def merge(self, Xi: np.ndarray, Xj: np.ndarray) -> np.ndarray:
        """(3.22) of the slot pairs (i, j): pair_merge's arithmetic, entry by entry."""
        d = self.d
        out = np.empty_like(Xi)
        wi, wj = Xi[0], Xj[0]
        wsum = wi + wj
        a = wi / wsum
        b = wj / wsum
        ab = a * b
        out[0] = wsum
        out[1:1 + d] = a * Xi[1:1 + d] + b * Xj[1:1 + d]
        dm = Xi[1:1 + d] - Xj[1:1 + d]
        # Σ = a Σ_i + b Σ_j + a b (μ_i − μ_j)(μ_i − μ_j)ᵀ
        low = a * Xi[self.low] + b * Xj[self.low] + ab * (dm[self.k] * dm[self.l])
        if not self.symmetric:
            # pair_merge's symmetrisation ½(Σ + Σᵀ) of the strict lower entries
            k, l = self.k[self.off], self.l[self.off]
            up = a * Xi[self.up] + b * Xj[self.up] + ab * (dm[l] * dm[k])
            low[self.off] = 0.5 * (low[self.off] + up)
            out[self.up] = low[self.off]
        out[self.low] = low
        return out


def _monomials(centres: np.ndarray) -> np.ndarray:
    """[1, x, y, x², xy, y²] of each cell (N, 2), shape (N, 6)."""
    x, y = centres[:, 0], centres[:, 1]
    return np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])


def _moment_sums(a: np.ndarray, centres: np.ndarray, mono: np.ndarray | None = None
                 ) -> np.ndarray:
    """Per row of weights a (P, N) over cells (N, 2): Σ a, Σ a x, Σ a y, Σ a x², Σ a xy,
    Σ a y², shape (P, 6) (``mono``: the cells' :func:`_monomials`, when known)."""
    return a @ (_monomials(centres) if mono is None else mono)


def _group_monomials(centres: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """The cells' :func:`_monomials` split by group: column k·G + g is monomial k on the
    cells of group g and 0 elsewhere, shape (N, 6G)."""
    one_hot = np.zeros((len(centres), n_groups))
    one_hot[np.arange(len(centres)), group] = 1.0
    cx, cy = centres[:, 0:1], centres[:, 1:2]
    return np.concatenate([one_hot, one_hot * cx, one_hot * cy, one_hot * (cx * cx),
                           one_hot * (cx * cy), one_hot * (cy * cy)], axis=1)


def _group_sums(wc: np.ndarray, centres: np.ndarray, group: np.ndarray, n_groups: int
                ) -> np.ndarray:
    """Each parent's sums of w, w z, w z zᵀ within each group of cells, shape (P, 6, G)."""
    # One product (P, N) @ (N, 6G) for the six moment sums (one BLAS call, not six).
    return (wc @ _group_monomials(centres, group, n_groups)).reshape(len(wc), 6, n_groups)


def _grid_group_sums(wc: np.ndarray, grid: _Grid) -> np.ndarray:
    """:func:`_group_sums` on the cells of a :class:`_Grid`: one small product per group,
    (P, N_g) @ (N_g, 6) on its run of the group-sorted cells — N·6 products in all, not the
    dense product's N·6G, and each small enough for a single-threaded BLAS call (the
    threads of the large one are slow on a loaded machine)."""
    ws = wc[:, grid.order]
    ms = grid.mono[grid.order]
    out = np.zeros((len(wc), 6, grid.n_groups))
    ends = [*grid.starts[1:], len(grid.order)]
    for g, a, b in zip(grid.filled, grid.starts, ends, strict=True):
        out[:, :, g] = ws[:, a:b] @ ms[a:b]
    return out


def _sums_to_components(sums: np.ndarray, g: ParentGains, mu0: np.ndarray,
                        parents: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moment-preserving merge (3.22) of each parent's children within each group.

    Children of parent l share P⁺_l and have means μ_l + K_l (z_n − Cμ_l); a group G merges
    to mean μ_l + K_l (z̄_G − Cμ_l) and covariance P⁺_l + K_l Cov_G(z) K_lᵀ, from the group's
    sums (P, 6, G) (:func:`_group_sums`). Returns the group weights (P, G), means (P, G, d)
    and covariances (P, G, d, d) (empty groups get P⁺_l).
    """
    idx = np.arange(len(mu0)) if parents is None else parents
    gw = sums[:, 0]  # (P, G)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(gw > 0, 1.0 / gw, 0.0)
    mx, my = sums[:, 1] * inv, sums[:, 2] * inv
    sxx = sums[:, 3] * inv - mx * mx
    sxy = sums[:, 4] * inv - mx * my
    syy = sums[:, 5] * inv - my * my
    # Clip round-off of E[zzᵀ] − z̄z̄ᵀ (a single-cell group has zero spread) to a
    # positive semi-definite 2×2: non-negative variances, |sxy| ≤ √(sxx syy).
    sxx, syy = np.maximum(sxx, 0.0), np.maximum(syy, 0.0)
    lim = np.sqrt(sxx * syy)
    sxy = np.clip(sxy, -lim, lim)
    K = g.K[idx]  # (P, d, 2)
    Cmu = g.Cmu[idx]
    # K (z̄ − Cμ) and K Cov(z) Kᵀ written out over the two measurement axes y, z: the
    # products and sums in einsum's order ("pdy,pky->pkd", "pdy,pkyz,pez->pkde"), so the
    # numbers are the same, without its generic loop.
    e = (mx - Cmu[:, 0:1], my - Cmu[:, 1:2])  # (P, G) each: z̄ − Cμ
    zcov = ((sxx, sxy), (sxy, syy))
    Kd = [K[:, None, :, y] for y in range(2)]  # (P, 1, d): K's column y, as rows d
    Ke = [K[:, None, None, :, y] for y in range(2)]  # (P, 1, 1, d): as columns e
    mu = mu0[idx][:, None, :] + (Kd[0] * e[0][..., None] + Kd[1] * e[1][..., None])
    quad = 0.0
    for y in range(2):
        for z in range(2):
            quad = quad + Kd[y][..., None] * zcov[y][z][..., None, None] * Ke[z]
    P = g.P_post[idx][:, None] + quad
    return gw, mu, _sym(P)


# ----------------------------------------------------------------------------- prediction
@dataclass(frozen=True)
class ProcessNoise:
    r"""The disturbance mixture (3.25).

    .. math::

        p(\mathbf{w}_k) = \sum_{m=1}^{M_x} \beta^m \, \mathcal{N}(\mathbf{w}_k;
        \bar{\mathbf{w}}^m, \mathbf{Q}^m)

    Parameters
    ----------
    weights : numpy.ndarray
        Weights β, shape (K,) (normalised when used).
    means : numpy.ndarray
        Means w̄, shape (K, d).
    covs : numpy.ndarray
        Covariances Q, shape (K, d, d).
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray

    @classmethod
    def gaussian(cls, mean: np.ndarray, cov: np.ndarray) -> ProcessNoise:
        """A one-component noise N(mean, cov).

        Parameters
        ----------
        mean : numpy.ndarray
            Mean w̄, shape (d,).
        cov : numpy.ndarray
            Covariance Q, shape (d, d).

        Returns
        -------
        ProcessNoise
            Weight 1, the given mean and covariance.
        """
        return cls(np.ones(1), np.asarray(mean, float)[None], np.asarray(cov, float)[None])

    @property
    def n_components(self) -> int:
        """Number of noise components K."""
        return len(self.weights)


def predict_linear_arrays(weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
                          A: np.ndarray, noise: ProcessNoise) -> Components:
    r"""The prediction (3.21) on arrays: every belief component s and noise component m.

    .. math::

        \bar{\mathbf{x}}^l = \mathbf{A}\bar{\mathbf{x}}^s + \bar{\mathbf{w}}^m, \quad
        \mathbf{P}^l = \mathbf{A}\mathbf{P}^s\mathbf{A}^\top + \mathbf{Q}^m, \quad
        w^l = w^s \beta^m, \qquad l = K(s - 1) + m

    Parameters
    ----------
    weights : numpy.ndarray
        Belief weights w^s, shape (M,).
    means : numpy.ndarray
        Belief means, shape (M, d).
    covs : numpy.ndarray
        Belief covariances, shape (M, d, d).
    A : numpy.ndarray
        State transition matrix, shape (d, d).
    noise : ProcessNoise
        The disturbance mixture (K components).

    Returns
    -------
    Components
        The M·K predicted components.
    """
    mu = means @ A.T  # (M, d)
    P = A @ covs @ A.T  # (M, d, d)
    return _add_noise(weights, mu, P, noise)


def _add_noise(weights: np.ndarray, mu: np.ndarray, P: np.ndarray, noise: ProcessNoise
               ) -> Components:
    beta = np.asarray(noise.weights, float)
    beta = beta / beta.sum()
    d = mu.shape[1]
    w = (np.asarray(weights, float)[:, None] * beta[None, :]).reshape(-1)
    m = (mu[:, None, :] + np.asarray(noise.means, float)[None]).reshape(-1, d)
    c = _sym(P[:, None] + np.asarray(noise.covs, float)[None]).reshape(-1, d, d)
    return Components(w, m, c)


def predict_linear(belief: GaussianMixture, A: np.ndarray, noise: ProcessNoise
                   ) -> GaussianMixture:
    """Prediction (3.21) through x⁺ = A x + w, w drawn from the noise mixture.

    Parameters
    ----------
    belief : GaussianMixture
        The updated belief (M components).
    A : numpy.ndarray
        State transition matrix A_e, shape (d, d).
    noise : ProcessNoise
        The disturbance mixture (K components).

    Returns
    -------
    GaussianMixture
        The predicted belief, M·K components (see :func:`predict_linear_arrays`).
    """
    return GaussianMixture(*predict_linear_arrays(belief.weights, belief.means, belief.covs,
                                                  np.asarray(A, float), noise))


def predict_linearised(belief: GaussianMixture,
                       f: Callable[[np.ndarray], np.ndarray],
                       jacobian: Callable[[np.ndarray], np.ndarray],
                       noise: ProcessNoise) -> GaussianMixture:
    r"""Linearised prediction (3.28)-(3.29) for x⁺ = f(x) + w.

    .. math::

        \mathbf{F}^s = \nabla\mathbf{f}(\bar{\mathbf{x}}^s), \quad
        \bar{\mathbf{x}}^l = \mathbf{f}(\bar{\mathbf{x}}^s) + \bar{\mathbf{w}}^m, \quad
        \mathbf{P}^l = \mathbf{F}^s\mathbf{P}^s(\mathbf{F}^s)^\top + \mathbf{Q}^m

    Each component is propagated about its own mean.

    Parameters
    ----------
    belief : GaussianMixture
        The updated belief (M components).
    f : callable
        The motion function, a state (d,) to the next state (d,).
    jacobian : callable
        Its Jacobian, a state (d,) to a matrix (d, d).
    noise : ProcessNoise
        The disturbance mixture (K components).

    Returns
    -------
    GaussianMixture
        The predicted belief, M·K components.
    """
    mu = np.array([np.asarray(f(m), float) for m in belief.means])
    F = np.array([np.asarray(jacobian(m), float) for m in belief.means])  # (3.28)
    P = F @ belief.covs @ np.swapaxes(F, 1, 2)
    return GaussianMixture(*_add_noise(belief.weights, mu, P, noise))


# ----------------------------------------------------------------------------- the filter
def constant_velocity_matrices(sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    r"""A_e and B_e of the target model (3.41) for the state [x, y, vx, vy].

    .. math::

        \mathbf{A}_e = \begin{bmatrix} \mathbf{I} & T_s \mathbf{I} \\ \mathbf{0} & \mathbf{I}
        \end{bmatrix}, \qquad
        \mathbf{B}_e = \begin{bmatrix} \tfrac{T_s^2}{2} \mathbf{I} \\ T_s \mathbf{I}
        \end{bmatrix}

    Parameters
    ----------
    sample_time : float
        T_s (s).

    Returns
    -------
    A : numpy.ndarray
        Shape (4, 4).
    B : numpy.ndarray
        Shape (4, 2).
    """
    t = float(sample_time)
    A = np.eye(4)
    A[0, 2] = A[1, 3] = t
    B = np.vstack([0.5 * t * t * np.eye(2), t * np.eye(2)])
    return A, B


@dataclass(frozen=True)
class ReductionSettings:
    """Settings of the mixture reduction (Algorithm 1).

    Parameters
    ----------
    max_components : int, optional
        M_max: the reduction merges while there are more components (default 200).
    min_components : int, optional
        M_min: the threshold rule stops at this many (default 1).
    threshold : float, optional
        λ: pairs whose merge cost (3.23) is below it are merged (default 10⁻³).
    prune_weight : float, optional
        Components of smaller weight are dropped first (default 10⁻⁹).
    """
    max_components: int = 200
    min_components: int = 1
    threshold: float = 1e-3
    prune_weight: float = 1e-9


@dataclass
class GMFilter:
    """One step of the thesis' filter: update (seen or not seen), reduce, predict.

    Implements the :mod:`uavmission.estimators.base` protocols (``Updater``, ``Reducer``,
    ``Predictor``) for the linear target model x_{k+1} = A x_k + w_k (3.26).

    Parameters
    ----------
    A : numpy.ndarray
        State transition matrix A_e, shape (d, d).
    noise : ProcessNoise
        The disturbance mixture (3.25).
    R : numpy.ndarray
        Measurement noise covariance R_v, shape (2, 2) (3.31).
    not_seen : NotSeenModel
        Settings of the not-seen grid (3.33).
    reduction : ReductionSettings, optional
        Settings of the reduction (Algorithm 1).
    motion : uavmission.estimators.motion.TargetMotion, optional
        A nonlinear target model predicted by (3.28)–(3.29) instead of A (the coordinated
        turn); None: the linear model A.
    """

    A: np.ndarray
    noise: ProcessNoise
    R: np.ndarray  # measurement noise R_v (2, 2) (3.31)
    not_seen: NotSeenModel
    reduction: ReductionSettings = ReductionSettings()
    motion: Any = None

    @classmethod
    def from_settings(cls, target: Any, *, radius: float, sample_time: float,
                      max_components: int | None = None,
                      threshold: float | None = None) -> GMFilter:
        """The filter of a mission's ``target`` section.

        Parameters
        ----------
        target : uavmission.config.target.Target
            The mission's ``target`` section (motion, measurement noise, not-seen grid,
            reduction).
        radius : float
            Footprint radius r (m).
        sample_time : float
            Ts (s).
        max_components : int, optional
            Overrides ``target.reduction.max_components``.
        threshold : float, optional
            Overrides ``target.reduction.threshold``.

        Returns
        -------
        GMFilter
        """
        from uavmission.estimators.motion import TargetMotion

        motion = TargetMotion(getattr(target, "model", "constant-velocity"), sample_time)
        red, ns = target.reduction, target.not_seen
        cap = int(max_components or red.max_components)
        noise = (target.state_noise_arrays(sample_time) if hasattr(target, "state_noise_arrays")
                 else target.noise_arrays(sample_time))
        return cls(
            motion.matrix, ProcessNoise(*noise), target.measurement_cov(),
            NotSeenModel(radius=float(radius), cell_size=ns.cell_size,
                         inscribed_mass=ns.inscribed_mass, confidence=ns.confidence,
                         sectors=getattr(ns, "sectors", DEFAULT_NOT_SEEN_SECTORS),
                         outer_sectors=getattr(ns, "sectors", DEFAULT_NOT_SEEN_SECTORS)),
            ReductionSettings(max_components=cap,
                              min_components=min(red.min_components,
                                                 int(max_components or 10**9)),
                              threshold=float(red.threshold if threshold is None
                                              else threshold)),
            motion=motion if motion.dim != 4 else None)

    def update(self, belief: GaussianMixture, sensor_position: np.ndarray,
               measurement: np.ndarray | None) -> GaussianMixture:
        """The update (3.7): :func:`detection_update` if seen, else :func:`not_seen_update`.

        Parameters
        ----------
        belief : GaussianMixture
            The predicted belief.
        sensor_position : numpy.ndarray
            The UAV's position φ_k^p, shape (2,).
        measurement : numpy.ndarray or None
            The measured target position, shape (2,), or None when the target was not seen.

        Returns
        -------
        GaussianMixture
            The updated belief.
        """
        if measurement is not None:
            return detection_update(belief, measurement, self.R)
        out, _ = not_seen_update(belief, sensor_position, self.not_seen,
                                 collapse_threshold=self.reduction.threshold,
                                 prune_weight=self.reduction.prune_weight,
                                 max_components=self.reduction.max_components)
        return out

    def reduce(self, belief: GaussianMixture) -> GaussianMixture:
        """Runnalls' reduction (Algorithm 1) with this filter's settings.

        Parameters
        ----------
        belief : GaussianMixture
            The belief to reduce.

        Returns
        -------
        GaussianMixture
            At most ``reduction.max_components`` components.
        """
        r = self.reduction
        return GaussianMixture(*runnalls_reduce(
            belief.weights, belief.means, belief.covs, max_components=r.max_components,
            min_components=r.min_components, threshold=r.threshold,
            prune_weight=r.prune_weight))

    def predict(self, belief: GaussianMixture) -> GaussianMixture:
        """The prediction (3.21) through A and the process-noise mixture ((3.28)–(3.29)
        with a nonlinear ``motion``).

        Parameters
        ----------
        belief : GaussianMixture
            The updated (and reduced) belief.

        Returns
        -------
        GaussianMixture
            The predicted belief.
        """
        if self.motion is not None:
            return GaussianMixture(*self.motion.predict_arrays(
                belief.weights, belief.means, belief.covs, self.noise))
        return predict_linear(belief, self.A, self.noise)

    def predict_arrays(self, weights: np.ndarray, means: np.ndarray, covs: np.ndarray
                       ) -> Components:
        """:meth:`predict` on arrays (the tracking MPC's horizon, unreduced).

        Parameters
        ----------
        weights : numpy.ndarray
            (M,) weights.
        means : numpy.ndarray
            (M, d) means.
        covs : numpy.ndarray
            (M, d, d) covariances.

        Returns
        -------
        Components
            The M·K predicted components.
        """
        if self.motion is not None:
            return self.motion.predict_arrays(weights, means, covs, self.noise)
        return predict_linear_arrays(weights, means, covs, self.A, self.noise)
