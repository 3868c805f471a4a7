"""Gaussian mixtures in any dimension: the uncertainty map (2.1)-(2.2) and filter beliefs.

Pure numpy/scipy, no I/O.  Points are arrays of shape (..., d); results drop the last axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class GaussianMixture:
    r"""A Gaussian mixture in d dimensions: the uncertainty map (2.1) or a filter's belief.

    .. math::

        h(\mathbf{p}) = \sum_{i=1}^{M} w_i \, \mathcal{N}(\mathbf{p}; \boldsymbol{\mu}_i,
        \boldsymbol{\Sigma}_i), \qquad
        \mathcal{N}(\mathbf{p}; \boldsymbol{\mu}, \boldsymbol{\Sigma}) =
        \frac{\exp\{-\tfrac12 (\mathbf{p} - \boldsymbol{\mu})^\top \boldsymbol{\Sigma}^{-1}
        (\mathbf{p} - \boldsymbol{\mu})\}}{\sqrt{(2\pi)^d |\boldsymbol{\Sigma}|}}

    N as in (2.2).  Weights need not sum to one (an uncertainty map is not necessarily a pdf);
    use :meth:`normalised` for that.  The arrays are stored read-only, so a mixture is
    immutable and hashable.

    Parameters
    ----------
    weights : numpy.ndarray
        Component weights w_i ≥ 0, shape (M,).
    means : numpy.ndarray
        Component means μ_i, shape (M, d).
    covs : numpy.ndarray
        Component covariances Σ_i, shape (M, d, d), symmetric positive definite (checked by
        Cholesky factorisation).

    Raises
    ------
    ValueError
        For inconsistent shapes, no component, non-finite values, a negative weight or a
        covariance that is not symmetric positive definite.
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray

    def __post_init__(self) -> None:
        w = np.array(self.weights, dtype=float).reshape(-1)
        mu = np.array(self.means, dtype=float)
        cov = np.array(self.covs, dtype=float)
        if mu.ndim == 1:
            mu = mu.reshape(len(w), -1) if len(w) else mu.reshape(0, 0)
        m = len(w)
        if mu.ndim != 2 or mu.shape[0] != m:
            raise ValueError(f"means must be (M, d) with M={m}, got {mu.shape}")
        d = mu.shape[1]
        if cov.shape != (m, d, d):
            raise ValueError(f"covs must be (M, d, d) = {(m, d, d)}, got {cov.shape}")
        if m == 0 or d == 0:
            raise ValueError("a mixture needs at least one component in at least one dimension")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(mu)) and np.all(np.isfinite(cov))):
            raise ValueError("mixture parameters must be finite")
        if np.any(w < 0):
            raise ValueError("mixture weights must be non-negative")
        if not np.allclose(cov, np.swapaxes(cov, -1, -2), rtol=1e-9, atol=1e-12):
            raise ValueError("covariances must be symmetric")
        # Symmetrise exactly so Cholesky and inverses are consistent.
        cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError as exc:
            raise ValueError("covariances must be positive definite") from exc
        for name, arr in (("weights", w), ("means", mu), ("covs", cov)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        chol.setflags(write=False)
        object.__setattr__(self, "_chol", chol)
        # L⁻¹ once: the Mahalanobis distances below are then one product, not M solves
        chol_inv = np.linalg.inv(chol)
        chol_inv.setflags(write=False)
        object.__setattr__(self, "_chol_inv", chol_inv)
        log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=-2, axis2=-1)), axis=-1)
        object.__setattr__(self, "_log_norm", -0.5 * (d * _LOG_2PI + log_det))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GaussianMixture):
            return NotImplemented
        return (
            np.array_equal(self.weights, other.weights)
            and np.array_equal(self.means, other.means)
            and np.array_equal(self.covs, other.covs)
        )

    def __hash__(self) -> int:
        return hash((self.weights.tobytes(), self.means.tobytes(), self.covs.tobytes()))

    # ------------------------------------------------------------------ basic properties
    @property
    def n_components(self) -> int:
        """Number of components M."""
        return int(self.weights.shape[0])

    @property
    def dim(self) -> int:
        """Dimension d of the space."""
        return int(self.means.shape[1])

    @property
    def total_weight(self) -> float:
        """Sum of the weights (the map's volume of uncertainty)."""
        return float(np.sum(self.weights))

    # ------------------------------------------------------------------ densities
    def _check_points(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.ndim == 0 or p.shape[-1] != self.dim:
            raise ValueError(f"points must have shape (..., {self.dim}), got {p.shape}")
        return p

    def component_log_pdfs(self, points: np.ndarray) -> np.ndarray:
        """Logarithm of every weighted component density, log(w_i N(p; μ_i, Σ_i)).

        Parameters
        ----------
        points : numpy.ndarray
            Points p, shape (..., d).

        Returns
        -------
        numpy.ndarray
            Shape (..., M); −inf for a component of weight 0.

        Raises
        ------
        ValueError
            If the last axis of ``points`` is not d.
        """
        p = self._check_points(points)
        batch = p.shape[:-1]
        flat = p.reshape(-1, self.dim)
        if self.dim == 2:  # the maps: |z|² from the three entries of L⁻¹, no (M, P, d) array
            li = self._chol_inv
            dx = flat[None, :, 0] - self.means[:, 0, None]  # (M, P)
            dy = flat[None, :, 1] - self.means[:, 1, None]
            z0 = li[:, 0, 0, None] * dx
            z1 = li[:, 1, 0, None] * dx
            z1 += li[:, 1, 1, None] * dy
            maha = z0 * z0
            maha += z1 * z1  # (M, P)
        else:
            diff = flat[None, :, :] - self.means[:, None, :]  # (M, P, d)
            # z = L⁻¹ diffᵀ per component (Σ = L Lᵀ): |z|² is the Mahalanobis distance.
            z = np.matmul(self._chol_inv, np.swapaxes(diff, 1, 2))  # (M, d, P)
            maha = np.sum(z * z, axis=1)  # (M, P)
        with np.errstate(divide="ignore"):
            log_w = np.log(self.weights)
        out = log_w[:, None] + self._log_norm[:, None] - 0.5 * maha  # (M, P)
        return out.T.reshape(*batch, self.n_components)

    def component_pdfs(self, points: np.ndarray) -> np.ndarray:
        """Every weighted component density w_i N(p; μ_i, Σ_i).

        Parameters
        ----------
        points : numpy.ndarray
            Points p, shape (..., d).

        Returns
        -------
        numpy.ndarray
            Shape (..., M).
        """
        return np.exp(self.component_log_pdfs(points))

    def log_pdf(self, points: np.ndarray) -> np.ndarray:
        """log h(p), evaluated stably with logsumexp (no underflow far from the means).

        Parameters
        ----------
        points : numpy.ndarray
            Points p, shape (..., d).

        Returns
        -------
        numpy.ndarray
            Shape (...).
        """
        return logsumexp(self.component_log_pdfs(points), axis=-1)

    def pdf(self, points: np.ndarray) -> np.ndarray:
        """The mixture density h(p) (2.1).

        Parameters
        ----------
        points : numpy.ndarray
            Points p, shape (..., d).

        Returns
        -------
        numpy.ndarray
            Shape (...).
        """
        return np.sum(self.component_pdfs(points), axis=-1)

    def grad_pdf(self, points: np.ndarray) -> np.ndarray:
        r"""Gradient of the density.

        .. math::

            \nabla h(\mathbf{p}) = -\sum_i w_i \mathcal{N}(\mathbf{p}; \boldsymbol{\mu}_i,
            \boldsymbol{\Sigma}_i) \, \boldsymbol{\Sigma}_i^{-1} (\mathbf{p} - \boldsymbol{\mu}_i)

        Parameters
        ----------
        points : numpy.ndarray
            Points p, shape (..., d).

        Returns
        -------
        numpy.ndarray
            Shape (..., d).
        """
        p = self._check_points(points)
        comp = self.component_pdfs(p)  # (..., M)
        prec = np.linalg.inv(self.covs)  # (M, d, d)
        diff = p[..., None, :] - self.means  # (..., M, d)
        g = -np.einsum("mij,...mj->...mi", prec, diff)
        return np.sum(comp[..., None] * g, axis=-2)

    # ------------------------------------------------------------------ derived mixtures
    def marginal(self, dims: Sequence[int]) -> GaussianMixture:
        """Marginal over the chosen coordinates (e.g. ``[0, 1]``: the position of [x, y, vx, vy]).

        Parameters
        ----------
        dims : sequence of int
            Coordinate indices to keep, in order, without repeats (negative indices count from
            the end).

        Returns
        -------
        GaussianMixture
            The same weights, the means and covariances restricted to ``dims``.

        Raises
        ------
        ValueError
            For an empty, out-of-range or repeating ``dims``.
        """
        idx = np.asarray(list(dims), dtype=int)
        if idx.ndim != 1 or idx.size == 0:
            raise ValueError("dims must be a non-empty sequence of coordinate indices")
        if np.any(idx < -self.dim) or np.any(idx >= self.dim):
            raise ValueError(f"dims {list(dims)} out of range for dimension {self.dim}")
        idx = idx % self.dim
        if len(set(idx.tolist())) != idx.size:
            raise ValueError("dims must not repeat")
        return GaussianMixture(
            self.weights.copy(),
            self.means[:, idx],
            self.covs[:, idx[:, None], idx[None, :]],
        )

    def normalised(self) -> GaussianMixture:
        """The same mixture with weights scaled to sum to one.

        Returns
        -------
        GaussianMixture
            Weights w_i / Σ_j w_j, the same means and covariances.

        Raises
        ------
        ValueError
            If the total weight is zero.
        """
        total = self.total_weight
        if total <= 0:
            raise ValueError("cannot normalise a mixture of zero total weight")
        return GaussianMixture(self.weights / total, self.means.copy(), self.covs.copy())

    # ------------------------------------------------------------------ moments
    def mean(self) -> np.ndarray:
        """Mean of the normalised mixture, m = Σ_i π_i μ_i with π_i = w_i / Σ_j w_j.

        Returns
        -------
        numpy.ndarray
            Shape (d,).
        """
        pi = self.weights / self.total_weight
        return pi @ self.means

    def covariance(self) -> np.ndarray:
        r"""Covariance of the normalised mixture by the law of total covariance.

        .. math::

            \operatorname{Cov} = \sum_i \pi_i \left(\boldsymbol{\Sigma}_i
            + (\boldsymbol{\mu}_i - \mathbf{m})(\boldsymbol{\mu}_i - \mathbf{m})^\top\right)

        Returns
        -------
        numpy.ndarray
            Shape (d, d), symmetric.
        """
        pi = self.weights / self.total_weight
        diff = self.means - self.mean()
        spread = np.einsum("m,mi,mj->ij", pi, diff, diff)
        cov = np.einsum("m,mij->ij", pi, self.covs) + spread
        return 0.5 * (cov + cov.T)


def covariance_from_sigma(sigma: tuple[float, float], angle_deg: float) -> np.ndarray:
    r"""2-D covariance from standard deviations along rotated axes.

    .. math::

        \boldsymbol{\Sigma} = \mathbf{R}(\alpha) \operatorname{diag}(\sigma_x^2, \sigma_y^2)
        \mathbf{R}(\alpha)^\top

    Parameters
    ----------
    sigma : tuple of float
        (σ_x, σ_y), both > 0 (m), along the component's own axes.
    angle_deg : float
        Rotation α of those axes, counter-clockwise from x (degrees).

    Returns
    -------
    numpy.ndarray
        Shape (2, 2), symmetric positive definite.

    Raises
    ------
    ValueError
        If a standard deviation is not positive.
    """
    sx, sy = (float(s) for s in sigma)
    if not (sx > 0 and sy > 0):
        raise ValueError("sigma components must be positive")
    a = np.deg2rad(float(angle_deg))
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[c, -s], [s, c]])
    cov = rot @ np.diag([sx * sx, sy * sy]) @ rot.T
    return 0.5 * (cov + cov.T)


