"""The grid coverage metric H_k (2.20) against closed forms and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr
from scipy.stats import ncx2

from uavmission.core.coverage import (
    CoverageGrid,
    cell_masses,
    coverage_metric,
    default_bounds,
)
from uavmission.core.disc import disc_mass
from uavmission.core.mixture import GaussianMixture, covariance_from_sigma, max_density
from uavmission.core.overlap import circle_overlap_area


def iso(w: float, mu, s: float) -> GaussianMixture:
    return GaussianMixture([w], [mu], [np.eye(2) * s * s])


# ----------------------------------------------------------------------- cell masses
def test_axis_aligned_cell_masses_exact() -> None:
    g = GaussianMixture([0.4], [[0.3, -0.2]], [np.diag([0.5, 2.0])])
    xe, ye = np.linspace(-1, 2, 4), np.linspace(-3, 1, 5)
    m = cell_masses(g, xe, ye)
    assert m.shape == (4, 3)
    # Cell (row 1, col 2) = [1, 2] x [-2, -1] by hand.
    px = ndtr((2 - 0.3) / np.sqrt(0.5)) - ndtr((1 - 0.3) / np.sqrt(0.5))
    py = ndtr((-1 + 0.2) / np.sqrt(2.0)) - ndtr((-2 + 0.2) / np.sqrt(2.0))
    np.testing.assert_allclose(m[1, 2], 0.4 * px * py, rtol=1e-13)


@pytest.mark.parametrize("sigma", [(1.0, 0.3), (0.05, 0.02), (2.0, 1.5)])
def test_correlated_cell_masses_vs_dblquad(sigma) -> None:
    cov = covariance_from_sigma(sigma, 35.0)
    g = GaussianMixture([1.0], [[0.13, 0.07]], [cov])
    h = 0.1
    xe = np.arange(-3, 4) * h
    ye = np.arange(-2, 3) * h
    m = cell_masses(g, xe, ye)
    for j, i in [(0, 0), (2, 3), (3, 5), (1, 4)]:
        want, _ = integrate.dblquad(
            lambda y, x: float(g.pdf(np.array([x, y]))),
            xe[i],
            xe[i + 1],
            ye[j],
            ye[j + 1],
            epsabs=1e-13,
            epsrel=1e-10,
        )
        np.testing.assert_allclose(m[j, i], want, rtol=1e-8, atol=1e-11)


def test_grid_holds_whole_map() -> None:
    g = GaussianMixture(
        [0.5, 0.3, 0.2],
        [[0, 0], [4, 1], [1, 5]],
        [covariance_from_sigma((1.0, 0.2), 30), np.eye(2) * 0.5, np.eye(2) * 1e-4],
    )
    grid = CoverageGrid(g, default_bounds(g, 1.0, n_sigma=6.0), 0.1, 1.0)
    np.testing.assert_allclose(grid.total_mass, 1.0, atol=1e-8)
    assert np.all(grid.mass >= 0)


def test_default_bounds_holds_ellipses_and_points() -> None:
    cov = covariance_from_sigma((2.0, 0.5), 30.0)
    g = GaussianMixture([1.0, 1.0], [[0, 0], [10, 3]], [cov, np.eye(2)])
    pts = np.array([[-20.0, 1.0], [4.0, 30.0]])
    xmin, ymin, xmax, ymax = default_bounds(g, 0.5, pts, n_sigma=3.0)
    assert (xmin, ymax) == (-20.5, 30.5)
    # Sample the 3-sigma ellipse of the rotated component: all points inside the box.
    t = np.linspace(0, 2 * np.pi, 721)
    ell = 3.0 * np.stack([np.cos(t), np.sin(t)], 1) @ np.linalg.cholesky(cov).T
    assert np.all(ell[:, 1] >= ymin + 0.5 - 1e-9)
    np.testing.assert_allclose(ymin, -3 * np.sqrt(cov[1, 1]) - 0.5)
    np.testing.assert_allclose(xmax, 10 + 3.0 + 0.5)


# ----------------------------------------------------------------------- H_k accuracy
def _rim_bound(perimeter: float, cell: float, h_max: float) -> float:
    """Mass of the cells a rim can cut: each is within cell/sqrt(2) of it."""
    return perimeter * cell * np.sqrt(2) * h_max


@pytest.mark.parametrize("r_over_s", [0.5, 1.0, 2.0])
def test_centred_footprint_on_isotropic_gaussian(r_over_s: float) -> None:
    s, w = 1.0, 0.8
    r = r_over_s * s
    want = w * (1 - np.exp(-(r**2) / (2 * s**2)))
    g = iso(w, [0.0, 0.0], s)
    h_max = w / (2 * np.pi * s * s)
    for cell in (0.1, 0.05, 0.025):
        got = coverage_metric(g, np.array([[0.0, 0.0]]), r, cell)[-1]
        assert abs(got - want) < _rim_bound(2 * np.pi * r, cell, h_max)


def test_footprint_error_shrinks_with_cell_size() -> None:
    # RMS error over random sub-cell offsets (lattice errors are erratic for one offset).
    s, r = 1.0, 1.0
    g = iso(1.0, [0.0, 0.0], s)
    rng = np.random.default_rng(3)
    offsets = rng.uniform(-0.5, 0.5, (12, 2))
    rms = []
    for cell in (0.1, 0.05, 0.025):
        errs = []
        for off in offsets * cell:
            exact = ncx2.cdf(r**2 / s**2, 2, np.sum(off**2) / s**2)
            errs.append(coverage_metric(g, off[None, :], r, cell)[-1] - exact)
        rms.append(float(np.sqrt(np.mean(np.square(errs)))))
    assert rms[1] < 0.7 * rms[0] and rms[2] < 0.7 * rms[1], rms


def test_uniform_map_gives_union_area_of_two_discs() -> None:
    r = 1.0
    c1, c2 = np.array([0.02, 0.03]), np.array([1.23, 0.41])
    exact = 2 * np.pi * r * r - circle_overlap_area(c1, c2, r)
    bounds = (-2.0, -2.0, 3.0, 3.0)
    for cell in (0.05, 0.02, 0.01):
        n = int(round(5.0 / cell))
        grid = CoverageGrid.from_mass(np.full((n, n), cell * cell), bounds, cell, r)
        h = grid.add_path(np.stack([c1, c2]))
        np.testing.assert_allclose(h[0], np.pi * r * r, atol=_rim_bound(2 * np.pi * r, cell, 1))
        # The union's perimeter is below 4 pi r.
        assert abs(h[1] - exact) < _rim_bound(4 * np.pi * r, cell, 1.0)
        assert abs(h[1] - exact) < 0.01 * exact


def test_uniform_map_union_of_many_discs_vs_monte_carlo() -> None:
    rng = np.random.default_rng(9)
    r, cell = 0.5, 0.01
    centres = rng.uniform(0.8, 3.2, (15, 2))
    n = 400
    grid = CoverageGrid.from_mass(np.full((n, n), cell * cell), (0, 0, 4, 4), cell, r)
    h = grid.add_path(centres)[-1]
    pts = rng.uniform(0, 4, (200_000, 2))
    d2 = np.sum((pts[:, None, :] - centres[None]) ** 2, axis=-1)
    mc = 16.0 * np.mean(np.any(d2 < r * r, axis=1))
    sd = 16.0 * np.sqrt(mc / 16 * (1 - mc / 16) / len(pts))
    # Lattice error of the grid is far below the MC noise at this cell size.
    assert abs(h - mc) < 4 * sd, (h, mc, sd)


def test_revisit_adds_nothing_and_values_are_monotone() -> None:
    g = iso(1.0, [0, 0], 1.0)
    grid = CoverageGrid(g, (-4, -4, 4, 4), 0.05, 0.5)
    first = grid.add(np.array([0.1, 0.2]))
    assert first > 0
    assert grid.add(np.array([0.1, 0.2])) == 0.0
    assert grid.add(np.array([0.1, 0.2]) + 0.001) < 0.01 * first
    rng = np.random.default_rng(0)
    h = grid.add_path(rng.uniform(-3, 3, (200, 2)))
    assert np.all(np.diff(h) >= 0)
    assert h[-1] <= grid.total_mass + 1e-12


def test_incremental_equals_batch_recomputation() -> None:
    rng = np.random.default_rng(7)
    g = GaussianMixture(
        [0.6, 0.4], [[1, 1], [3, 2]], [covariance_from_sigma((1.0, 0.5), 20), np.eye(2) * 0.3]
    )
    pts = np.cumsum(rng.normal(0, 0.3, (120, 2)), axis=0) + [1, 1]
    grid = CoverageGrid(g, (-2, -2, 6, 5), 0.05, 0.4)
    h = grid.add_path(pts)
    cx, cy = np.meshgrid(grid.xs, grid.ys)
    centres = np.stack([cx, cy], -1)
    for k in (0, 10, 57, 119):
        d2 = np.sum((centres[None] - pts[: k + 1, None, None, :]) ** 2, axis=-1)
        mask = np.any(d2 < 0.4**2, axis=0)
        np.testing.assert_allclose(h[k], grid.mass[mask].sum(), rtol=1e-12)
        if k == 119:
            np.testing.assert_array_equal(grid.covered, mask)
    np.testing.assert_allclose(grid.remaining().sum() + h[-1], grid.total_mass, rtol=1e-12)


def test_positions_outside_grid_cover_only_the_inside_part() -> None:
    ones = np.ones((20, 20))
    grid = CoverageGrid.from_mass(ones, (0, 0, 2, 2), 0.1, 0.35)
    assert grid.add(np.array([10.0, 10.0])) == 0.0
    assert grid.last_touched == 0
    # A disc centred on the left edge: about half its cells are in the grid.
    gained = grid.add(np.array([0.0, 1.0]))
    full = CoverageGrid.from_mass(np.ones((40, 40)), (-2, -1, 2, 3), 0.1, 0.35)
    whole = full.add(np.array([0.0, 1.0]))
    assert 0.3 * whole < gained < 0.7 * whole
    # Corner: only a quarter-ish.
    assert 0 < grid.add(np.array([2.0, 2.0])) < 0.4 * whole


def test_add_cost_independent_of_grid_size() -> None:
    small = CoverageGrid.from_mass(np.ones((50, 50)), (0, 0, 5, 5), 0.1, 0.5)
    large = CoverageGrid.from_mass(np.ones((1000, 1500)), (0, 0, 150, 100), 0.1, 0.5)
    small.add(np.array([2.5, 2.5]))
    large.add(np.array([75.0, 50.0]))
    assert small.last_touched == large.last_touched
    # The window holds about the bounding square of one disc, not the grid.
    assert small.last_touched <= (2 * (0.5 / 0.1 + 2) + 1) ** 2
    assert small.covered_mass == large.covered_mass


def test_copy_and_reset() -> None:
    grid = CoverageGrid(iso(1.0, [0, 0], 1.0), (-3, -3, 3, 3), 0.1, 0.5)
    grid.add(np.array([0.0, 0.0]))
    twin = grid.copy()
    twin.add(np.array([1.0, 0.0]))
    assert twin.covered_mass > grid.covered_mass
    assert grid.covered.sum() < twin.covered.sum()
    grid.reset()
    assert grid.covered_mass == 0.0 and not grid.covered.any()
    assert twin.covered_mass > 0


def test_input_validation() -> None:
    g = iso(1.0, [0, 0], 1.0)
    with pytest.raises(ValueError):
        CoverageGrid(g, (0, 0, -1, 1), 0.1, 1.0)
    with pytest.raises(ValueError):
        CoverageGrid(g, (0, 0, 1, 1), 0.0, 1.0)
    with pytest.raises(ValueError):
        CoverageGrid(g, (0, 0, 1, 1), 0.1, -1.0)
    with pytest.raises(ValueError, match="too large"):
        CoverageGrid(g, (0, 0, 1e5, 1e5), 0.01, 1.0)
    with pytest.raises(ValueError):
        CoverageGrid.from_mass(np.ones((3, 3)), (0, 0, 1, 1), 0.1, 1.0)
    with pytest.raises(ValueError):
        CoverageGrid(GaussianMixture([1.0], [[0, 0, 0]], [np.eye(3)]), (0, 0, 1, 1), 0.1, 1.0)
    grid = CoverageGrid(g, (0, 0, 1, 1), 0.1, 1.0)
    with pytest.raises(ValueError):
        grid.add(np.array([np.nan, 0.0]))


def test_needle_cell_masses_vs_dblquad() -> None:
    # A thin component at 45 degrees: y | x varies on a scale far below the cell size.
    cov = covariance_from_sigma((1.0, 0.01), 45.0)
    g = GaussianMixture([1.0], [[0.02, -0.01]], [cov])
    h = 0.1
    xe = np.arange(-3, 4) * h
    ye = np.arange(-3, 4) * h
    m = cell_masses(g, xe, ye)
    for j, i in [(3, 3), (2, 3), (3, 2), (4, 4), (4, 3)]:
        want, _ = integrate.dblquad(
            lambda y, x: float(g.pdf(np.array([x, y]))),
            xe[i],
            xe[i + 1],
            ye[j],
            ye[j + 1],
            epsabs=1e-12,
            epsrel=1e-10,
        )
        np.testing.assert_allclose(m[j, i], want, rtol=1e-8, atol=1e-11)


def test_cell_masses_chunked_and_non_uniform(monkeypatch: pytest.MonkeyPatch) -> None:
    import uavmission.core.coverage as coverage

    g = GaussianMixture([1.0], [[0.1, 0.2]], [covariance_from_sigma((0.7, 0.3), 60.0)])
    xe = np.array([-2.0, -1.0, -0.2, 0.0, 0.5, 2.0])
    ye = np.array([-2.0, -0.5, 0.3, 2.5])
    whole = cell_masses(g, xe, ye)
    monkeypatch.setattr(coverage, "_CHUNK_ELEMENTS", 10)
    np.testing.assert_allclose(cell_masses(g, xe, ye), whole, rtol=1e-14)
    # Merging cells adds their masses (non-uniform widths are integrated per cell).
    merged = cell_masses(g, xe[[0, 2, 5]], ye[[0, 3]])
    np.testing.assert_allclose(merged[0], [whole[:, :2].sum(), whole[:, 2:].sum()], rtol=1e-9)
    with pytest.raises(ValueError):
        cell_masses(g, xe[::-1], ye)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_footprint_matches_disc_mass(seed: int) -> None:
    # Two independent integrators of the same quantity: the grid (exact cell masses,
    # cell-centre membership) and the disc quadrature, on random anisotropic mixtures.
    rng = np.random.default_rng(seed)
    covs = [
        covariance_from_sigma(tuple(rng.uniform(0.05, 1.5, 2)), rng.uniform(0, 180))
        for _ in range(3)
    ]
    g = GaussianMixture(rng.uniform(0.2, 1, 3), rng.uniform(-1, 1, (3, 2)), covs)
    r, cell = 0.8, 0.01
    c = rng.uniform(-1, 1, 2)
    got = coverage_metric(g, c[None, :], r, cell, bounds=(-2.5, -2.5, 2.5, 2.5))[-1]
    h_max, _ = max_density(g)
    assert abs(got - float(disc_mass(g, c, r))) < _rim_bound(2 * np.pi * r, cell, h_max)
