"""The weighted EM, its BIC choice and the last-known-position ring, each against an
independent result: a known mixture's own samples, replicated points, closed-form
moments and a Monte Carlo walk."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from uavmission.core import mixture_fit as mf
from uavmission.core.mixture import GaussianMixture

TRUE = GaussianMixture(
    [0.5, 0.3, 0.2],
    [[0.0, 0.0], [60.0, 10.0], [20.0, 70.0]],
    [[[100.0, 30.0], [30.0, 50.0]], [[40.0, 0.0], [0.0, 40.0]],
     [[200.0, -50.0], [-50.0, 80.0]]],
)


def samples(m: GaussianMixture, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    counts = np.round(np.asarray(m.weights) * n).astype(int)
    return np.concatenate([rng.multivariate_normal(m.means[k], m.covs[k], c)
                           for k, c in enumerate(counts)])


def matched(fit: GaussianMixture, true: GaussianMixture) -> list[int]:
    """For each true component, the fitted one with the nearest mean."""
    d = np.linalg.norm(fit.means[None, :, :] - true.means[:, None, :], axis=2)
    order = list(np.argmin(d, axis=1))
    assert len(set(order)) == true.n_components
    return order


def test_em_recovers_a_known_mixture_from_its_own_samples() -> None:
    x = samples(TRUE, 10_000, seed=1)
    res = mf.weighted_em(x, np.ones(len(x)), 3, seed=3)
    assert res.converged
    idx = matched(res.mixture, TRUE)
    for k, j in enumerate(idx):
        # Tolerances: ~4 standard errors for n_k ≥ 2000 samples.
        assert res.mixture.weights[j] == pytest.approx(TRUE.weights[k], abs=0.02)
        sd = np.sqrt(np.diag(TRUE.covs[k]))
        assert np.all(np.abs(res.mixture.means[j] - TRUE.means[k]) < 0.15 * sd)
        scale = np.sqrt(np.outer(np.diag(TRUE.covs[k]), np.diag(TRUE.covs[k])))
        assert np.all(np.abs(res.mixture.covs[j] - TRUE.covs[k]) < 0.1 * scale)


def test_integer_weights_equal_replicated_points() -> None:
    rng = np.random.default_rng(2)
    x = samples(TRUE, 600, seed=2)
    w = rng.integers(1, 4, len(x)).astype(float)
    init = GaussianMixture([1 / 3] * 3, TRUE.means + 3.0, TRUE.covs * 1.5)
    a = mf.weighted_em(x, w, 3, init=init, tol=1e-12, max_iter=500)
    b = mf.weighted_em(np.repeat(x, w.astype(int), axis=0), np.ones(int(w.sum())), 3,
                       init=init, tol=1e-12, max_iter=500)
    np.testing.assert_allclose(a.mixture.weights, b.mixture.weights, atol=1e-8)
    np.testing.assert_allclose(a.mixture.means, b.mixture.means, atol=1e-6)
    np.testing.assert_allclose(a.mixture.covs, b.mixture.covs, rtol=1e-6)


def test_one_component_with_point_spread_is_the_moment_match() -> None:
    # A mixture of Gaussians N(x_i, S_i) has covariance Σ w_i (S_i + (x_i − μ)(x_i − μ)ᵀ).
    rng = np.random.default_rng(4)
    x = rng.normal(size=(50, 2)) * [30.0, 10.0]
    w = rng.uniform(0.5, 2.0, 50)
    var = rng.uniform(1.0, 25.0, 50)
    res = mf.weighted_em(x, w, 1, point_cov=var)
    p = w / w.sum()
    mu = p @ x
    cov = (p[:, None, None] * (np.einsum("ia,ib->iab", x - mu, x - mu)
                               + var[:, None, None] * np.eye(2))).sum(axis=0)
    np.testing.assert_allclose(res.mixture.means[0], mu, atol=1e-9)
    np.testing.assert_allclose(res.mixture.covs[0], cov, rtol=1e-6)


@pytest.mark.parametrize("k_true", [1, 2, 3])
def test_bic_chooses_the_true_number_of_components(k_true: int) -> None:
    means = np.array([[0.0, 0.0], [80.0, 0.0], [40.0, 70.0]])[:k_true]
    m = GaussianMixture(np.full(k_true, 1.0 / k_true), means,
                        np.stack([np.diag([60.0, 40.0])] * k_true))
    x = samples(m, 3000, seed=10 + k_true)
    fit = mf.fit_mixture(x, np.ones(len(x)), max_components=6)
    assert fit.n_components == k_true
    assert int(np.argmin(fit.bic)) + 1 == k_true


def test_kish_n_eff() -> None:
    assert mf.kish_n_eff(np.ones(40)) == pytest.approx(40)
    assert mf.kish_n_eff(np.array([1.0, 0.0, 0.0])) == pytest.approx(1)


# ----------------------------------------------------------------------------- LKP ring
T, V, SD = 1800.0, 1.0, 0.3  # 30 min at 1 ± 0.3 m/s


def test_lkp_density_integrates_to_one() -> None:
    total, _ = integrate.quad(lambda r: 2 * math.pi * r * mf.lkp_radial_density(
        np.array([r]), T, V, SD)[0], 0, T * (V + 8 * SD), limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)


def test_lkp_radial_profile_against_a_monte_carlo_walk() -> None:
    # Independent: walkers with a truncated-normal speed and a uniform heading; the
    # histogram of their distance, per ring area, against the closed form.
    rng = np.random.default_rng(5)
    v = rng.normal(V, SD, 2_000_000)
    v = v[v >= 0][:1_000_000]
    theta = rng.uniform(0, 2 * math.pi, len(v))
    pts = np.stack([v * T * np.cos(theta), v * T * np.sin(theta)], axis=1)
    rho = np.hypot(*pts.T)
    edges = np.linspace(300.0, 3200.0, 30)
    counts, _ = np.histogram(rho, edges)
    ring_area = math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    empirical = counts / len(v) / ring_area
    mid = 0.5 * (edges[1:] + edges[:-1])
    exact = np.array([integrate.quad(lambda r: 2 * math.pi * r * mf.lkp_radial_density(
        np.array([r]), T, V, SD)[0], a, b)[0] for a, b in zip(edges[:-1], edges[1:],
                                                               strict=True)]) / ring_area
    # Within 4 Poisson standard errors of each bin's expected count.
    expected = exact * ring_area * len(v)
    assert np.all(np.abs(counts - expected) <= 4 * np.sqrt(expected) + 1)
    # The peak lies at v̄ t (the profile ρ p(ρ) is the speed density).
    assert mid[np.argmax(empirical * mid)] == pytest.approx(V * T, rel=0.06)


def test_lkp_grid_holds_the_ring_mass_and_a_fit_reproduces_it() -> None:
    centres, masses, h = mf.lkp_grid(np.array([10.0, -5.0]), T, V, SD, cells=100)
    assert masses.sum() == pytest.approx(1.0, abs=0.01)
    fit = mf.fit_mixture(centres, masses, max_components=10,
                         point_cov=np.eye(2) * h * h / 12)
    q = mf.fit_quality(fit.mixture, centres, masses, h * h)
    assert fit.n_components >= 4  # a ring needs several components around it
    assert q.l1 < 0.1 and q.mass_outside == 0.0
    np.testing.assert_allclose(fit.mixture.mean(), [10.0, -5.0], atol=0.03 * V * T)


def test_fit_quality_of_the_exact_mixture_is_small() -> None:
    g = np.linspace(-60, 130, 120)
    gx, gy = np.meshgrid(g, g)
    c = np.stack([gx.ravel(), gy.ravel()], axis=1)
    h = g[1] - g[0]
    masses = TRUE.pdf(c) * h * h
    q = mf.fit_quality(TRUE, c, masses, h * h)
    assert q.l1 < 0.01
    # Half of the plane: the mass outside is the mixture's mass at x < 30.
    poly = np.array([[30.0, -1e4], [1e4, -1e4], [1e4, 1e4], [30.0, 1e4]])
    from scipy.stats import norm

    left = sum(w * norm.cdf(30.0, m[0], math.sqrt(cv[0, 0]))
               for w, m, cv in zip(TRUE.weights, TRUE.means, TRUE.covs, strict=True))
    q2 = mf.fit_quality(TRUE, c, masses, h * h, poly)
    assert q2.mass_outside == pytest.approx(left, abs=0.005)
