r"""A 2-D Gaussian mixture fitted to a weighted density: weighted EM, BIC, fit quality.

Pure numpy/scipy, no I/O.  The input is a set of weighted points :math:`x_i` with
weights :math:`w_i \ge 0` (cell centres of a raster with the cell's mass, sightings with
their weight, samples ...), each optionally spread by a covariance :math:`S_i` (the
cell's own extent, a sighting's uncertainty).  EM maximises the expected log-likelihood
of the mixture over those spread points (Vasconcelos & Lippman's hierarchical EM):

.. math::

    \mathcal{L} = \sum_i w_i \log \sum_k \pi_k \, \mathcal{N}(x_i; \mu_k, \Sigma_k)
    \, e^{-\frac12 \operatorname{tr}(\Sigma_k^{-1} S_i)}

whose M step is the moment match :math:`\Sigma_k = \sum_i r_{ik} w_i (S_i + (x_i -
\mu_k)(x_i - \mu_k)^\top) / \sum_i r_{ik} w_i`; with :math:`S_i = 0` this is the plain
weighted EM.  scikit-learn's ``GaussianMixture`` takes no sample weights (it would need
the raster resampled into ~10⁵ points and still lose the cell spread), which is why the
fit is done here (``bench/bench_map_fit.py`` compares the two).

The number of components is chosen by BIC, :math:`-2 n \mathcal{L}/\sum w + p \log n`
with :math:`p = 6K - 1` free parameters and :math:`n` the number of observations the
weights stand for (the sightings, or Kish's effective sample size
:math:`(\sum w)^2 / \sum w^2` of the cells), up to a cap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp, ndtr

from uavmission.core.geometry import points_in_polygon
from uavmission.core.mixture import GaussianMixture

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class EMResult:
    """One EM run: the mixture, its objective and how the iteration ended.

    Parameters
    ----------
    mixture : GaussianMixture
        Weights summing to 1, means (K, 2), covariances (K, 2, 2).
    log_likelihood : float
        The objective per unit weight, :math:`\\mathcal{L} / \\sum w`.
    iterations : int
        EM iterations run.
    converged : bool
        The objective's change fell below the tolerance before ``max_iter``.
    """

    mixture: GaussianMixture
    log_likelihood: float
    iterations: int
    converged: bool


@dataclass(frozen=True)
class MixtureFit:
    """The mixture BIC chose, and every candidate's BIC.

    Parameters
    ----------
    mixture : GaussianMixture
        The chosen mixture (weights sum to 1).
    n_components : int
        Its number of components K.
    bic : tuple of float
        BIC of K = 1, 2, ... as far as the search went (lower is better).
    log_likelihood : float
        The chosen fit's objective per unit weight.
    n_eff : float
        The number of observations BIC was given.
    """

    mixture: GaussianMixture
    n_components: int
    bic: tuple[float, ...]
    log_likelihood: float
    n_eff: float


@dataclass(frozen=True)
class FitQuality:
    """How well a mixture reproduces a gridded input density.

    Parameters
    ----------
    l1 : float
        :math:`\\sum_c |m_c - q_c|` over the input cells plus the mixture's mass inside
        the area off the input cells: 0 is exact, 2 is disjoint.
    mass_outside : float
        The mixture's mass outside the area (the coverage cannot collect it).
    clipped : float
        Fraction of the input's mass that lay outside the area and was dropped.
    """

    l1: float
    mass_outside: float
    clipped: float


def _as_point_cov(point_cov: np.ndarray | float | None, n: int) -> np.ndarray | None:
    """``None``, a shared (2, 2) covariance, or (N, 2, 2) per point (from (N,) isotropic)."""
    if point_cov is None:
        return None
    s = np.asarray(point_cov, dtype=float)
    if s.ndim == 0:
        return float(s) * np.eye(2)
    if s.shape == (n,):
        return s[:, None, None] * np.eye(2)[None]
    if s.shape in ((2, 2), (n, 2, 2)):
        return s
    raise ValueError(f"point_cov must be a scalar, (N,), (2, 2) or (N, 2, 2); got {s.shape}")


def _inv2(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and log-determinant of (..., 2, 2) symmetric matrices, closed form."""
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    det = a * d - b * b
    inv = np.empty_like(c)
    inv[..., 0, 0], inv[..., 1, 1] = d / det, a / det
    inv[..., 0, 1] = inv[..., 1, 0] = -b / det
    return inv, np.log(det)


