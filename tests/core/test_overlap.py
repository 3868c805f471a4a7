"""Circle overlap area (2.17) and the surrogate penalty (2.18)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.core.overlap import circle_overlap_area, overlap_penalty


def brute_force_lens(d: float, r: float, n: int = 1200) -> float:
    """Midpoint grid over the bounding box of the first disc."""
    h = 2 * r / n
    xs = -r + h * (np.arange(n) + 0.5)
    x, y = np.meshgrid(xs, xs)
    inside = (x**2 + y**2 < r * r) & ((x - d) ** 2 + y**2 < r * r)
    return float(inside.sum() * h * h)


@pytest.mark.parametrize("d_over_r", [0.0, 0.3, 1.0, 1.5, 1.9, 2.0, 2.5])
def test_against_brute_force_grid(d_over_r: float) -> None:
    r = 1.3
    d = d_over_r * r
    got = circle_overlap_area(np.array([0.0, 0.0]), np.array([d, 0.0]), r)
    # Grid error ~ perimeter * h: about 2e-3 * r^2 with n = 1200.
    assert abs(got - brute_force_lens(d, r)) < 3e-3 * r * r


def test_limits() -> None:
    r = 0.7
    c = np.array([1.0, 2.0])
    np.testing.assert_allclose(circle_overlap_area(c, c, r), np.pi * r * r, rtol=1e-15)
    assert circle_overlap_area(c, c + [2 * r, 0.0], r) == 0.0
    assert circle_overlap_area(c, c + [5 * r, 3.0], r) == 0.0
    # Half-distance d = r: the classical lens 2r^2 (pi/3) - r^2 sqrt(3)/2.
    want = r * r * (2 * np.pi / 3 - np.sqrt(3) / 2)
    np.testing.assert_allclose(circle_overlap_area(c, c + [0.0, r], r), want, rtol=1e-14)


@settings(max_examples=50, deadline=None, database=None, derandomize=True)
@given(d1=st.floats(0, 3), d2=st.floats(0, 3), r=st.floats(0.1, 5))
def test_monotone_decreasing_in_distance(d1: float, d2: float, r: float) -> None:
    lo, hi = sorted((d1 * r, d2 * r))
    a_lo = circle_overlap_area(np.zeros(2), np.array([lo, 0.0]), r)
    a_hi = circle_overlap_area(np.zeros(2), np.array([hi, 0.0]), r)
    assert a_hi <= a_lo + 1e-12
    assert 0.0 <= a_hi <= np.pi * r * r * (1 + 1e-12)


def test_broadcasting_and_monte_carlo() -> None:
    rng = np.random.default_rng(5)
    r = 1.0
    c1 = rng.uniform(-1, 1, (6, 2))
    c2 = rng.uniform(-1, 1, (3, 1, 2))
    a = circle_overlap_area(c1, c2, r)
    assert a.shape == (3, 6)
    # Monte Carlo over the first disc's box for one pair.
    n = 400_000
    p = c1[0] + rng.uniform(-r, r, (n, 2))
    hit = (np.sum((p - c1[0]) ** 2, 1) < r * r) & (np.sum((p - c2[0, 0]) ** 2, 1) < r * r)
    mc = hit.mean() * 4 * r * r
    assert abs(a[0, 0] - mc) < 4 * np.sqrt(mc * 4 * r * r / n) + 1e-3


def test_penalty_values() -> None:
    r, gamma = 0.5, 3.0
    c = np.zeros(2)
    assert overlap_penalty(c, np.array([2 * r, 0.0]), r, gamma) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(overlap_penalty(c, c, r, gamma), np.expm1(gamma * 4 * r * r))
    beyond = overlap_penalty(c, np.array([3 * r, 0.0]), r, gamma)
    assert -1.0 < beyond < 0.0
    np.testing.assert_allclose(beyond, np.exp(gamma * (4 * r * r - 9 * r * r)) - 1)
    d = np.linspace(0, 4 * r, 50)
    pts = np.stack([d, np.zeros_like(d)], axis=1)
    p = overlap_penalty(c, pts, r, gamma)
    assert p.shape == (50,)
    assert np.all(np.diff(p) < 0)  # strictly decreasing in distance
    # Positive exactly where the exact overlap area is positive.
    area = circle_overlap_area(c, pts, r)
    assert np.array_equal(p > 1e-12, area > 0)


def test_bad_radius() -> None:
    with pytest.raises(ValueError):
        circle_overlap_area(np.zeros(2), np.ones(2), 0.0)