def max_density(mixture: GaussianMixture, max_starts: int = 32) -> tuple[float, np.ndarray]:
    """Global maximum of the mixture density and where it is attained.

    Runs a local optimiser (BFGS on −log h, analytic gradient) from the means and keeps the
    best point found (the means themselves included).  The highest mode of a mixture sits at
    or near a component's peak, or where overlapping components merge, and ascent from the
    means reaches those; this is a multistart local search, not a certificate.  With more
    than ``max_starts`` components the ascents start from the ``max_starts`` means where h
    itself is highest (overlaps included): the other means sit lower, and an ascent from
    each would make the set-up of a 1,000-component map cost minutes.

    Parameters
    ----------
    mixture : GaussianMixture
        The density h.
    max_starts : int
        Most ascents run.

    Returns
    -------
    h_max : float
        The largest density found.
    argmax : numpy.ndarray
        Where it is attained, shape (d,).
    """

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        h = float(mixture.pdf(x))
        if h <= 0.0:
            # Far away the density underflows; fall back to log-space value, zero gradient.
            return float(-mixture.log_pdf(x)), np.zeros_like(x)
        return float(-np.log(h)), -mixture.grad_pdf(x) / h

    best_val = -np.inf
    best_x = mixture.means[0].copy()
    starts = mixture.means
    if len(starts) > max_starts:
        at_means = mixture.pdf(starts)
        starts = starts[np.argsort(-at_means, kind="stable")[:max_starts]]
    for start in starts:
        res = minimize(fun, start, jac=True, method="BFGS", options={"gtol": 1e-10})
        candidates = (np.asarray(res.x, dtype=float), start)
        for x in candidates:
            val = float(mixture.pdf(x))
            if val > best_val:
                best_val, best_x = val, x.copy()
    return best_val, best_x
