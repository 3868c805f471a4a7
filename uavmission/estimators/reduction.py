"""Gaussian-mixture reduction: moment-preserving merge (3.22) and Runnalls' KL reduction.

Pure numpy. The array functions work on ``(weights (M,), means (M, d), covs (M, d, d))``;
:func:`reduce_mixture` wraps them for :class:`~uavmission.core.mixture.GaussianMixture`.

Threshold and normalisation. The Runnalls cost (3.23)

    c_ij = ½ ((w_i + w_j) log|Σ_ij| − w_i log|Σ_i| − w_j log|Σ_j|)

is linear in the weights: scaling every weight by α scales every cost by α. A threshold
λ on c_ij therefore only means something for a fixed normalisation. Here λ is defined for
weights that sum to one (as in Wills et al. 2023 and the thesis, λ = 0.001): the
reduction normalises the weights first, so multiplying all weights by a constant changes
neither which pairs are merged nor when it stops (the output has the input's total
weight). Equivalently, on unnormalised weights W = Σ w the stop rule is c_ij < λ·W.

Algorithm 1 (Wills et al. 2023): after pruning negligible weights, merge the pair with the
least cost while M > M_max, or M > M_min and the least cost < λ. The cost matrix is built
once (½M(M−1) pairs, vectorised) and after each merge only the merged row/column is
recomputed; a per-row minimum (value and column) makes finding the least pair O(M), so a
merge costs O(M) instead of a full O(M²) recomputation.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from uavmission.core.mixture import GaussianMixture


class Components(NamedTuple):
    """Raw mixture arrays, as the array functions take and return them.

    Parameters
    ----------
    weights : numpy.ndarray
        Weights, shape (M,).
    means : numpy.ndarray
        Means, shape (M, d).
    covs : numpy.ndarray
        Covariances, shape (M, d, d).
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray


def _sym(c: np.ndarray) -> np.ndarray:
    return 0.5 * (c + np.swapaxes(c, -1, -2))


def merge(weights: np.ndarray, means: np.ndarray, covs: np.ndarray
          ) -> tuple[float, np.ndarray, np.ndarray]:
    r"""Moment-preserving merge (3.22) of L components into one.

    .. math::

        w = \sum_{i=1}^{L} w_i, \quad
        \boldsymbol{\mu} = \frac{1}{w} \sum_{i=1}^{L} w_i \boldsymbol{\mu}_i, \quad
        \boldsymbol{\Sigma} = \sum_{i=1}^{L} \frac{w_i}{w} \left(\boldsymbol{\Sigma}_i
        + (\boldsymbol{\mu}_i - \boldsymbol{\mu})(\boldsymbol{\mu}_i - \boldsymbol{\mu})^\top
        \right)

    The merged Gaussian has the mean and covariance of the sub-mixture.

    Parameters
    ----------
    weights : numpy.ndarray
        Weights, shape (L,), summing to more than 0.
    means : numpy.ndarray
        Means, shape (L, d).
    covs : numpy.ndarray
        Covariances, shape (L, d, d).

    Returns
    -------
    weight : float
        The merged weight.
    mean : numpy.ndarray
        The merged mean, shape (d,).
    cov : numpy.ndarray
        The merged covariance, shape (d, d).

    Raises
    ------
    ValueError
        If the weights sum to zero.
    """
    w = np.asarray(weights, float)
    mu = np.asarray(means, float)
    cov = np.asarray(covs, float)
    wm = float(np.sum(w))
    if not wm > 0:
        raise ValueError("cannot merge components whose weights sum to zero")
    pi = w / wm
    m = pi @ mu
    diff = mu - m
    c = np.einsum("l,lij->ij", pi, cov) + np.einsum("l,li,lj->ij", pi, diff, diff)
    return wm, m, _sym(c)


