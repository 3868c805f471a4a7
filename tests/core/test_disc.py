"""Disc integrals against closed forms, scipy's non-central chi-square and dblquad."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.stats import ncx2, norm

from uavmission.core.disc import disc_mass, disc_mass_polar, disc_mass_small
from uavmission.core.mixture import GaussianMixture, covariance_from_sigma


def iso(w: float, mu, s: float) -> GaussianMixture:
    return GaussianMixture([w], [mu], [np.eye(2) * s * s])


@pytest.mark.parametrize("r_over_s", [0.1, 0.5, 1.0, 2.0, 4.0])
def test_centred_isotropic_closed_form(r_over_s: float) -> None:
    s, w = 1.7, 0.6
    r = r_over_s * s
    g = iso(w, [2.0, -3.0], s)
    want = w * (1.0 - np.exp(-(r**2) / (2 * s**2)))
    np.testing.assert_allclose(disc_mass(g, np.array([2.0, -3.0]), r), want, rtol=1e-9)


@settings(max_examples=40, deadline=None, database=None, derandomize=True)
@given(
    s=st.floats(0.3, 5.0),
    r_over_s=st.floats(0.05, 2.5),
    dist_over_s=st.floats(0.0, 4.0),
    phi=st.floats(0.0, 2 * np.pi),
)
def test_off_centre_vs_noncentral_chi2(s, r_over_s, dist_over_s, phi) -> None:
    # P(|X - c| < r) for X ~ N(mu, s^2 I) = ncx2.cdf(r^2/s^2, 2, |mu - c|^2/s^2).
    r = r_over_s * s
    mu = np.array([1.0, 2.0])
    c = mu + dist_over_s * s * np.array([np.cos(phi), np.sin(phi)])
    want = ncx2.cdf(r**2 / s**2, 2, dist_over_s**2)
    got = disc_mass(iso(1.0, mu, s), c, r)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-10)


@settings(max_examples=60, deadline=None, database=None, derandomize=True)
@given(
    s_over_r=st.floats(0.001, 0.2),
    dist_over_r=st.floats(0.0, 1.3),
    phi=st.floats(0.0, 2 * np.pi),
)
def test_narrow_component_vs_noncentral_chi2(s_over_r, dist_over_r, phi) -> None:
    # Components far narrower than the disc, anywhere including astride the rim.
    r = 2.0
    s = s_over_r * r
    c = np.array([-1.0, 0.5])
    mu = c + dist_over_r * r * np.array([np.cos(phi), np.sin(phi)])
    want = ncx2.cdf(r**2 / s**2, 2, (dist_over_r * r / s) ** 2)
    np.testing.assert_allclose(disc_mass(iso(1.0, mu, s), c, r), want, atol=2e-6)


def _thin_axis_aligned_reference(mu, sx, sy, c, r) -> float:
    """int N(x; mux, sx) P(y in chord(x)) dx by adaptive quadrature (independent rule)."""

    def f(x: float) -> float:
        h = np.sqrt(max(r * r - (x - c[0]) ** 2, 0.0))
        return norm.pdf(x, mu[0], sx) * (
            norm.cdf(c[1] + h, mu[1], sy) - norm.cdf(c[1] - h, mu[1], sy)
        )

    lo, hi = max(c[0] - r, mu[0] - 12 * sx), min(c[0] + r, mu[0] + 12 * sx)
    if lo >= hi:
        return 0.0
    # Many break points so the adaptive rule cannot step over a thin feature.
    pts = np.linspace(lo, hi, 60)[1:-1]
    val, _ = integrate.quad(f, lo, hi, epsabs=1e-14, epsrel=1e-12, limit=2000, points=pts)
    return val


@pytest.mark.parametrize(
    "offset",
    [(0.0, 0.0), (0.7, 0.1), (0.98, 0.0), (0.3, 0.95), (1.02, 0.0), (0.8, 0.8), (0.0, 1.0)],
)
@pytest.mark.parametrize("sy", [0.02, 0.001])
def test_thin_anisotropic_component(offset, sy: float) -> None:
    # A needle (sx = r/2, sy = r/50 or r/1000) rotated about the disc centre: the disc is
    # rotation invariant, so every rotation must match the axis-aligned reference.
    r, sx = 1.0, 0.5
    c = np.array([3.0, -2.0])
    want = _thin_axis_aligned_reference(c + np.array(offset), sx, sy, c, r)
    for angle in (0.0, 30.0, 90.0, 137.0):
        a = np.deg2rad(angle)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        mu = c + rot @ np.array(offset)
        g = GaussianMixture([1.0], [mu], [covariance_from_sigma((sx, sy), angle)])
        np.testing.assert_allclose(disc_mass(g, c, r), want, atol=5e-5, err_msg=f"{angle}")


@pytest.mark.parametrize("s_over_r", [0.19999, 0.2, 0.20001])
def test_rules_agree_at_the_switch(s_over_r: float) -> None:
    r = 1.5
    s = s_over_r * r
    centres = np.array([[0.0, 0.0], [1.0, 0.3], [1.5, 0.0], [1.9, -0.4]])
    want = ncx2.cdf(r**2 / s**2, 2, np.sum(centres**2, axis=-1) / s**2)
    np.testing.assert_allclose(disc_mass(iso(1.0, [0.0, 0.0], s), centres, r), want, atol=1e-7)


def test_polar_rule_exact_for_wide_but_loses_narrow_components() -> None:
    c, r = np.zeros(2), 1.0
    wide = iso(1.0, [0.6, 0.0], 0.5)
    want_wide = ncx2.cdf(1 / 0.25, 2, (0.6 / 0.5) ** 2)
    np.testing.assert_allclose(disc_mass_polar(wide, c, r), want_wide, rtol=1e-12)
    narrow = iso(1.0, [0.5, 0.0], 0.01)  # entirely inside the disc
    assert disc_mass_polar(narrow, c, r) < 0.5  # why disc_mass switches rules
    np.testing.assert_allclose(disc_mass(narrow, c, r), 1.0, atol=1e-9)


def test_mixture_of_wide_and_narrow_components() -> None:
    g = GaussianMixture(
        [0.5, 0.3, 0.2],
        [[0.0, 0.0], [0.9, 0.1], [5.0, 5.0]],
        [np.eye(2) * 1.0, np.eye(2) * 0.03**2, np.eye(2) * 0.05**2],
    )
    c, r = np.array([0.1, 0.0]), 1.0
    want = (
        0.5 * ncx2.cdf(1.0, 2, 0.01)
        + 0.3 * ncx2.cdf(1 / 0.03**2, 2, (0.8**2 + 0.1**2) / 0.03**2)
        + 0.0
    )
    np.testing.assert_allclose(disc_mass(g, c, r), want, atol=1e-6)


def test_anisotropic_vs_dblquad() -> None:
    cov = covariance_from_sigma((1.2, 0.4), 35.0)
    g = GaussianMixture([0.7, 0.3], [[0.5, 0.2], [-1.0, 1.0]], [cov, np.diag([0.5, 2.0])])
    c, r = np.array([0.2, 0.6]), 1.3

    def f(y, x):
        return float(g.pdf(np.array([x, y])))

    want, _ = integrate.dblquad(
        f,
        c[0] - r,
        c[0] + r,
        lambda x: c[1] - np.sqrt(max(r * r - (x - c[0]) ** 2, 0.0)),
        lambda x: c[1] + np.sqrt(max(r * r - (x - c[0]) ** 2, 0.0)),
        epsabs=1e-12,
        epsrel=1e-10,
    )
    np.testing.assert_allclose(disc_mass(g, c, r), want, rtol=1e-7)


def test_vectorised_over_centres() -> None:
    g = iso(1.0, [0.0, 0.0], 1.0)
    centres = np.random.default_rng(0).normal(0, 2, (4, 5, 2))
    got = disc_mass(g, centres, 0.8)
    assert got.shape == (4, 5)
    d2 = np.sum(centres**2, axis=-1)
    np.testing.assert_allclose(got, ncx2.cdf(0.64, 2, d2), rtol=1e-8)
    small = disc_mass_small(g, centres, 0.8)
    assert small.shape == (4, 5)


def test_small_footprint_approximation_converges() -> None:
    # Relative error of pi r^2 h(c) shrinks like r^2 (2.16).
    g = GaussianMixture([1.0], [[0.0, 0.0]], [covariance_from_sigma((1.0, 0.6), 25.0)])
    c = np.array([0.4, -0.3])
    errs = []
    for r in (0.2, 0.1, 0.05):
        exact = disc_mass(g, c, r)
        errs.append(abs(disc_mass_small(g, c, r) - exact) / exact)
    assert errs[0] < 0.02
    assert errs[1] < errs[0] / 3.5 and errs[2] < errs[1] / 3.5


def test_small_footprint_centred_isotropic_formula() -> None:
    # pi r^2 h(mu) = r^2 / 2s^2 =: x, against the exact 1 - exp(-x): ratio x / (1 - e^-x).
    s, r = 1.0, 0.3
    x = r * r / (2 * s * s)
    c = np.zeros(2)
    g = iso(1.0, [0.0, 0.0], s)
    np.testing.assert_allclose(disc_mass_small(g, c, r), x, rtol=1e-14)
    ratio = disc_mass_small(g, c, r) / disc_mass(g, c, r)
    np.testing.assert_allclose(ratio, x / -np.expm1(-x), rtol=1e-9)


def test_input_errors() -> None:
    g = iso(1.0, [0.0, 0.0], 1.0)
    with pytest.raises(ValueError):
        disc_mass(g, np.zeros(2), 0.0)
    with pytest.raises(ValueError):
        disc_mass(g, np.zeros(3), 1.0)
    with pytest.raises(ValueError):
        disc_mass(GaussianMixture([1.0], [[0.0]], [[[1.0]]]), np.zeros(2), 1.0)
    with pytest.raises(ValueError):
        disc_mass_small(g, np.zeros(2), -1.0)


def test_narrow_components_vectorised_over_centres() -> None:
    s, r = 0.02, 1.0
    g = iso(1.0, [0.0, 0.0], s)
    rng = np.random.default_rng(6)
    centres = rng.uniform(-1.2, 1.2, (30, 4, 2))
    got = disc_mass(g, centres, r)
    assert got.shape == (30, 4)
    want = ncx2.cdf(r**2 / s**2, 2, np.sum(centres**2, axis=-1) / s**2)
    np.testing.assert_allclose(got, want, atol=2e-6)
