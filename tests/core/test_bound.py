"""The coverage upper bound against closed forms, a brute-force reach and flown paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.core.bound import (
    coverage_bound,
    coverage_bound_curve,
    coverage_bound_mean,
    coverage_bound_reach,
    reach_distance,
    top_mass,
)
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.mixture import GaussianMixture
from uavmission.planners.base import CoverageProblem


def _simulated_reach(t_end: float, v: float, a: float, s0: float, dt: float = 1e-4) -> float:
    """Path length of full acceleration along a line, capped at v (explicit integration)."""
    n = int(round(t_end / dt))
    speed, dist = s0, 0.0
    for _ in range(n):
        nxt = min(speed + a * dt, v)
        dist += 0.5 * (speed + nxt) * dt
        speed = nxt
    return dist


@pytest.mark.parametrize("s0", [0.0, 1.5, 4.0])
def test_reach_distance_matches_integrated_full_acceleration(s0: float) -> None:
    for t in (0.3, 1.0, 2.5):
        np.testing.assert_allclose(reach_distance(np.array([t]), 4.0, 3.0, s0)[0],
                                   _simulated_reach(t, 4.0, 3.0, s0), atol=1e-6)


def test_reach_distance_from_rest_closed_form() -> None:
    v, a = 2.0, 2.0
    t = np.array([0.0, 0.5, 1.0, 3.0])
    want = np.where(t < v / a, 0.5 * a * t**2, v * (t - v / (2 * a)))
    np.testing.assert_allclose(reach_distance(t, v, a), want, rtol=1e-14)


def test_top_mass_of_uniform_cells_is_area_times_density() -> None:
    cells = np.full((10, 10), 0.01)  # density 0.01 / 0.25 per m² on cells of 0.5 m
    areas = np.array([0.0, 1.3, 10.0, 25.0, 40.0])
    np.testing.assert_allclose(top_mass(cells, 0.25, areas),
                               np.minimum(areas, 25.0) * 0.04, rtol=1e-12)


def test_top_level_set_of_an_isotropic_gaussian_has_its_closed_form() -> None:
    # {h ≥ c} of N(0, σ² I) is a disc; the disc of area A holds 1 − exp(−A / (2π σ²)).
    sigma = 1.5
    mix = GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(2) * sigma**2])
    grid = CoverageGrid(mix, (-12.0, -12.0, 12.0, 12.0), 0.05, 1.0)
    areas = np.array([0.5, 3.0, 10.0, 30.0, 80.0])
    want = 1.0 - np.exp(-areas / (2 * math.pi * sigma**2))
    np.testing.assert_allclose(top_mass(grid.mass, 0.05**2, areas), want, atol=2e-4)


def _problem(mix: GaussianMixture, start=(0.0, 0.0, 0.0, 0.0), T: float = 6.0,
             bounds=(-10.0, -10.0, 10.0, 10.0)) -> CoverageProblem:
    return CoverageProblem(mixture=mix, radius=1.0, max_speed=2.0, max_accel=2.0,
                           sample_time=0.1, duration=T, start=np.array(start, float),
                           bounds=bounds, cell_size=0.1)


def test_bound_curve_is_the_gaussian_level_set_of_the_swept_area() -> None:
    sigma = 2.0
    mix = GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(2) * sigma**2])
    prob = _problem(mix, bounds=(-14.0, -14.0, 14.0, 14.0))
    t, hb = coverage_bound(prob)
    area = math.pi + 2.0 * np.where(t < 1.0, t**2, 2.0 * (t - 0.5))
    np.testing.assert_allclose(hb, 1.0 - np.exp(-area / (2 * math.pi * sigma**2)), atol=5e-4)
    # The mean is the trapezoid average of that curve over [0, T].
    np.testing.assert_allclose(coverage_bound_mean(prob), np.trapezoid(hb, t) / 6.0,
                               rtol=1e-12)


def test_flown_paths_never_exceed_the_bound() -> None:
    # Two components; fly straight through both at full acceleration, and a circle.
    mix = GaussianMixture([0.5, 0.5], [[-3.0, 0.0], [3.0, 0.0]],
                          [np.eye(2) * 0.5, np.eye(2) * 0.8])
    prob = _problem(mix, start=(-6.0, 0.0, 0.0, 0.0))
    A, B = double_integrator(0.1)
    t, hb = coverage_bound(prob)
    for steer in ("line", "circle"):
        x = prob.start.copy()
        grid = CoverageGrid(mix, prob.bounds, prob.cell_size, prob.radius)
        H = [grid.add(x[:2])]
        for k in range(prob.steps):
            if steer == "line":
                u = np.array([2.0, 0.0])
            else:
                ang = 0.4 * k
                u = 2.0 * np.array([math.cos(ang), math.sin(ang)])
            v = x[2:] + 0.1 * u
            if np.linalg.norm(v) > 2.0:  # keep within v_max
                u = (v * 2.0 / np.linalg.norm(v) - x[2:]) / 0.1
            x = A @ x + B @ u
            H.append(H[-1] + grid.add(x[:2]))
        assert np.all(np.array(H) <= hb + 1e-9)
        _, hr = coverage_bound_reach(prob)
        assert np.all(np.array(H) <= hr + 1e-9)
        assert np.all(hr <= hb + 1e-12)
        # Starting 3 m from the nearer peak, the reach bound is lower early on.
        assert hr[5] < 0.5 * hb[5]


def test_a_straight_line_on_a_uniform_map_reaches_the_bound() -> None:
    # Uniform density: the swept area πr² + 2r d(t) of a straight full-acceleration flight
    # is exactly the bound's area, so the bound is tight (up to the grid's cells).
    cs = 0.05
    grid = CoverageGrid.from_mass(np.full((400, 400), cs * cs / 400.0), (-10.0, -10.0, 10.0,
                                  10.0), cs, 1.0)
    A, B = double_integrator(0.1)
    x = np.array([-8.0, 0.0, 0.0, 0.0])
    H = [grid.add(x[:2])]
    for _ in range(50):
        u = np.array([2.0, 0.0]) if x[2] < 2.0 - 1e-9 else np.zeros(2)
        x = A @ x + B @ u
        H.append(H[-1] + grid.add(x[:2]))
    t = 0.1 * np.arange(51)
    hb = coverage_bound_curve(grid, t, 2.0, 2.0)
    np.testing.assert_allclose(np.array(H), hb, rtol=0.02, atol=2e-4)


def test_bound_curve_uses_the_start_speed() -> None:
    mix = GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(2) * 4.0])
    grid = CoverageGrid(mix, (-10.0, -10.0, 10.0, 10.0), 0.1, 1.0)
    t = np.linspace(0.0, 3.0, 7)
    rest = coverage_bound_curve(grid, t, 2.0, 2.0, 0.0)
    moving = coverage_bound_curve(grid, t, 2.0, 2.0, 2.0)
    assert np.all(moving[1:] > rest[1:])
    np.testing.assert_allclose(moving[0], rest[0])


def test_reach_bound_equals_the_plain_one_from_the_peak_of_a_single_gaussian() -> None:
    # From the peak the densest region of area A is the disc of that area around the
    # start, which lies within d + r of it (π r² + 2 r d ≤ π (d + r)²).
    mix = GaussianMixture([1.0], [[0.0, 0.0]], [np.eye(2) * 2.0])
    prob = _problem(mix, T=3.0)
    _, hb = coverage_bound(prob)
    _, hr = coverage_bound_reach(prob)
    np.testing.assert_allclose(hr, hb, atol=1e-3)


def _chain_lp(mass, dist, a, r, L, shell):
    """The travel bound's relaxation solved as a linear programme by scipy (independent of
    the greedy): max Σ (m_i/a) x_i, 0 ≤ x_i ≤ a, Σ x_i ≤ π r² + 2 r L, and for every shell
    radius ρ the area of the cells beyond ρ ≤ π r² + 2 r max(0, L − ρ + r); cells beyond
    L + r take nothing."""
    from scipy.optimize import linprog

    full = math.pi * r * r + 2 * r * L
    rows, rhs = [np.ones(len(mass))], [full]
    rho = shell * np.arange(int(np.ceil(dist.max() / shell)) + 1)
    for p in rho:
        rows.append((dist > p).astype(float))
        rhs.append(min(full, math.pi * r * r + 2 * r * max(0.0, L - p + r)))
    ub = np.where(dist > L + r, 0.0, a)
    res = linprog(-mass / a, A_ub=np.array(rows), b_ub=np.array(rhs),
                  bounds=list(zip(np.zeros(len(mass)), ub, strict=True)), method="highs")
    assert res.status == 0
    return -res.fun


def test_travel_bound_greedy_solves_its_linear_programme() -> None:
    # The greedy in decreasing density is optimal under a chain of capacities (a
    # polymatroid): compare with scipy's LP on random small instances.
    from uavmission.core.bound import travel_bound_curve

    rng = np.random.default_rng(3)
    for _ in range(5):
        n = 60
        mass = rng.gamma(0.5, size=n)
        dist = rng.uniform(0.0, 12.0, size=n)
        L = np.array([0.5, 2.0, 5.0, 9.0, 20.0])
        got = travel_bound_curve(mass, dist, 0.8, 0.7, L, shell=0.5, tail=0.0)
        want = [_chain_lp(mass, dist, 0.8, 0.7, x, 0.5) for x in L]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_travel_bound_charges_the_flight_out_to_a_far_peak() -> None:
    # All mass on one cell 10 m away: nothing is covered before L + r reaches it.
    from uavmission.core.bound import travel_bound_curve

    L = np.array([8.0, 8.99, 9.01, 12.0])
    got = travel_bound_curve(np.array([1.0]), np.array([10.0]), 0.01, 1.0, L, tail=0.0)
    np.testing.assert_allclose(got, [0.0, 0.0, 1.0, 1.0])
    # A uniform ring 10–11 m away of area 20 m² (cells 0.5 m²): the ground beyond 10 m
    # takes at most π r² + 2 r (L − 10 + r) once L + r ≥ 10.
    n = 40
    got = travel_bound_curve(np.full(n, 1.0 / n), np.full(n, 10.0), 0.5, 1.0,
                             np.array([9.5, 10.0, 12.0]), shell=0.5, tail=0.0)
    cap = math.pi + 2.0 * np.maximum(0.0, np.array([9.5, 10.0, 12.0]) - 9.5 + 1.0)
    np.testing.assert_allclose(got, np.minimum(cap / 20.0, 1.0), rtol=1e-12)


def test_travel_bound_holds_flown_paths_and_sits_below_the_reach_bound() -> None:
    from uavmission.core.bound import coverage_bound_travel

    mix = GaussianMixture([0.3, 0.7], [[-3.0, 2.0], [4.0, -1.0]],
                          [np.eye(2) * 0.5, np.eye(2) * 1.5])
    prob = _problem(mix, start=(-7.0, -6.0, 0.0, 0.0))
    _, hr = coverage_bound_reach(prob)
    t, ht = coverage_bound_travel(prob)
    assert np.all(ht <= hr + 1e-12)
    assert np.mean(ht) < 0.97 * np.mean(hr)  # the travel out costs something here
    A, B = double_integrator(0.1)
    for aim in ((-3.0, 2.0), (4.0, -1.0)):  # fly at full acceleration toward either peak
        x = prob.start.copy()
        grid = CoverageGrid(mix, prob.bounds, prob.cell_size, prob.radius)
        H = [grid.add(x[:2])]
        for _ in range(prob.steps):
            d = np.array(aim) - x[:2]
            u = 2.0 * d / max(np.linalg.norm(d), 1e-9)
            v = x[2:] + 0.1 * u
            if np.linalg.norm(v) > 2.0:
                u = (v * 2.0 / np.linalg.norm(v) - x[2:]) / 0.1
            x = A @ x + B @ u
            H.append(H[-1] + grid.add(x[:2]))
        assert np.all(np.array(H) <= ht + 1e-9)