def _log_resp(x: np.ndarray, s: np.ndarray | None, log_pi: np.ndarray, mu: np.ndarray,
              cov: np.ndarray) -> np.ndarray:
    """(N, K) log of π_k N(x_i; μ_k, Σ_k) exp(-½ tr(Σ_k⁻¹ S_i))."""
    inv, logdet = _inv2(cov)
    dx = x[:, None, 0] - mu[None, :, 0]
    dy = x[:, None, 1] - mu[None, :, 1]
    maha = inv[None, :, 0, 0] * dx * dx + 2 * inv[None, :, 0, 1] * dx * dy \
        + inv[None, :, 1, 1] * dy * dy
    out = log_pi[None, :] - _LOG_2PI - 0.5 * logdet[None, :] - 0.5 * maha
    if s is not None:
        if s.ndim == 2:
            out = out - 0.5 * np.einsum("kab,ab->k", inv, s)[None, :]
        else:
            out = out - 0.5 * np.einsum("kab,iab->ik", inv, s)
    return out


def _kmeanspp(x: np.ndarray, w: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeds drawn in proportion to weight × squared distance."""
    p = w / w.sum()
    centres = [x[rng.choice(len(x), p=p)]]
    d2 = np.sum((x - centres[0]) ** 2, axis=1)
    for _ in range(1, k):
        q = p * d2
        total = q.sum()
        idx = rng.choice(len(x), p=q / total) if total > 0 else rng.choice(len(x), p=p)
        centres.append(x[idx])
        d2 = np.minimum(d2, np.sum((x - x[idx]) ** 2, axis=1))
    return np.array(centres)


def _m_step(x: np.ndarray, w: np.ndarray, s: np.ndarray | None, resp: np.ndarray,
            reg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    wr = resp * w[:, None]  # (N, K)
    nk = wr.sum(axis=0) + 1e-300
    mu = (wr.T @ x) / nk[:, None]
    # Σ_k = E[x xᵀ] − μ μᵀ, from the weighted second moments (2-D written out: no (N, K, 2)
    # temporaries).
    xx, xy, yy = x[:, 0] * x[:, 0], x[:, 0] * x[:, 1], x[:, 1] * x[:, 1]
    second = np.stack([xx, xy, yy], axis=1).T @ wr / nk  # (3, K)
    cov = np.empty((len(nk), 2, 2))
    cov[:, 0, 0] = second[0] - mu[:, 0] ** 2
    cov[:, 0, 1] = cov[:, 1, 0] = second[1] - mu[:, 0] * mu[:, 1]
    cov[:, 1, 1] = second[2] - mu[:, 1] ** 2
    if s is not None:
        cov = cov + (s[None] if s.ndim == 2
                     else np.einsum("nk,nab->kab", wr, s) / nk[:, None, None])
    cov = cov + reg * np.eye(2)[None]
    return nk / nk.sum(), mu, 0.5 * (cov + np.transpose(cov, (0, 2, 1)))


def weighted_em(
    points: np.ndarray,
    weights: np.ndarray,
    n_components: int,
    *,
    point_cov: np.ndarray | float | None = None,
    seed: int = 0,
    max_iter: int = 200,
    tol: float = 1e-6,
    min_variance: float = 0.0,
    init: GaussianMixture | None = None,
) -> EMResult:
    """Fit K Gaussians to weighted (optionally spread) points by EM.

    Deterministic for a given ``seed`` (weighted k-means++ seeds, or ``init``).

    Parameters
    ----------
    points : numpy.ndarray
        Points x_i, shape (N, 2).
    weights : numpy.ndarray
        Weights w_i ≥ 0, shape (N,), not all zero (any scale).
    n_components : int
        K ≥ 1.
    point_cov : numpy.ndarray or float or None
        The spread S_i of each point: a scalar variance, (N,) isotropic variances, a
        shared (2, 2) or (N, 2, 2) covariances (m²); None for points.
    seed : int
        Seed of the k-means++ initialisation.
    max_iter : int
        Iteration cap.
    tol : float
        Stop when the objective per unit weight changes by less than this.
    min_variance : float
        Added to every covariance's diagonal each M step (m²), keeping it positive
        definite.
    init : GaussianMixture or None
        Start from this mixture instead of k-means++ seeds (its K wins).

    Returns
    -------
    EMResult

    Raises
    ------
    ValueError
        For mismatched shapes, negative or all-zero weights, or K < 1.
    """
    x = np.asarray(points, dtype=float)
    w = np.asarray(weights, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2 or w.shape != (len(x),):
        raise ValueError("points must be (N, 2) and weights (N,)")
    if np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise ValueError("weights must be finite, ≥ 0 and not all zero")
    keep = w > 0
    x, w = x[keep], w[keep] / w[keep].sum()
    s = _as_point_cov(point_cov, int(keep.size))
    if s is not None and s.ndim == 3:
        s = s[keep]
    k = int(n_components)
    if k < 1:
        raise ValueError("n_components must be ≥ 1")
    scale = float(np.trace(np.cov(x.T, aweights=w))) if len(x) > 1 else 1.0
    reg = max(float(min_variance), 1e-9 * max(scale, 1e-12))
    if init is not None:
        log_pi = np.log(np.asarray(init.weights) / np.sum(init.weights))
        mu, cov = np.array(init.means, float), np.array(init.covs, float)
    else:
        rng = np.random.default_rng(seed)
        centres = _kmeanspp(x, w, k, rng)
        d2 = np.sum((x[:, None, :] - centres[None]) ** 2, axis=2)
        resp = np.zeros((len(x), k))
        resp[np.arange(len(x)), np.argmin(d2, axis=1)] = 1.0
        pi, mu, cov = _m_step(x, w, s, resp, reg)
        # An empty seed cell gets the global spread so its inverse exists.
        glob = np.cov(x.T, aweights=w) + reg * np.eye(2) if len(x) > 1 else np.eye(2)
        empty = pi < 1e-12
        cov[empty] = glob
        pi = np.where(empty, 1e-6, pi)
        log_pi = np.log(pi / pi.sum())
    prev = -np.inf
    ll = -np.inf
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        lr = _log_resp(x, s, log_pi, mu, cov)
        norm = logsumexp(lr, axis=1)
        ll = float(np.dot(w, norm))
        resp = np.exp(lr - norm[:, None])
        pi, mu, cov = _m_step(x, w, s, resp, reg)
        log_pi = np.log(np.maximum(pi, 1e-300))
        if abs(ll - prev) < tol * max(1.0, abs(ll)):
            converged = True
            break
        prev = ll
    lr = _log_resp(x, s, log_pi, mu, cov)
    ll = float(np.dot(w, logsumexp(lr, axis=1)))
    return EMResult(GaussianMixture(np.exp(log_pi), mu, cov), ll, it, converged)


def kish_n_eff(weights: np.ndarray) -> float:
    """Kish's effective sample size (Σ w)² / Σ w² of a weighted sample.

    Parameters
    ----------
    weights : numpy.ndarray
        Weights ≥ 0, shape (N,).

    Returns
    -------
    float
        Between 1 (one point holds all weight) and N (equal weights).
    """
    w = np.asarray(weights, dtype=float)
    return float(w.sum() ** 2 / max(np.sum(w * w), 1e-300))


def bic(log_likelihood: float, n_components: int, n_eff: float) -> float:
    """The Bayesian information criterion of a 2-D K-component full-covariance mixture.

    Parameters
    ----------
    log_likelihood : float
        The objective per unit weight (:attr:`EMResult.log_likelihood`).
    n_components : int
        K.
    n_eff : float
        Observations the weights stand for.

    Returns
    -------
    float
        :math:`-2 n \\bar{\\mathcal{L}} + (6K - 1) \\log n` (lower is better).
    """
    return -2.0 * n_eff * log_likelihood + (6 * n_components - 1) * math.log(max(n_eff, 1.0))


def _split_largest(m: GaussianMixture) -> GaussianMixture:
    """K+1 components: the heaviest split in two along its major axis (±σ)."""
    i = int(np.argmax(m.weights * np.sqrt(np.linalg.det(m.covs))))
    eig, vec = np.linalg.eigh(m.covs[i])
    d = vec[:, 1] * math.sqrt(eig[1])
    cov = m.covs[i].copy()
    cov -= 0.75 * eig[1] * np.outer(vec[:, 1], vec[:, 1])
    weights = np.concatenate([np.delete(m.weights, i), [m.weights[i] / 2] * 2])
    means = np.concatenate([np.delete(m.means, i, axis=0), [m.means[i] - d, m.means[i] + d]])
    covs = np.concatenate([np.delete(m.covs, i, axis=0), [cov, cov]])
    return GaussianMixture(weights, means, covs)


def fit_mixture(
    points: np.ndarray,
    weights: np.ndarray,
    *,
    max_components: int,
    n_eff: float | None = None,
    point_cov: np.ndarray | float | None = None,
    seed: int = 0,
    min_variance: float = 0.0,
    patience: int = 2,
) -> MixtureFit:
    """The mixture with the lowest BIC for K = 1 … ``max_components``.

    Each K is fitted twice, from k-means++ seeds and from the K−1 fit with its heaviest
    component split, and the better objective kept; the search stops early once BIC
    has risen ``patience`` times in a row.

    Parameters
    ----------
    points : numpy.ndarray
        Points, shape (N, 2).
    weights : numpy.ndarray
        Weights ≥ 0, shape (N,).
    max_components : int
        The cap on K (≥ 1).
    n_eff : float or None
        Observations for BIC; default Kish's effective sample size of ``weights``.
    point_cov : numpy.ndarray or float or None
        As in :func:`weighted_em`.
    seed : int
        As in :func:`weighted_em`.
    min_variance : float
        As in :func:`weighted_em`.
    patience : int
        Rises of BIC in a row that end the search.

    Returns
    -------
    MixtureFit
    """
    w = np.asarray(weights, dtype=float)
    n = kish_n_eff(w) if n_eff is None else float(n_eff)
    cap = max(1, min(int(max_components), int(np.count_nonzero(w > 0))))
    best: EMResult | None = None
    best_bic = math.inf
    best_k = 1
    bics: list[float] = []
    prev: EMResult | None = None
    rises = 0
    for k in range(1, cap + 1):
        cands = [weighted_em(points, w, k, point_cov=point_cov, seed=seed + k,
                             min_variance=min_variance)]
        if prev is not None:
            cands.append(weighted_em(points, w, k, point_cov=point_cov,
                                     min_variance=min_variance,
                                     init=_split_largest(prev.mixture)))
        res = max(cands, key=lambda r: r.log_likelihood)
        b = bic(res.log_likelihood, k, n)
        bics.append(b)
        if b < best_bic:
            best, best_bic, best_k, rises = res, b, k, 0
        else:
            rises += 1
            if rises >= patience:
                break
        prev = res
    assert best is not None
    return MixtureFit(best.mixture, best_k, tuple(bics), best.log_likelihood, n)


def cell_masses(mixture: GaussianMixture, centres: np.ndarray, cell_area: float
                ) -> np.ndarray:
    """The mixture's mass in each cell, approximated by pdf(centre) × cell area.

    Parameters
    ----------
    mixture : GaussianMixture
        A 2-D mixture.
    centres : numpy.ndarray
        Cell centres, shape (N, 2).
    cell_area : float
        Area of one cell (m²).

    Returns
    -------
    numpy.ndarray
        Shape (N,).
    """
    return mixture.pdf(np.asarray(centres, dtype=float)) * float(cell_area)


def mass_outside(mixture: GaussianMixture, polygon: np.ndarray, *, samples: int = 200_000,
                 seed: int = 0) -> float:
    """The mixture's mass outside a polygon, by Monte Carlo (standard error ≤ 0.0012).

    Parameters
    ----------
    mixture : GaussianMixture
        A 2-D mixture (weights normalised to 1 here).
    polygon : numpy.ndarray
        Vertices (V, 2).
    samples : int
        Monte Carlo samples.
    seed : int
        Seed of the samples (the result is deterministic).

    Returns
    -------
    float
        In [0, 1].
    """
    m = mixture.normalised()
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(samples, m.weights)
    chol = np.linalg.cholesky(m.covs)
    pts = np.concatenate([
        m.means[k] + rng.standard_normal((c, 2)) @ chol[k].T for k, c in enumerate(counts)
    ])
    return float(1.0 - np.mean(points_in_polygon(pts, polygon)))


def fit_quality(mixture: GaussianMixture, centres: np.ndarray, masses: np.ndarray,
                cell_area: float, polygon: np.ndarray | None = None, clipped: float = 0.0
                ) -> FitQuality:
    """L1 distance between a gridded input and a mixture, and the mass outside the area.

    Parameters
    ----------
    mixture : GaussianMixture
        The fit (normalised to 1 here).
    centres : numpy.ndarray
        Input cell centres (N, 2), inside the area.
    masses : numpy.ndarray
        Input mass per cell (N,), normalised to 1 here.
    cell_area : float
        Area of one input cell (m²).
    polygon : numpy.ndarray or None
        The area (V, 2); None: the plane (nothing outside).
    clipped : float
        The input's mass dropped outside the area, passed through.

    Returns
    -------
    FitQuality
    """
    m = np.asarray(masses, dtype=float)
    m = m / m.sum()
    q = cell_masses(mixture.normalised(), centres, cell_area)
    outside = 0.0 if polygon is None else mass_outside(mixture, polygon)
    off_cells = max(0.0, 1.0 - outside - float(q.sum()))
    return FitQuality(float(np.abs(m - q).sum() + off_cells), outside, float(clipped))


def lkp_radial_density(rho: np.ndarray, elapsed_s: float, speed_mean: float,
                       speed_sd: float) -> np.ndarray:
    r"""Density (1/m²) at distance ρ from a last known position, after ``elapsed_s``.

    The subject walked in a uniformly random direction at a constant speed
    :math:`v \sim \mathcal{N}(\bar v, \sigma_v^2)` truncated to :math:`v \ge 0`, so the
    distance is :math:`d = v t` and the density is the ring

    .. math::

        p(\rho) = \frac{\varphi\big((\rho / t - \bar v) / \sigma_v\big)}
                       {2 \pi \rho \, t \, \sigma_v \, \Phi(\bar v / \sigma_v)}

    which integrates to 1 over the plane.

    Parameters
    ----------
    rho : numpy.ndarray
        Distances from the last known position (m), > 0.
    elapsed_s : float
        Time since the subject was last seen (s), > 0.
    speed_mean : float
        Mean speed (m/s), ≥ 0.
    speed_sd : float
        Speed standard deviation (m/s), > 0.

    Returns
    -------
    numpy.ndarray
        Same shape as ``rho``.
    """
    r = np.asarray(rho, dtype=float)
    t, mu, sd = float(elapsed_s), float(speed_mean), float(speed_sd)
    z = (r / t - mu) / sd
    phi = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    return phi / (2.0 * math.pi * np.maximum(r, 1e-300) * t * sd * float(ndtr(mu / sd)))


def lkp_grid(centre: np.ndarray, elapsed_s: float, speed_mean: float, speed_sd: float, *,
             cells: int = 120) -> tuple[np.ndarray, np.ndarray, float]:
    """The ring density of :func:`lkp_radial_density` as masses on a square grid.

    Each cell's mass is the density averaged over a 3 × 3 sub-grid times the cell area
    (the 1/ρ singularity at the centre is integrable and the sub-grid keeps it finite).

    Parameters
    ----------
    centre : numpy.ndarray
        The last known position (2,) (m, local).
    elapsed_s, speed_mean, speed_sd : float
        As in :func:`lkp_radial_density`.
    cells : int
        Cells along each side of the grid, which reaches t(v̄ + 4σ_v) from the centre.

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray, float)
        Cell centres (cells², 2), their masses (cells²,) and the cell's side (m).
    """
    reach = elapsed_s * (speed_mean + 4.0 * speed_sd)
    h = 2.0 * reach / cells
    ax = -reach + h * (np.arange(cells) + 0.5)
    gx, gy = np.meshgrid(ax, ax)
    sub = (np.arange(3) - 1.0) * h / 3.0
    dens = np.zeros_like(gx)
    for ox in sub:
        for oy in sub:
            dens += lkp_radial_density(np.hypot(gx + ox, gy + oy), elapsed_s, speed_mean,
                                       speed_sd)
    masses = dens / 9.0 * h * h
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1) + np.asarray(centre, float)
    return centres, masses.ravel(), float(h)
