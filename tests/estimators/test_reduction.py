"""Merge (3.22) and Runnalls reduction (Algorithm 1) against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.reduction import (
    cost_lower_bound,
    merge,
    prune,
    reduce_mixture,
    runnalls_cost,
    runnalls_reduce,
)


def random_mixture(rng: np.random.Generator, m: int, d: int = 4, spread: float = 3.0
                   ) -> GaussianMixture:
    w = rng.random(m) + 0.05
    mu = rng.normal(size=(m, d)) * spread
    L = rng.normal(size=(m, d, d)) * 0.4
    P = L @ np.swapaxes(L, 1, 2) + 0.05 * np.eye(d)
    return GaussianMixture(w / w.sum(), mu, P)


def test_merge_preserves_mean_and_covariance() -> None:
    mix = random_mixture(np.random.default_rng(1), 7)
    w, mu, cov = merge(mix.weights, mix.means, mix.covs)
    assert w == pytest.approx(1.0)
    np.testing.assert_allclose(mu, mix.mean(), atol=1e-12)
    np.testing.assert_allclose(cov, mix.covariance(), atol=1e-12)


def test_runnalls_cost_closed_form_two_components() -> None:
    # Hand computation of (3.23) for two 2-D components.
    wi, wj = 0.3, 0.7
    mi, mj = np.array([0.0, 0.0]), np.array([1.0, 2.0])
    ci, cj = np.diag([1.0, 2.0]), np.array([[0.5, 0.1], [0.1, 0.3]])
    a, b = wi / (wi + wj), wj / (wi + wj)
    d = mi - mj
    cij = a * ci + b * cj + a * b * np.outer(d, d)
    expected = 0.5 * ((wi + wj) * np.log(np.linalg.det(cij)) - wi * np.log(np.linalg.det(ci))
                      - wj * np.log(np.linalg.det(cj)))
    got = runnalls_cost(np.array([wi]), mi[None], ci[None], np.array([wj]), mj[None], cj[None])
    assert got[0] == pytest.approx(expected, rel=1e-12)
    # Identical components cost nothing to merge.
    same = runnalls_cost(np.array([0.5]), mi[None], ci[None], np.array([0.5]), mi[None], ci[None])
    assert same[0] == pytest.approx(0.0, abs=1e-14)


def naive_runnalls(mix: GaussianMixture, m_max: int, m_min: int, lam: float
                   ) -> GaussianMixture:
    """Algorithm 1 with every cost recomputed from scratch at every iteration."""
    w = list(mix.weights / mix.weights.sum())
    mu = list(mix.means)
    cov = list(mix.covs)
    while True:
        n = len(w)
        if n <= m_min:
            break
        best, pair = np.inf, None
        for i in range(n):
            for j in range(i + 1, n):
                c = runnalls_cost(np.array([w[i]]), mu[i][None], cov[i][None],
                                  np.array([w[j]]), mu[j][None], cov[j][None])[0]
                if c < best:
                    best, pair = c, (i, j)
        if not (n > m_max or best < lam):
            break
        i, j = pair
        wm, mm, cm = merge(np.array([w[i], w[j]]), np.stack([mu[i], mu[j]]),
                           np.stack([cov[i], cov[j]]))
        for k in (j, i):
            del w[k], mu[k], cov[k]
        w.append(wm)
        mu.append(mm)
        cov.append(cm)
    return GaussianMixture(np.array(w), np.array(mu), np.array(cov))


def _sorted(mix: GaussianMixture) -> np.ndarray:
    key = np.column_stack([mix.weights, mix.means])
    return key[np.lexsort(key.T[::-1])]


@pytest.mark.parametrize("m_max,lam", [(5, 0.0), (12, 1e-3), (3, 0.05)])
def test_fast_reduction_matches_naive_algorithm(m_max: int, lam: float) -> None:
    mix = random_mixture(np.random.default_rng(7), 14, d=2, spread=1.5)
    fast = reduce_mixture(mix, max_components=m_max, threshold=lam, prune_weight=0.0)
    slow = naive_runnalls(mix, m_max, 1, lam)
    assert fast.n_components == slow.n_components
    np.testing.assert_allclose(_sorted(fast), _sorted(slow), atol=1e-10)


@pytest.mark.parametrize("d", [2, 4])
def test_cost_lower_bound_is_below_the_cost(d: int) -> None:
    rng = np.random.default_rng(11)
    n = 2000
    w = rng.uniform(1e-4, 1.0, (2, n))
    mu = rng.normal(size=(2, n, d)) * rng.uniform(0.01, 10.0, (1, n, 1))
    L = rng.normal(size=(2, n, d, d)) * rng.uniform(0.05, 3.0, (2, n, 1, 1))
    P = L @ np.swapaxes(L, -1, -2) + 1e-3 * np.eye(d)
    exact = runnalls_cost(w[0], mu[0], P[0], w[1], mu[1], P[1])
    tr = np.trace(P, axis1=-2, axis2=-1)
    bound = cost_lower_bound(w[0], mu[0].T, tr[0], w[1], mu[1].T, tr[1])
    assert np.all(bound >= 0.0)
    assert np.all(bound <= exact * (1 + 1e-9) + 1e-12)
    assert np.mean(bound > 1e-3) > 0.3  # and it is not a trivial bound


@pytest.mark.parametrize("spread,lam", [(1.0, 0.01), (0.6, 0.01), (0.3, 0.05)])
def test_threshold_only_reduction_matches_naive_algorithm(spread: float, lam: float) -> None:
    # M ≤ M_max: only the threshold rule merges, the path that leaves out the pairs whose
    # lower bound clears λ (with spread 1.0, 38 % of them).
    mix = random_mixture(np.random.default_rng(5), 40, d=4, spread=spread)
    fast = reduce_mixture(mix, max_components=50, threshold=lam, prune_weight=0.0)
    slow = naive_runnalls(mix, 50, 1, lam)
    assert 1 < fast.n_components < 40
    assert fast.n_components == slow.n_components
    np.testing.assert_allclose(_sorted(fast), _sorted(slow), atol=1e-10)


def test_reduction_preserves_total_moments() -> None:
    mix = random_mixture(np.random.default_rng(3), 30)
    red = reduce_mixture(mix, max_components=4, prune_weight=0.0)
    np.testing.assert_allclose(red.mean(), mix.mean(), atol=1e-10)
    np.testing.assert_allclose(red.covariance(), mix.covariance(), atol=1e-9)


def test_threshold_is_relative_to_normalised_weights() -> None:
    mix = random_mixture(np.random.default_rng(5), 20, d=2, spread=1.0)
    # The raw cost is linear in the weights ...
    c1 = runnalls_cost(mix.weights[:1], mix.means[:1], mix.covs[:1],
                       mix.weights[1:2], mix.means[1:2], mix.covs[1:2])
    c10 = runnalls_cost(10 * mix.weights[:1], mix.means[:1], mix.covs[:1],
                        10 * mix.weights[1:2], mix.means[1:2], mix.covs[1:2])
    assert c10[0] == pytest.approx(10 * c1[0], rel=1e-12)
    # ... so the reduction normalises first: scaling all weights changes nothing but the mass.
    scaled = GaussianMixture(mix.weights * 37.0, mix.means, mix.covs)
    a = reduce_mixture(mix, max_components=50, threshold=0.01)
    b = reduce_mixture(scaled, max_components=50, threshold=0.01)
    assert a.n_components == b.n_components < 20
    np.testing.assert_allclose(b.weights, 37.0 * a.weights, rtol=1e-10)
    np.testing.assert_allclose(b.means, a.means, atol=1e-12)
    # A larger threshold merges more.
    c = reduce_mixture(mix, max_components=50, threshold=0.05)
    assert c.n_components < a.n_components


def test_min_components_stops_threshold_merging() -> None:
    mix = random_mixture(np.random.default_rng(9), 10, d=2, spread=0.01)
    red = reduce_mixture(mix, max_components=10, min_components=4, threshold=1e9)
    assert red.n_components == 4


def test_prune_drops_negligible_and_keeps_mass() -> None:
    w = np.array([0.5, 0.5 - 1e-12, 1e-12])
    out = prune(w * 2, np.zeros((3, 2)), np.repeat(np.eye(2)[None], 3, 0), 1e-9)
    assert len(out.weights) == 2
    assert out.weights.sum() == pytest.approx(2.0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 40), m_max=st.integers(1, 15),
       lam=st.sampled_from([0.0, 1e-3, 0.1]))
def test_reduction_properties(seed: int, m: int, m_max: int, lam: float) -> None:
    mix = random_mixture(np.random.default_rng(seed), m, d=4, spread=2.0)
    out = runnalls_reduce(mix.weights, mix.means, mix.covs, max_components=m_max,
                          threshold=lam)
    assert len(out.weights) <= max(m_max, 1)
    assert len(out.weights) <= m
    assert np.all(out.weights > 0)
    assert out.weights.sum() == pytest.approx(1.0)
    assert np.all(np.isfinite(out.means)) and np.all(np.isfinite(out.covs))
    np.testing.assert_allclose(out.covs, np.swapaxes(out.covs, 1, 2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(out.covs) > 0)