def pair_merge(wi: np.ndarray, mi: np.ndarray, ci: np.ndarray,
               wj: np.ndarray, mj: np.ndarray, cj: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The merge (3.22) of two components, vectorised over leading axes.

    .. math::

        \boldsymbol{\Sigma}_{ij} = a\boldsymbol{\Sigma}_i + b\boldsymbol{\Sigma}_j
        + ab(\boldsymbol{\mu}_i - \boldsymbol{\mu}_j)(\boldsymbol{\mu}_i - \boldsymbol{\mu}_j)^\top,
        \quad a = \frac{w_i}{w_i + w_j}, \; b = \frac{w_j}{w_i + w_j}

    Parameters
    ----------
    wi, wj : numpy.ndarray
        Weights of the two components, shape (...).
    mi, mj : numpy.ndarray
        Their means, shape (..., d).
    ci, cj : numpy.ndarray
        Their covariances, shape (..., d, d).

    Returns
    -------
    w, mu, cov : numpy.ndarray
        The merged weights (...), means (..., d) and covariances (..., d, d).
    """
    w = wi + wj
    a = (wi / w)[..., None]
    b = (wj / w)[..., None]
    mu = a * mi + b * mj
    d = mi - mj
    # Σ_ij = a Σ_i + b Σ_j + a b (μ_i − μ_j)(μ_i − μ_j)^T
    outer = d[..., :, None] * d[..., None, :]
    c = a[..., None] * ci + b[..., None] * cj + (a * b)[..., None] * outer
    return w, mu, _sym(c)


def spd_logdet(c: np.ndarray) -> np.ndarray:
    """log|c| of a symmetric positive definite matrix or a batch of them.

    Parameters
    ----------
    c : numpy.ndarray
        One matrix (d, d) or a batch (..., d, d).

    Returns
    -------
    numpy.ndarray
        log-determinants, shape (...) (0-d for one matrix); inf where a matrix is not
        positive definite.
    """
    if c.ndim == 2:  # one matrix: one LAPACK call beats the batched entry-wise form
        sign, ld = np.linalg.slogdet(c)
        return np.asarray(ld if sign > 0 else np.inf)
    d = c.shape[-1]
    return _logdet_entries([[c[..., k, l] if l <= k else None for l in range(d)]
                            for k in range(d)])  # type: ignore[list-item]


def logdet_entries(entry: list[list[np.ndarray | None]]) -> np.ndarray:
    """log|S| of a batch of SPD matrices given entry by entry (the lower triangle).

    The batched Cholesky factorisation of :func:`spd_logdet`, for callers that hold the
    matrices' entries as separate arrays (field-major storage).

    Parameters
    ----------
    entry : list of list of numpy.ndarray
        ``entry[k][l]`` for l ≤ k: the (k, l) entries, all of one shape (...); the entries
        above the diagonal are not read (None is fine).

    Returns
    -------
    numpy.ndarray
        log-determinants, shape (...); inf where a matrix is not positive definite.
    """
    return _logdet_entries(entry)  # type: ignore[arg-type]


def _logdet_entries(entry: list[list[np.ndarray]]) -> np.ndarray:
    """log|S| of a batch of SPD matrices given entry-wise (entry[k][l] arrays, k ≥ l).

    A Cholesky factorisation written over the batch (d is small: 2 or 4) with one numpy
    operation per matrix entry: far faster than a LAPACK call per small matrix.
    """
    d = len(entry)
    if d == 4:
        return _logdet_entries_4(entry)
    low: list[list[np.ndarray]] = [[None] * d for _ in range(d)]  # type: ignore[list-item]
    logdet = np.zeros_like(entry[0][0])
    bad = np.zeros(logdet.shape, dtype=bool)
    for j in range(d):
        sjj = entry[j][j] - sum((low[j][k] ** 2 for k in range(j)), start=0.0)
        bad |= ~(sjj > 0)
        sjj = np.where(sjj > 0, sjj, 1.0)
        ljj = np.sqrt(sjj)
        logdet = logdet + np.log(sjj)
        low[j][j] = ljj
        for i in range(j + 1, d):
            sij = entry[i][j] - sum((low[i][k] * low[j][k] for k in range(j)), start=0.0)
            low[i][j] = sij / ljj
    return np.where(bad, np.inf, logdet)


def _logdet_entries_4(e: list[list[np.ndarray]]) -> np.ndarray:
    """:func:`_logdet_entries` for d = 4 written out (the target state [x, y, vx, vy]): the
    same operations in the same order, without the generic loop's Python overhead."""
    bad = ~(e[0][0] > 0)
    s00 = np.where(e[0][0] > 0, e[0][0], 1.0)
    l00 = np.sqrt(s00)
    logdet = np.log(s00)
    l10, l20, l30 = e[1][0] / l00, e[2][0] / l00, e[3][0] / l00
    s11 = e[1][1] - l10 ** 2
    bad |= ~(s11 > 0)
    s11 = np.where(s11 > 0, s11, 1.0)
    l11 = np.sqrt(s11)
    logdet = logdet + np.log(s11)
    l21 = (e[2][1] - l20 * l10) / l11
    l31 = (e[3][1] - l30 * l10) / l11
    s22 = e[2][2] - (l20 ** 2 + l21 ** 2)
    bad |= ~(s22 > 0)
    s22 = np.where(s22 > 0, s22, 1.0)
    l22 = np.sqrt(s22)
    logdet = logdet + np.log(s22)
    l32 = (e[3][2] - (l30 * l20 + l31 * l21)) / l22
    s33 = e[3][3] - (l30 ** 2 + l31 ** 2 + l32 ** 2)
    bad |= ~(s33 > 0)
    s33 = np.where(s33 > 0, s33, 1.0)
    logdet = logdet + np.log(s33)
    return np.where(bad, np.inf, logdet)


def merged_logdet(wi: np.ndarray, mi: np.ndarray, ci: np.ndarray,
                  wj: np.ndarray, mj: np.ndarray, cj: np.ndarray) -> np.ndarray:
    """log|Σ_ij| of the pairwise merge (3.22), vectorised, without forming Σ_ij.

    Parameters
    ----------
    wi, wj : numpy.ndarray
        Weights of the two components, shape (...).
    mi, mj : numpy.ndarray
        Their means, shape (..., d).
    ci, cj : numpy.ndarray
        Their covariances, shape (..., d, d).

    Returns
    -------
    numpy.ndarray
        log|Σ_ij|, shape (...); inf where Σ_ij is not positive definite.
    """
    w = wi + wj
    a = wi / w
    b = wj / w
    ab = a * b
    dm = mi - mj
    d = dm.shape[-1]
    entry = [[a * ci[..., k, l] + b * cj[..., k, l] + ab * dm[..., k] * dm[..., l]
              if l <= k else None for l in range(d)] for k in range(d)]
    return _logdet_entries(entry)  # type: ignore[arg-type]


def runnalls_cost(wi: np.ndarray, mi: np.ndarray, ci: np.ndarray,
                  wj: np.ndarray, mj: np.ndarray, cj: np.ndarray,
                  logdet_i: np.ndarray | None = None, logdet_j: np.ndarray | None = None
                  ) -> np.ndarray:
    r"""Runnalls' bound on the KL-divergence increase of merging i and j (3.23), vectorised.

    .. math::

        c_{ij} = \tfrac12 \left((w_i + w_j) \log|\boldsymbol{\Sigma}_{ij}|
        - w_i \log|\boldsymbol{\Sigma}_i| - w_j \log|\boldsymbol{\Sigma}_j|\right) \ge 0

    Parameters
    ----------
    wi, wj : numpy.ndarray
        Weights of the two components, shape (...).
    mi, mj : numpy.ndarray
        Their means, shape (..., d).
    ci, cj : numpy.ndarray
        Their covariances, shape (..., d, d).
    logdet_i, logdet_j : numpy.ndarray or None, optional
        log|Σ_i| and log|Σ_j| when already known (computed otherwise).

    Returns
    -------
    numpy.ndarray
        c_ij ≥ 0, shape (...).
    """
    wi = np.asarray(wi, float)
    wj = np.asarray(wj, float)
    mi, mj = np.asarray(mi, float), np.asarray(mj, float)
    ci, cj = np.asarray(ci, float), np.asarray(cj, float)
    ldi = spd_logdet(ci) if logdet_i is None else logdet_i
    ldj = spd_logdet(cj) if logdet_j is None else logdet_j
    ldm = merged_logdet(wi, mi, ci, wj, mj, cj)
    cost = 0.5 * ((wi + wj) * ldm - wi * ldi - wj * ldj)
    # The bound is ≥ 0 in exact arithmetic (log-det is concave); clip round-off.
    return np.maximum(cost, 0.0)


@functools.lru_cache(maxsize=8)
def _lower(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each lower-triangle entry of a d × d matrix, row by row (cached:
    the merge loop asks once per merge)."""
    k, l = np.tril_indices(d)
    k.setflags(write=False)
    l.setflags(write=False)
    return k, l


def _triangle(low: np.ndarray, d: int) -> list[list[np.ndarray | None]]:
    """The lower-triangle rows ``low`` (T, ...) (order of :func:`_lower`) as entry[k][l]."""
    return [[low[k * (k + 1) // 2 + l] if l <= k else None for l in range(d)]
            for k in range(d)]


def _bank_costs(i: np.ndarray, j: np.ndarray, w: np.ndarray, muT: np.ndarray,
                cL: np.ndarray, ld: np.ndarray, d: int) -> np.ndarray:
    """(3.23) for index pairs (i, j) from a bank of components stored entry-major.

    ``muT`` (d, M) and ``cL`` (T, M) hold the means and the covariances' lower triangles
    (:func:`_lower`) with the component index last, so every gather below is a contiguous
    take, and each step is one operation on all T entries.
    """
    wi, wj = w[i], w[j]
    wsum = wi + wj
    a = wi / wsum
    b = wj / wsum
    ab = a * b
    dm = muT.take(i, axis=1) - muT.take(j, axis=1)
    k, l = _lower(d)
    low = a * cL.take(i, axis=1) + b * cL.take(j, axis=1) + ab * dm[k] * dm[l]
    ldm = _logdet_entries(_triangle(low, d))  # type: ignore[arg-type]
    return np.maximum(0.5 * (wsum * ldm - wi * ld[i] - wj * ld[j]), 0.0)


def _row_costs(i: int, j: np.ndarray, w: np.ndarray, muT: np.ndarray, cL: np.ndarray,
               ld: np.ndarray, d: int) -> np.ndarray:
    """(3.23) of component ``i`` against components ``j``: :func:`_bank_costs` with i fixed.

    The merge loop calls this once per merge; i's entries are scalars, so half the gathers
    and the broadcasting of the batch version are saved (the loop's main cost).
    """
    wi = float(w[i])
    wj = w[j]
    wsum = wi + wj
    b = wj / wsum
    a = 1.0 - b
    ab = a * b
    ci = cL[:, i:i + 1]
    dm = muT.take(j, axis=1) - muT[:, i:i + 1]
    k, l = _lower(d)
    low = ci + b * (cL.take(j, axis=1) - ci) + ab * dm[k] * dm[l]
    ldm = _logdet_entries(_triangle(low, d))  # type: ignore[arg-type]
    return np.maximum(0.5 * (wsum * ldm - wi * ld[i] - wj * ld[j]), 0.0)


def cost_lower_bound(wi: np.ndarray, muTi: np.ndarray, tri: np.ndarray,
                     wj: np.ndarray, muTj: np.ndarray, trj: np.ndarray) -> np.ndarray:
    r"""A cheap lower bound on Runnalls' cost (3.23) of merging i and j.

    With a = w_i / (w_i + w_j), b = 1 − a, d = μ_i − μ_j and M = aΣ_i + bΣ_j,
    Σ_ij = M + ab d dᵀ, so log|Σ_ij| = log|M| + log(1 + ab dᵀM⁻¹d); log|M| ≥
    a log|Σ_i| + b log|Σ_j| (log-det is concave) and dᵀM⁻¹d ≥ |d|² / λ_max(M) ≥
    |d|² / max(tr Σ_i, tr Σ_j). Hence

    .. math::

        c_{ij} \ge \tfrac12 (w_i + w_j) \log\left(1 + ab \frac{|\boldsymbol{\mu}_i
        - \boldsymbol{\mu}_j|^2}{\max(\operatorname{tr}\boldsymbol{\Sigma}_i,
        \operatorname{tr}\boldsymbol{\Sigma}_j)}\right)

    Parameters
    ----------
    wi, wj : numpy.ndarray
        Weights, shape (n,).
    muTi, muTj : numpy.ndarray
        Means with the component index last, shape (d, n).
    tri, trj : numpy.ndarray
        Traces of the covariances, shape (n,).

    Returns
    -------
    numpy.ndarray
        The bound, shape (n,); ≥ 0.
    """
    wsum = wi + wj
    a = wi / wsum
    b = wj / wsum
    dd = np.sum((muTi - muTj) ** 2, axis=0)
    return 0.5 * wsum * np.log1p(a * b * dd / np.maximum(tri, trj))


def prune(weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
          min_weight: float) -> Components:
    """Drop components whose normalised weight is below ``min_weight`` (the largest stays).

    The total weight is kept (the survivors are rescaled), so callers see the same mass.

    Parameters
    ----------
    weights : numpy.ndarray
        Weights, shape (M,).
    means : numpy.ndarray
        Means, shape (M, d).
    covs : numpy.ndarray
        Covariances, shape (M, d, d).
    min_weight : float
        Smallest normalised weight kept.

    Returns
    -------
    Components
        The kept components, with the input's total weight.
    """
    w = np.asarray(weights, float)
    total = float(np.sum(w))
    keep = w >= min_weight * total
    if not np.any(keep):
        keep = w == np.max(w)
    kept = w[keep]
    return Components(kept * (total / float(np.sum(kept))), np.asarray(means)[keep],
                      np.asarray(covs)[keep])


def runnalls_reduce(weights: np.ndarray, means: np.ndarray, covs: np.ndarray, *,
                    max_components: int, min_components: int = 1,
                    threshold: float = 1e-3, prune_weight: float = 1e-9) -> Components:
    """Algorithm 1 (thesis 3.3.3; Wills et al. 2023) on raw arrays.

    Negligible components (normalised weight < ``prune_weight``) are dropped first; then the
    least-cost pair (3.23) is merged (3.22) while M > ``max_components`` or
    (M > ``min_components`` and least cost < ``threshold``). ``threshold`` applies to
    normalised weights (see the module docstring); the result keeps the input's total weight.

    Parameters
    ----------
    weights : numpy.ndarray
        Weights, shape (M,).
    means : numpy.ndarray
        Means, shape (M, d).
    covs : numpy.ndarray
        Covariances, shape (M, d, d).
    max_components : int
        M_max ≥ 1: merge while there are more components.
    min_components : int, optional
        M_min ≥ 1: the threshold rule stops at this many (default 1).
    threshold : float, optional
        λ ≥ 0 for normalised weights: merge while the least cost (3.23) is below it
        (default 10⁻³, the thesis').
    prune_weight : float, optional
        Components of smaller normalised weight are dropped first (default 10⁻⁹).

    Returns
    -------
    Components
        The reduced components.

    Raises
    ------
    ValueError
        For a limit below 1 or a negative threshold.
    """
    if max_components < 1 or min_components < 1:
        raise ValueError("max_components and min_components must be at least 1")
    if threshold < 0:
        raise ValueError("threshold must be non-negative")
    w, mu, cov = prune(weights, means, covs, prune_weight)
    total = float(np.sum(w))
    w = w / total
    m = len(w)
    lo = min(min_components, max_components)
    if m <= lo:
        return Components(w * total, mu.copy(), cov.copy())
    if m <= max_components and threshold <= 0.0:
        # Only the threshold rule could merge, and no cost (3.23) is below λ = 0.
        return Components(w * total, mu.copy(), _sym(cov))
    mu = mu.copy()
    cov = cov.copy()
    ld = spd_logdet(cov)
    active = np.ones(m, dtype=bool)
    d = mu.shape[1]
    muT = np.ascontiguousarray(mu.T)
    lk, ll = _lower(d)
    cL = np.ascontiguousarray(cov[:, lk, ll].T)  # (T, M): the lower triangles
    tr = np.trace(cov, axis1=1, axis2=2)

    # Full cost matrix once: ½M(M−1) pairs, mirrored; inf on the diagonal.
    cost = np.full((m, m), np.inf)
    iu, ju = np.triu_indices(m, k=1)
    if m <= max_components:
        # Only the threshold rule merges (M never exceeds M_max): a pair whose lower bound
        # clears λ (with a margin far above round-off) is never merged, and its cost is
        # left at inf. Every cost below λ is still in the table, and the least one is all
        # the loop reads, so the merges are the same; a merged component's costs are all
        # computed (below).
        cut = threshold * (1.0 + 1e-6) + 1e-12
        bound = cost_lower_bound(w[iu], muT.take(iu, axis=1), tr[iu], w[ju],
                                 muT.take(ju, axis=1), tr[ju])
        maybe = bound <= cut
        iu, ju = iu[maybe], ju[maybe]
    if len(iu):
        cu = _bank_costs(iu, ju, w, muT, cL, ld, d)
        cost[iu, ju] = cu
        cost[ju, iu] = cu
    row_arg = np.argmin(cost, axis=1)
    row_min = cost[np.arange(m), row_arg]

    n = m
    while n > lo:
        i = int(np.argmin(row_min))
        c_min = float(row_min[i])
        if not (n > max_components or c_min < threshold):
            break
        j = int(row_arg[i])
        if not np.isfinite(c_min):
            # Degenerate costs (non-PD merge): still honour M_max by merging i with any.
            others = np.flatnonzero(active)
            j = int(others[others != i][0])
        # Merge j into i (3.22); i keeps the result, j is retired.
        wn, mn, cn = pair_merge(w[i], mu[i], cov[i], w[j], mu[j], cov[j])
        w[i], mu[i], cov[i] = wn, mn, cn
        muT[:, i] = mn
        cL[:, i] = cn[lk, ll]
        ld[i] = spd_logdet(cn)
        active[j] = False
        w[j] = 0.0
        cost[j, :] = np.inf
        cost[:, j] = np.inf
        row_min[j] = np.inf
        n -= 1
        # O(M): new costs of the merged component against every active one.
        others = np.flatnonzero(active)
        others = others[others != i]
        if len(others):
            new = _row_costs(i, others, w, muT, cL, ld, d)
            cost[i, others] = new
            cost[others, i] = new
        row_arg[i] = int(np.argmin(cost[i]))
        row_min[i] = cost[i, row_arg[i]]
        # Rows whose minimum pointed at i or j must rescan; others may only improve via i.
        if len(others):
            stale = others[(row_arg[others] == i) | (row_arg[others] == j)]
            if len(stale):
                sub = cost[stale]
                row_arg[stale] = np.argmin(sub, axis=1)
                row_min[stale] = sub[np.arange(len(stale)), row_arg[stale]]
            better = others[cost[others, i] < row_min[others]]
            row_arg[better] = i
            row_min[better] = cost[better, i]
    keep = np.flatnonzero(active)
    return Components(w[keep] * total, mu[keep], _sym(cov[keep]))


def reduce_mixture(mixture: GaussianMixture, *, max_components: int,
                   min_components: int = 1, threshold: float = 1e-3,
                   prune_weight: float = 1e-9) -> GaussianMixture:
    """Runnalls' thresholded-KL reduction (Algorithm 1) of a :class:`GaussianMixture`.

    Parameters
    ----------
    mixture : GaussianMixture
        The mixture to reduce.
    max_components : int
        M_max ≥ 1: merge while there are more components.
    min_components : int, optional
        M_min ≥ 1: the threshold rule stops at this many (default 1).
    threshold : float, optional
        λ ≥ 0 for normalised weights: merge while the least cost (3.23) is below it
        (default 10⁻³, the thesis').
    prune_weight : float, optional
        Components of smaller normalised weight are dropped first (default 10⁻⁹).

    Returns
    -------
    GaussianMixture
        The reduced mixture, with the input's total weight.
    """
    out = runnalls_reduce(mixture.weights, mixture.means, mixture.covs,
                          max_components=max_components, min_components=min_components,
                          threshold=threshold, prune_weight=prune_weight)
    return GaussianMixture(*out)
