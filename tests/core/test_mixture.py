"""GaussianMixture against scipy, numerical integration and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.stats import multivariate_normal

from uavmission.core.mixture import GaussianMixture, covariance_from_sigma, max_density


def random_mixture(rng: np.random.Generator, m: int, d: int, scale: float = 1.0):
    weights = rng.uniform(0.1, 1.0, m)
    means = rng.normal(0.0, 3.0 * scale, (m, d))
    a = rng.normal(0.0, scale, (m, d, d))
    covs = a @ np.swapaxes(a, 1, 2) + 0.2 * scale**2 * np.eye(d)
    return GaussianMixture(weights, means, covs)


def scipy_pdf(g: GaussianMixture, pts: np.ndarray) -> np.ndarray:
    return sum(
        w * multivariate_normal(mu, c).pdf(pts)
        for w, mu, c in zip(g.weights, g.means, g.covs, strict=True)
    )


@settings(max_examples=30, deadline=None, database=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 5), d=st.integers(1, 4))
def test_pdf_matches_scipy(seed: int, m: int, d: int) -> None:
    rng = np.random.default_rng(seed)
    g = random_mixture(rng, m, d)
    pts = rng.normal(0.0, 4.0, (7, 3, d))
    got = g.pdf(pts)
    assert got.shape == (7, 3)
    want = scipy_pdf(g, pts.reshape(-1, d)).reshape(7, 3)
    # Relative rounding grows with the exponent (points up to ~20 sigma away).
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(np.exp(g.log_pdf(pts)), want, rtol=1e-9, atol=1e-300)
    comps = g.component_pdfs(pts)
    assert comps.shape == (7, 3, m)
    np.testing.assert_allclose(comps.sum(axis=-1), got, rtol=1e-13, atol=1e-300)


def test_log_pdf_is_finite_where_pdf_underflows() -> None:
    g = GaussianMixture([0.3, 0.7], [[0.0, 0.0], [1.0, 0.0]], [np.eye(2) * 0.01] * 2)
    far = np.array([1000.0, 0.0])
    assert g.pdf(far) == 0.0
    # Closest component dominates: log(0.7 N(far; [1, 0], 0.01 I)).
    want = np.log(0.7) - np.log(2 * np.pi * 0.01) - 0.5 * 999.0**2 / 0.01
    np.testing.assert_allclose(g.log_pdf(far), want, rtol=1e-12)


def test_single_point_and_shape_errors() -> None:
    g = GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(2)])
    np.testing.assert_allclose(g.pdf([0.0, 0.0]), 1.0 / (2 * np.pi))
    assert np.ndim(g.pdf([0.0, 0.0])) == 0
    with pytest.raises(ValueError):
        g.pdf(np.zeros(3))
    with pytest.raises(ValueError):
        GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(3)])
    with pytest.raises(ValueError):
        GaussianMixture([1.0, 1.0], [[0.0, 0.0]], [np.eye(2)])
    with pytest.raises(ValueError, match="positive definite"):
        GaussianMixture([1.0], [[0.0, 0.0]], [[[1.0, 2.0], [2.0, 1.0]]])
    with pytest.raises(ValueError, match="symmetric"):
        GaussianMixture([1.0], [[0.0, 0.0]], [[[1.0, 0.5], [0.0, 1.0]]])
    with pytest.raises(ValueError, match="non-negative"):
        GaussianMixture([-1.0], [[0.0, 0.0]], [np.eye(2)])
    with pytest.raises(ValueError, match="finite"):
        GaussianMixture([1.0], [[np.nan, 0.0]], [np.eye(2)])


def test_arrays_are_float_and_read_only() -> None:
    g = GaussianMixture([1], [[0, 1]], [[[2, 0], [0, 3]]])
    assert g.weights.dtype == float and g.means.dtype == float and g.covs.dtype == float
    assert (g.n_components, g.dim) == (1, 2)
    with pytest.raises(ValueError):
        g.means[0, 0] = 5.0


def test_marginal_of_state_matches_integration_over_velocity() -> None:
    rng = np.random.default_rng(3)
    g = random_mixture(rng, 2, 3, scale=0.7)
    pos = g.marginal([0, 1])
    assert pos.dim == 2
    p = np.array([0.4, -0.8])
    lim = 40.0
    want, _ = integrate.quad(
        lambda v: float(g.pdf(np.array([p[0], p[1], v]))),
        -lim,
        lim,
        points=list(g.means[:, 2]),
        limit=200,
    )
    np.testing.assert_allclose(pos.pdf(p), want, rtol=1e-7)


@settings(max_examples=12, deadline=None, database=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_marginal_of_4d_state_matches_quadrature(seed: int) -> None:
    rng = np.random.default_rng(seed)
    g = random_mixture(rng, 3, 4, scale=0.8)
    pos = g.marginal([0, 1])
    p = rng.normal(0.0, 2.0, 2)
    # Integrate over (vx, vy) with a fine tensor trapezoid grid (spectrally accurate here).
    sd = np.sqrt(np.max(g.covs[:, 2:, 2:].diagonal(axis1=1, axis2=2)))
    lo = np.min(g.means[:, 2:]) - 9 * sd
    hi = np.max(g.means[:, 2:]) + 9 * sd
    v = np.linspace(lo, hi, 241)
    vx, vy = np.meshgrid(v, v, indexing="ij")
    pts = np.stack([np.full_like(vx, p[0]), np.full_like(vx, p[1]), vx, vy], axis=-1)
    want = integrate.trapezoid(integrate.trapezoid(g.pdf(pts), v, axis=1), v)
    np.testing.assert_allclose(pos.pdf(p), want, rtol=1e-6, atol=1e-12)


def test_marginal_picks_and_orders_coordinates() -> None:
    means = np.array([[1.0, 2.0, 3.0]])
    cov = np.array([[[4.0, 1.0, 0.5], [1.0, 5.0, 0.2], [0.5, 0.2, 6.0]]])
    g = GaussianMixture([2.0], means, cov)
    m = g.marginal([2, 0])
    np.testing.assert_array_equal(m.means, [[3.0, 1.0]])
    np.testing.assert_array_equal(m.covs, [[[6.0, 0.5], [0.5, 4.0]]])
    assert m.total_weight == 2.0
    for bad in ([], [0, 0], [3]):
        with pytest.raises(ValueError):
            g.marginal(bad)


def test_mean_and_covariance_vs_monte_carlo() -> None:
    rng = np.random.default_rng(11)
    g = random_mixture(rng, 3, 2)
    pi = g.weights / g.weights.sum()
    n = 400_000
    comp = rng.choice(3, size=n, p=pi)
    chol = np.linalg.cholesky(g.covs)
    x = g.means[comp] + np.einsum("nij,nj->ni", chol[comp], rng.standard_normal((n, 2)))
    np.testing.assert_allclose(g.mean(), x.mean(axis=0), atol=0.03)
    np.testing.assert_allclose(g.covariance(), np.cov(x.T), rtol=0.02, atol=0.05)


def test_mean_and_covariance_exact_two_points() -> None:
    # Two equal-weight spikes at +-a: covariance a^2 + s^2 along x (total variance law).
    a, s = 3.0, 0.5
    g = GaussianMixture([5.0, 5.0], [[-a, 1.0], [a, 1.0]], [np.eye(2) * s**2] * 2)
    np.testing.assert_allclose(g.mean(), [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(g.covariance(), np.diag([a**2 + s**2, s**2]), rtol=1e-14)


def test_normalised() -> None:
    g = GaussianMixture([2.0, 6.0], [[0.0], [1.0]], [[[1.0]], [[2.0]]])
    n = g.normalised()
    np.testing.assert_allclose(n.weights, [0.25, 0.75])
    assert n.total_weight == pytest.approx(1.0)
    np.testing.assert_allclose(n.pdf(np.array([[0.3]])), g.pdf(np.array([[0.3]])) / 8.0)
    with pytest.raises(ValueError):
        GaussianMixture([0.0], [[0.0]], [[[1.0]]]).normalised()


@settings(max_examples=25, deadline=None, database=None, derandomize=True)
@given(sx=st.floats(0.05, 10.0), sy=st.floats(0.05, 10.0), angle=st.floats(-360.0, 360.0))
def test_covariance_from_sigma(sx: float, sy: float, angle: float) -> None:
    c = covariance_from_sigma((sx, sy), angle)
    np.testing.assert_allclose(c, c.T)
    ev, vec = np.linalg.eigh(c)
    np.testing.assert_allclose(np.sort(ev), np.sort([sx**2, sy**2]), rtol=1e-9)
    # The first axis (variance sx^2) points along angle_deg.
    u = np.array([np.cos(np.deg2rad(angle)), np.sin(np.deg2rad(angle))])
    np.testing.assert_allclose(u @ c @ u, sx**2, rtol=1e-9)


def test_covariance_from_sigma_known_value() -> None:
    c = covariance_from_sigma((2.0, 1.0), 90.0)
    np.testing.assert_allclose(c, np.diag([1.0, 4.0]), atol=1e-12)
    with pytest.raises(ValueError):
        covariance_from_sigma((0.0, 1.0), 0.0)


def test_max_density_single_and_separated() -> None:
    g = GaussianMixture([1.0], [[2.0, -1.0]], [covariance_from_sigma((1.0, 0.3), 20)])
    h, x = max_density(g)
    np.testing.assert_allclose(x, [2.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(h, 1.0 / (2 * np.pi * 0.3), rtol=1e-9)
    # A heavy wide component and a light narrow one: the narrow one is the higher peak.
    g2 = GaussianMixture(
        [0.9, 0.1], [[0.0, 0.0], [10.0, 10.0]], [np.eye(2) * 4.0, np.eye(2) * 0.01]
    )
    h2, x2 = max_density(g2)
    np.testing.assert_allclose(x2, [10.0, 10.0], atol=1e-4)
    assert h2 >= g2.pdf(np.array([10.0, 10.0])) * (1 - 1e-12)


def test_max_density_merged_peak_beats_means_and_brute_force() -> None:
    # Two overlapping components: the mode lies between the means, higher than at either.
    g = GaussianMixture([0.5, 0.5], [[-0.6, 0.0], [0.6, 0.2]], [np.eye(2), np.eye(2) * 1.2])
    h, x = max_density(g)
    assert h > g.pdf(g.means).max()
    xs = np.linspace(-3, 3, 601)
    grid = np.stack(np.meshgrid(xs, xs), axis=-1)
    brute = g.pdf(grid).max()
    assert brute <= h * (1 + 1e-9)
    assert h - brute < 1e-4 * h
    np.testing.assert_allclose(g.pdf(x), h)


def test_equality_and_hash() -> None:
    a = GaussianMixture([1.0], [[0.0, 1.0]], [np.eye(2)])
    b = GaussianMixture([1], [[0, 1]], [np.eye(2)])
    c = GaussianMixture([2.0], [[0.0, 1.0]], [np.eye(2)])
    assert a == b and hash(a) == hash(b)
    assert a != c
    assert len({a, b, c}) == 2


def test_max_density_in_one_and_four_dimensions() -> None:
    g1 = GaussianMixture([0.3, 0.7], [[0.0], [5.0]], [[[1.0]], [[4.0]]])
    h1, x1 = max_density(g1)
    xs = np.linspace(-5, 10, 30001)[:, None]
    np.testing.assert_allclose(h1, g1.pdf(xs).max(), rtol=1e-7)
    assert x1.shape == (1,)
    rng = np.random.default_rng(1)
    g4 = random_mixture(rng, 3, 4)
    h4, x4 = max_density(g4)
    assert h4 >= g4.pdf(g4.means).max()
    np.testing.assert_allclose(g4.grad_pdf(x4), 0.0, atol=1e-8 * h4)


def test_grad_pdf_matches_finite_differences() -> None:
    rng = np.random.default_rng(4)
    g = random_mixture(rng, 3, 3)
    p = rng.normal(0, 2, (5, 3))
    eps = 1e-6
    fd = np.stack(
        [(g.pdf(p + eps * e) - g.pdf(p - eps * e)) / (2 * eps) for e in np.eye(3)], axis=-1
    )
    np.testing.assert_allclose(g.grad_pdf(p), fd, rtol=1e-6, atol=1e-12)
