"""The Gaussian-mixture Bayes filter (3.17)–(3.34) against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2, multivariate_normal

from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.gm_filter import (
    GMFilter,
    NotSeenModel,
    ProcessNoise,
    confidence_rectangle,
    constant_velocity_matrices,
    detection_update,
    inscribed_circle_cov,
    kalman_mixture_update,
    not_seen_grid,
    not_seen_update,
    position_matrix,
    predict_linear,
    predict_linearised,
)
from uavmission.estimators.reduction import merge

C = position_matrix(4)


def sample(mix: GaussianMixture, n: int, rng: np.random.Generator) -> np.ndarray:
    idx = rng.choice(mix.n_components, size=n, p=mix.weights / mix.weights.sum())
    L = np.linalg.cholesky(mix.covs)
    z = rng.standard_normal((n, mix.dim))
    return mix.means[idx] + np.einsum("nij,nj->ni", L[idx], z)


def kalman(mu: np.ndarray, P: np.ndarray, y: np.ndarray, H: np.ndarray, R: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return mu + K @ (y - H @ mu), (np.eye(len(mu)) - K @ H) @ P


def belief_1() -> GaussianMixture:
    return GaussianMixture(np.ones(1), np.array([[4.0, 6.0, 0.5, 0.5]]),
                           np.diag([3.0, 3.0, 1.0, 1.0])[None])


def belief_2() -> GaussianMixture:
    means = np.array([[2.5, 5, 0.5, 0], [2.5, 10, 0.5, 0], [6, 7.5, 0.5, 0]], float)
    return GaussianMixture(np.ones(3) / 3, means,
                           np.repeat(np.diag([0.25, 0.25, 0.1, 0.1])[None], 3, 0))


# ----------------------------------------------------------------------------- detection
def test_single_component_detection_is_a_kalman_filter() -> None:
    b = belief_1()
    y = np.array([5.0, 7.0])
    R = 0.01 * np.eye(2)
    post = detection_update(b, y, R)
    mu, P = kalman(b.means[0], b.covs[0], y, C, R)
    assert post.n_components == 1
    np.testing.assert_allclose(post.means[0], mu, atol=1e-12)
    np.testing.assert_allclose(post.covs[0], P, atol=1e-12)
    assert post.weights[0] == pytest.approx(1.0)


def test_mixture_detection_is_bayes_rule() -> None:
    # posterior(x) ∝ prior(x) N(y; Cx, R): the ratio must be constant over x.
    rng = np.random.default_rng(2)
    b = belief_2()
    y = np.array([2.7, 9.6])
    R = np.array([[0.2, 0.05], [0.05, 0.1]])
    post = detection_update(b, y, R)
    xs = post.means + rng.normal(scale=0.2, size=(3, 4))
    lik = multivariate_normal(mean=y, cov=R).pdf(xs @ C.T)
    ratio = post.pdf(xs) / (b.pdf(xs) * lik)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    # The evidence (3.9) is the normaliser of Bayes' rule.
    _, log_ev = kalman_mixture_update(b.weights, b.means, b.covs, C, R, y[None])
    ev = sum(w * multivariate_normal(m @ C.T, C @ P @ C.T + R).pdf(y)
             for w, m, P in zip(b.weights, b.means, b.covs, strict=True))
    assert np.exp(log_ev) == pytest.approx(ev, rel=1e-10)
    assert 1 / ratio[0] == pytest.approx(ev, rel=1e-9)


def test_detection_far_from_every_component_does_not_underflow() -> None:
    b = belief_2()
    post = detection_update(b, np.array([500.0, -800.0]), 0.01 * np.eye(2))
    assert np.all(np.isfinite(post.weights)) and post.weights.sum() == pytest.approx(1.0)
    # Whichever component is least far in Mahalanobis terms takes (almost) all the weight.
    S = b.covs[:, :2, :2] + 0.01 * np.eye(2)
    e = np.array([500.0, -800.0]) - b.means[:, :2]
    maha = np.einsum("mi,mij,mj->m", e, np.linalg.inv(S), e)
    assert int(np.argmax(post.weights)) == int(np.argmin(maha))


# ----------------------------------------------------------------------------- not seen
def test_inscribed_circle_rule() -> None:
    for q in (0.004, 0.4):
        var = inscribed_circle_cov(1.0, q)
        # ‖z‖²/σ² ~ χ²₂ for z ~ N(0, σ² I₂): the circle of radius 1/2 holds q.
        assert chi2.cdf(0.25 / var, df=2) == pytest.approx(q, rel=1e-12)


def test_confidence_rectangle_bounds_every_ellipse() -> None:
    b = belief_2().marginal([0, 1])
    lo, hi = confidence_rectangle(b.means, b.covs, 0.95)
    k = np.sqrt(chi2.ppf(0.95, 2))
    t = np.linspace(0, 2 * np.pi, 721)
    circle = np.stack([np.cos(t), np.sin(t)], 1)
    extremes = []
    for m, P in zip(b.means, b.covs, strict=True):
        pts = m + k * circle @ np.linalg.cholesky(P).T
        extremes.append((pts.min(0), pts.max(0)))
        assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
    # ... and it is tight: it touches the union of the ellipses.
    np.testing.assert_allclose(lo, np.min([e[0] for e in extremes], 0), atol=1e-3)
    np.testing.assert_allclose(hi, np.max([e[1] for e in extremes], 0), atol=1e-3)


def test_grid_leaves_out_cells_inside_the_footprint_and_bypass() -> None:
    b = belief_1().marginal([0, 1])
    model = NotSeenModel(radius=1.0, cell_size=1.0)
    centres, left_out = not_seen_grid(b.means, b.covs, np.array([4.0, 6.0]), model)
    assert left_out == 4  # s = r: the 4 cells around the sensor (centres at 0.71 r)
    # The default s = r/2: the 12 cells whose centre (0.25 (2i + 1), 0.25 (2j + 1)) is
    # within r, 3 m² of flat level against the disc's π m².
    _, left_half = not_seen_grid(b.means, b.covs, np.array([4.0, 6.0]),
                                 NotSeenModel(radius=1.0))
    assert left_half == 12
    assert np.all(np.linalg.norm(centres - [4.0, 6.0], axis=1) >= 1.0)
    post, info = not_seen_update(belief_1(), np.array([40.0, 60.0]), model)
    assert info.bypassed and post is belief_1() or post.n_components == 1
    np.testing.assert_array_equal(post.means, belief_1().means)


def disc_mass(mix: GaussianMixture, centre: np.ndarray, r: float) -> float:
    """∫ over the disc of the position density, by midpoint quadrature in polar coordinates."""
    n = 200
    rho = (np.arange(n) + 0.5) * r / n
    th = (np.arange(n) + 0.5) * 2 * np.pi / n
    R, T = np.meshgrid(rho, th, indexing="ij")
    pts = centre + np.stack([R * np.cos(T), R * np.sin(T)], -1)
    dens = mix.marginal([0, 1]).pdf(pts)
    return float(np.sum(dens * R) * (r / n) * (2 * np.pi / n))


@pytest.mark.parametrize("q", [0.004, 0.4])
def test_not_seen_moves_mass_out_of_the_footprint(q: float) -> None:
    sensor = np.array([4.5, 6.2])
    b = belief_1()
    post, info = not_seen_update(b, sensor, NotSeenModel(radius=1.0, inscribed_mass=q))
    assert not info.bypassed
    before = disc_mass(b, sensor, 1.0)
    after = disc_mass(post, sensor, 1.0)
    assert before == pytest.approx(0.147, abs=0.002)  # cross-check of the quadrature
    assert after < before
    # Sharper cell Gaussians (q = 0.4) carve a deeper hole than the thesis' 0.4 %.
    if q == 0.4:
        assert after < 0.5 * before


def test_not_seen_groups_preserve_the_full_grid_posteriors_moments() -> None:
    # Every grouping step is a moment-preserving merge of one parent's children, so the
    # result must have the mean and covariance of the plain M·N-component update (3.17).
    b = GaussianMixture(np.array([0.6, 0.4]), np.array([[4.0, 6.0, 0.5, 0.5],
                                                         [5.0, 5.0, 0.0, 0.2]]),
                        np.array([np.diag([3.0, 3.0, 1.0, 1.0]), np.diag([2.0, 1.0, 0.5, 0.5])]))
    sensor = np.array([4.5, 6.2])
    model = NotSeenModel(radius=1.0, cell_size=0.5, inscribed_mass=0.4)
    post, info = not_seen_update(b, sensor, model, prune_weight=0.0)
    # The update's lattice is unbounded: a grid 30 cells (15 m, > 8σ) beyond the 95 % box
    # holds all of it to round-off.
    big = NotSeenModel(radius=1.0, cell_size=0.5, inscribed_mass=0.4, margin_cells=30)
    centres, _ = not_seen_grid(b.means[:, :2], b.covs[:, :2, :2], sensor, big)
    full, _ = kalman_mixture_update(b.weights, b.means, b.covs, C,
                                    model.cell_var * np.eye(2), centres)
    _, m, P = merge(*full)
    assert info.expanded_parents == 2  # both wide parents sit over the footprint
    np.testing.assert_allclose(post.mean(), m, atol=1e-9)
    np.testing.assert_allclose(post.covariance(), P, atol=1e-9)
    assert info.children == post.n_components < len(full.weights)


def test_far_parents_keep_their_shape_and_the_flat_likelihood_weight() -> None:
    b = belief_2()
    sensor = np.array([2.5, 10.5])  # over component 2; components 1 and 3 are far
    model = NotSeenModel(radius=1.0, cell_size=0.5, inscribed_mass=0.4)
    post, _ = not_seen_update(b, sensor, model, prune_weight=0.0)
    for i in (0, 2):
        j = int(np.argmin(np.linalg.norm(post.means - b.means[i], axis=1)))
        np.testing.assert_array_equal(post.means[j], b.means[i])
        np.testing.assert_array_equal(post.covs[j], b.covs[i])
    # Their weights against the exact evidence Σ_n N(c_n; Cμ, S) over all cells of a grid
    # wide enough to stand for the unbounded lattice.
    big = NotSeenModel(radius=1.0, cell_size=0.5, inscribed_mass=0.4, margin_cells=30)
    centres, _ = not_seen_grid(b.means[:, :2], b.covs[:, :2, :2], sensor, big)
    S = b.covs[:, :2, :2] + model.cell_var * np.eye(2)
    ev = np.array([multivariate_normal(b.means[i, :2], S[i]).pdf(centres).sum()
                   for i in range(3)])
    exact = b.weights * ev / np.sum(b.weights * ev)
    w_far = [post.weights[np.argmin(np.linalg.norm(post.means - b.means[i], axis=1))]
             for i in (0, 2)]
    np.testing.assert_allclose(w_far, exact[[0, 2]], rtol=0.02)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 6),
       sx=st.floats(-3, 3), sy=st.floats(-3, 3), q=st.sampled_from([0.004, 0.1, 0.4]),
       cell=st.sampled_from([0.5, 1.0]))
def test_not_seen_properties(seed: int, m: int, sx: float, sy: float, q: float,
                             cell: float) -> None:
    rng = np.random.default_rng(seed)
    w = rng.random(m) + 0.1
    mu = np.column_stack([rng.normal(size=(m, 2)) * 2, rng.normal(size=(m, 2))])
    L = rng.normal(size=(m, 4, 4)) * 0.5
    P = L @ np.swapaxes(L, 1, 2) + 0.05 * np.eye(4)
    b = GaussianMixture(w / w.sum(), mu, P)
    post, _ = not_seen_update(b, np.array([sx, sy]),
                              NotSeenModel(radius=1.0, cell_size=cell, inscribed_mass=q))
    assert np.all(post.weights > 0) and post.weights.sum() == pytest.approx(1.0)
    assert np.all(np.isfinite(post.means)) and np.all(np.isfinite(post.covs))
    np.testing.assert_allclose(post.covs, np.swapaxes(post.covs, 1, 2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(post.covs) > 0)


# ----------------------------------------------------------------------------- prediction
def test_prediction_with_noise_mixture_matches_formula_and_monte_carlo() -> None:
    rng = np.random.default_rng(6)
    A, _ = constant_velocity_matrices(0.1)
    b = belief_2()
    noise = ProcessNoise(np.array([0.2, 0.5, 0.3]),
                         np.array([[0, 0, 0.1, 0], [0, 0, 0, 0], [0, 0, -0.1, 0]]),
                         np.repeat(0.01 * np.eye(4)[None], 3, 0))
    pred = predict_linear(b, A, noise)
    assert pred.n_components == 9
    # Component l = K(s − 1) + m (3.21).
    np.testing.assert_allclose(pred.means[4], A @ b.means[1] + noise.means[1])
    np.testing.assert_allclose(pred.covs[4], A @ b.covs[1] @ A.T + noise.covs[1])
    assert pred.weights[4] == pytest.approx(b.weights[1] * 0.5)
    # Monte Carlo of x⁺ = A x + w.
    n = 200_000
    x = sample(b, n, rng)
    k = rng.choice(3, size=n, p=noise.weights)
    wk = noise.means[k] + rng.standard_normal((n, 4)) * 0.1
    xp = x @ A.T + wk
    np.testing.assert_allclose(pred.mean(), xp.mean(0), atol=0.02)
    np.testing.assert_allclose(pred.covariance(), np.cov(xp.T), atol=0.05)


def test_linearised_prediction_equals_linear_for_a_linear_model_and_uses_jacobian() -> None:
    A, _ = constant_velocity_matrices(0.1)
    b = belief_2()
    noise = ProcessNoise.gaussian(np.zeros(4), 0.01 * np.eye(4))
    lin = predict_linear(b, A, noise)
    nl = predict_linearised(b, lambda x: A @ x, lambda x: A, noise)
    np.testing.assert_allclose(nl.means, lin.means)
    np.testing.assert_allclose(nl.covs, lin.covs)

    def f(x: np.ndarray) -> np.ndarray:  # a gentle turn: velocity rotated by its speed
        th = 0.1 * np.hypot(x[2], x[3])
        c, s = np.cos(th), np.sin(th)
        return np.array([x[0] + 0.1 * x[2], x[1] + 0.1 * x[3], c * x[2] - s * x[3],
                         s * x[2] + c * x[3]])

    def jac(x: np.ndarray, h: float = 1e-6) -> np.ndarray:
        return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(4)])

    out = predict_linearised(b, f, jac, noise)
    for s in range(3):
        F = jac(b.means[s])
        np.testing.assert_allclose(out.means[s], f(b.means[s]))  # (3.29)
        np.testing.assert_allclose(out.covs[s], F @ b.covs[s] @ F.T + noise.covs[0], atol=1e-9)


def test_filter_cycle_keeps_a_valid_bounded_belief() -> None:
    A, _ = constant_velocity_matrices(0.1)
    f = GMFilter(A, ProcessNoise.gaussian(np.zeros(4), 0.01 * np.eye(4)), 0.01 * np.eye(2),
                 NotSeenModel(radius=1.0, inscribed_mass=0.4))
    b = belief_1()
    for k in range(8):
        b = f.predict(f.reduce(f.update(b, np.array([3.0 + 0.3 * k, 5.5]), None)))
        assert b.n_components <= f.reduction.max_components
        assert b.weights.sum() == pytest.approx(1.0)
    b = f.reduce(f.update(b, np.array([5.0, 6.0]), np.array([5.2, 6.1])))
    assert np.linalg.norm(b.mean()[:2] - [5.2, 6.1]) < 0.2


# ----------------------------------------------------------------------------- fast paths
def test_maha_2d_matches_a_direct_solve() -> None:
    from uavmission.estimators.gm_filter import _maha_2d, parent_gains

    rng = np.random.default_rng(3)
    M, N = 7, 50
    mu = rng.normal(0, 20, (M, 4))
    A = rng.normal(size=(M, 4, 4))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(4)
    g = parent_gains(mu, P, C, 0.3 * np.eye(2))
    z = rng.normal(30, 15, (N, 2))
    S = C @ P @ C.T + 0.3 * np.eye(2)
    e = z[None] - (mu @ C.T)[:, None]
    direct = np.einsum("mni,mij,mnj->mn", e, np.linalg.inv(S), e)
    np.testing.assert_allclose(_maha_2d(z, g), direct, rtol=1e-9, atol=1e-9)


@given(st.integers(0, 10_000), st.floats(1e-4, 0.05))
@settings(max_examples=25, deadline=None)
def test_reduce_groups_equals_runnalls_within_each_row(seed: int, thr: float) -> None:
    from uavmission.estimators.gm_filter import reduce_groups
    from uavmission.estimators.reduction import runnalls_reduce

    rng = np.random.default_rng(seed)
    R, G = 3, 6
    w = rng.uniform(0.01, 1.0, (R, G)) * (rng.uniform(size=(R, G)) > 0.2)
    w = w / w.sum()  # normalised over the whole mixture, like the not-seen children
    mu = rng.normal(0, 0.6, (R, G, 2))
    A = rng.normal(0, 0.5, (R, G, 2, 2))
    P = A @ np.swapaxes(A, -1, -2) + 0.2 * np.eye(2)
    wr, mr, Pr = reduce_groups(w, mu, P, thr)
    assert np.isclose(wr.sum(), w.sum())
    for r in range(R):
        live = w[r] > 0
        if not live.any():
            continue
        total = w.sum()
        # The global reduction normalises to 1; a row's weights scaled back to the mixture's.
        ref = runnalls_reduce(w[r, live] / total, mu[r, live], P[r, live],
                              max_components=G, threshold=thr / w[r, live].sum() * total)
        got = wr[r] > 0
        assert got.sum() == len(ref.weights)
        key = np.lexsort(ref.means.T)
        keyg = np.lexsort(mr[r, got].T)
        np.testing.assert_allclose(wr[r, got][keyg] / w[r].sum(), ref.weights[key]
                                   / ref.weights.sum(), rtol=1e-9)
        np.testing.assert_allclose(mr[r, got][keyg], ref.means[key], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(Pr[r, got][keyg], ref.covs[key], rtol=1e-9, atol=1e-12)


@given(st.integers(0, 10_000), st.integers(1, 20))
@settings(max_examples=25, deadline=None)
def test_reduce_groups_makes_the_limits_merges_and_keeps_the_moments(seed: int,
                                                                     excess: int) -> None:
    from uavmission.estimators.gm_filter import reduce_groups

    rng = np.random.default_rng(seed)
    R, G = 6, 4
    w = rng.uniform(0.1, 1.0, (R, G))
    w = w / w.sum()
    mu = rng.normal(0, 2.0, (R, G, 2))
    A = rng.normal(0, 0.5, (R, G, 2, 2))
    P = A @ np.swapaxes(A, -1, -2) + 0.2 * np.eye(2)
    wr, mr, Pr = reduce_groups(w, mu, P, threshold=0.0, excess=excess)
    # λ = 0 merges nothing by itself: exactly the excess (R·(G−1) merges are possible)
    assert np.count_nonzero(wr) == R * G - min(excess, R * (G - 1))
    # every merge is moment-preserving (3.22): the mixture's mean and covariance stay
    live = wr > 0
    m0, c0 = merge(w.ravel(), mu.reshape(-1, 2), P.reshape(-1, 2, 2))[1:]
    m1, c1 = merge(wr[live], mr[live], Pr[live])[1:]
    np.testing.assert_allclose(m1, m0, atol=1e-12)
    np.testing.assert_allclose(c1, c0, atol=1e-10)


def test_not_seen_update_does_the_limits_merges_among_siblings() -> None:
    b = belief_1()
    model = NotSeenModel(radius=1.0)
    sensor = np.array([4.0, 6.0])  # on the prior's mean: the parent is split into groups
    free, _ = not_seen_update(b, sensor, model, collapse_threshold=0.0, prune_weight=0.0)
    capped, _ = not_seen_update(b, sensor, model, collapse_threshold=0.0, prune_weight=0.0,
                                max_components=3)
    from uavmission.estimators.gm_filter import LIMIT_HEADROOM

    assert free.n_components > 4 and capped.n_components == int(np.ceil(LIMIT_HEADROOM * 3))
    np.testing.assert_allclose(capped.mean(), free.mean(), atol=1e-12)
    np.testing.assert_allclose(capped.covariance(), free.covariance(), atol=1e-10)


# ----------------------------------------------------------------------------- issue 19
def test_not_seen_model_default_is_the_missions() -> None:
    from uavmission.config.target import NotSeen

    assert NotSeenModel(radius=1.0).inscribed_mass == NotSeen().inscribed_mass


@pytest.mark.parametrize("cell", [1.0, 0.5, 0.3])
def test_lattice_sums_equal_the_brute_force_lattice_sum(cell: float) -> None:
    from uavmission.estimators.gm_filter import lattice_sums

    rng = np.random.default_rng(4)
    m = rng.normal(0.0, 2.0, (3, 2))
    A = rng.normal(0.0, 0.4, (3, 2, 2))
    S = A @ np.swapaxes(A, 1, 2) + inscribed_circle_cov(cell, 0.4) * np.eye(2)
    got = lattice_sums(m, S, cell)
    k = np.arange(-int(40 / cell), int(40 / cell)) + 0.5
    cx, cy = np.meshgrid(cell * k, cell * k, indexing="ij")
    c = np.column_stack([cx.ravel(), cy.ravel()])
    for i in range(3):
        p = multivariate_normal(m[i], S[i]).pdf(c)
        ref = [p.sum(), p @ c[:, 0], p @ c[:, 1], p @ c[:, 0] ** 2, p @ (c[:, 0] * c[:, 1]),
               p @ c[:, 1] ** 2]
        np.testing.assert_allclose(got[i], ref, rtol=1e-10, atol=1e-12)


def polar_moments(mix: GaussianMixture, r: float, n: int = 400) -> tuple[float, float]:
    """∫ over the disc B_r(0) of the position density and of x² times it (polar midpoints)."""
    rho = (np.arange(n) + 0.5) * r / n
    th = (np.arange(n) + 0.5) * 2 * np.pi / n
    R, T = np.meshgrid(rho, th, indexing="ij")
    x = R * np.cos(T)
    dens = mix.marginal([0, 1]).pdf(np.stack([x, R * np.sin(T)], -1)) * R * (r / n) \
        * (2 * np.pi / n)
    return float(dens.sum()), float(np.sum(dens * x * x))


def test_wide_belief_keeps_its_tails_after_a_not_seen_update() -> None:
    # Exact posterior of N(0, diag(100, 100, .1, .1)) not seen from the origin (3.32): the
    # prior without the disc, var = (σ² − ∫_disc x² p) / (1 − ∫_disc p), mean 0.
    b = GaussianMixture(np.ones(1), np.zeros((1, 4)), np.diag([100.0, 100, 0.1, 0.1])[None])
    p_in, x2_in = polar_moments(b, 1.0)
    exact = (100.0 - x2_in) / (1.0 - p_in) / 100.0
    # Cross-check of the quadrature by the closed forms, a = r²/2σ²: P = 1 − e^{−a},
    # ∫_disc x² p = σ² (1 − e^{−a} (1 + a)).
    a = 1.0 / 200.0
    assert p_in == pytest.approx(-np.expm1(-a), rel=1e-5)
    assert x2_in == pytest.approx(100.0 * (1.0 - np.exp(-a) * (1.0 + a)), rel=1e-4)
    for cell in (1.0, 0.5):
        post, _ = not_seen_update(b, np.zeros(2), NotSeenModel(radius=1.0, cell_size=cell))
        var = np.diag(post.covariance())[:2] / 100.0
        np.testing.assert_allclose(var, exact, atol=2e-3)  # the grid's truncation: 0.949
        np.testing.assert_allclose(post.mean()[:2], 0.0, atol=1e-9)


def test_probability_inside_the_searched_footprint_after_the_update() -> None:
    # Fine cells (s = r/10): the grouped posterior against the exact (3.33) posterior (all
    # M·N children, no merge) and the ideal (3.32) one (0: the disc was just searched).
    b = belief_1()
    sensor = np.array([4.5, 6.2])
    model = NotSeenModel(radius=1.0, cell_size=0.1)
    post, info = not_seen_update(b, sensor, model, prune_weight=0.0)
    assert not info.bypassed
    grouped = disc_mass(post, sensor, 1.0)
    # (3.33) exact: ∫_disc prior·ℓ / Σ_n N(c_n; Cμ, S) with ℓ from the cells near the disc.
    big = NotSeenModel(radius=1.0, cell_size=0.1, margin_cells=80)
    centres, _ = not_seen_grid(b.means[:, :2], b.covs[:, :2, :2], sensor, big)
    pos = b.marginal([0, 1])
    Z = multivariate_normal(pos.means[0], pos.covs[0] + model.cell_var * np.eye(2)).pdf(
        centres).sum()
    n = 200
    rho = (np.arange(n) + 0.5) / n
    th = (np.arange(n) + 0.5) * 2 * np.pi / n
    R, T = np.meshgrid(rho, th, indexing="ij")
    pts = (sensor + np.stack([R * np.cos(T), R * np.sin(T)], -1)).reshape(-1, 2)
    near = centres[np.linalg.norm(centres - sensor, axis=1) < 1.0 + 8 * np.sqrt(model.cell_var)]
    d2 = np.sum((pts[:, None, :] - near[None]) ** 2, axis=-1)
    lik = np.exp(-0.5 * d2 / model.cell_var).sum(1) / (2 * np.pi * model.cell_var)
    exact = float(np.sum(pos.pdf(pts) * lik * R.ravel()) * (1 / n) * (2 * np.pi / n) / Z)
    assert exact == pytest.approx(0.0057, abs=5e-4)
    # The prior had 0.147 there; the 4-quadrant × (r, r + s) band merge left 0.049.
    assert grouped < exact + 0.02


@pytest.mark.parametrize(("cell", "tol"), [(0.5, 0.05), (1.0, 0.1)])
def test_thirty_search_steps_against_a_particle_filter(cell: float, tol: float) -> None:
    # The thesis' cell s = r leaves out 4 cells, 4 m² of flat level against the disc's π m²:
    # each look takes too much from the searched disc and the belief ends ≈ 9 % too wide
    # (1.087 measured); with s = r/2 the 12 left-out cells cover 3 m² (1.022 measured).
    from .particle_reference import ParticleFilter, compare

    A, _ = constant_velocity_matrices(0.1)
    noise = ProcessNoise.gaussian(np.zeros(4), 0.01 * np.eye(4))
    filt = GMFilter(A, noise, 0.01 * np.eye(2), NotSeenModel(radius=1.0, cell_size=cell))
    prior = belief_1()
    pf = ParticleFilter(prior, 100_000, A, noise.weights, noise.means, noise.covs,
                        np.random.default_rng(11))
    # A fixed spiral over the prior's mean (2 m lanes at 4 m/s), never seeing the target.
    b = prior
    theta = 0.0
    for k in range(30):
        rad = 2.0 / (2 * np.pi) * theta
        uav = prior.means[0, :2] + 0.05 * k * prior.means[0, 2:] + rad * np.array(
            [np.cos(theta), np.sin(theta)])
        theta += 0.4 / max(rad, 1.0)
        b = filt.predict(filt.reduce(filt.update(b, uav, None)))
        pf.not_seen(uav, 1.0)
        pf.predict()
    err, tr, dr = compare(b, pf)
    assert err < 0.25
    assert abs(tr - 1.0) < tol and abs(dr - 1.0) < tol


def _exact_not_seen_moments(mu: np.ndarray, P: np.ndarray, sensor: np.ndarray, r: float
                            ) -> tuple[float, np.ndarray, np.ndarray]:
    """P(seen), mean and covariance of N(μ, P) × (1 − 1[‖Cx − sensor‖ < r]) (3.32), by
    scipy's adaptive quadrature of the position marginal over the disc; the velocities
    follow from E[x | Cx] being linear in Cx."""
    from scipy import integrate

    m, Pp = mu[:2], P[:2, :2]
    pos = multivariate_normal(m, Pp)

    def moment(k: int) -> float:
        def f(rho: float, th: float) -> float:
            x = sensor + rho * np.array([np.cos(th), np.sin(th)])
            return pos.pdf(x) * (1.0, x[0], x[1], x[0] * x[0], x[0] * x[1], x[1] * x[1])[k] * rho
        return integrate.dblquad(f, 0.0, 2.0 * np.pi, 0.0, r, epsabs=1e-11, epsrel=1e-10)[0]

    a, bx, by, sxx, sxy, syy = (moment(k) for k in range(6))
    b1 = np.array([bx, by])
    G = P[:, :2] @ np.linalg.inv(Pp)
    d1 = b1 - a * m  # ∫_disc (p − m)
    dd = np.array([[sxx, sxy], [sxy, syy]]) - np.outer(b1, m) - np.outer(m, b1) \
        + a * np.outer(m, m)  # ∫_disc (p − m)(p − m)ᵀ
    e1 = a * mu + G @ d1
    e2 = (a * np.outer(mu, mu) + np.outer(G @ d1, mu) + np.outer(mu, G @ d1) + G @ dd @ G.T
          + a * (P - G @ P[:2, :]))
    mean = (mu - e1) / (1.0 - a)
    cov = (P + np.outer(mu, mu) - e2) / (1.0 - a) - np.outer(mean, mean)
    return a, mean, cov


@pytest.mark.parametrize("sensor", [(4.5, 6.2), (5.5, 6.0), (4.0, 4.0)])
def test_one_not_seen_update_against_the_exact_posterior(sensor: tuple[float, float]) -> None:
    # One look at a correlated 4-D prior: the mixture's mean and covariance against the
    # exact posterior (3.32) by numerical integration. The update holds the moments of the
    # grid posterior (3.33), so its error is the grid's: at the default s = r/2 within 10 %
    # of the exact shift (6–8 % measured), and it shrinks with the cell (2–3 % at r/4).
    mu = np.array([4.0, 6.0, 0.5, 0.5])
    P = np.array([[3.0, 0.5, 1.0, 0.2], [0.5, 2.0, 0.1, 0.8],
                  [1.0, 0.1, 1.0, 0.0], [0.2, 0.8, 0.0, 1.0]])
    b = GaussianMixture(np.ones(1), mu[None], P[None])
    c = np.asarray(sensor, float)
    p_seen, mean, cov = _exact_not_seen_moments(mu, P, c, 1.0)
    assert 0.05 < p_seen < 0.2  # the look takes a real bite out of the prior
    shift, dcov = np.linalg.norm(mean - mu), np.abs(cov - P).max()
    errs = []
    for cell, tol in ((None, 0.10), (0.25, 0.04)):
        post, _ = not_seen_update(b, c, NotSeenModel(radius=1.0, cell_size=cell),
                                  prune_weight=0.0)
        e_mean = np.linalg.norm(post.mean() - mean) / shift
        e_cov = np.abs(post.covariance() - cov).max() / dcov
        assert e_mean < tol and e_cov < tol
        errs.append(e_mean)
    assert errs[1] < errs[0]


@pytest.mark.parametrize("cell", [None, 1.0])
def test_grid_group_sums_equal_the_dense_group_sums(cell: float | None) -> None:
    # The cached grid's run-by-run group sums against the one-hot product over all cells.
    from uavmission.estimators.gm_filter import _grid, _grid_group_sums, _group_sums

    model = NotSeenModel(radius=1.0, cell_size=cell)
    grid = _grid(model, np.array([-9.0, -7.0]), np.array([6.0, 8.0]))
    assert grid is _grid(model, np.array([-9.0, -7.0]), np.array([6.0, 8.0]))  # cached
    rng = np.random.default_rng(4)
    wc = rng.random((9, len(grid.centres))) * (rng.random((9, len(grid.centres))) > 0.3)
    dense = _group_sums(wc, grid.centres, grid.group, grid.n_groups)
    np.testing.assert_allclose(_grid_group_sums(wc, grid), dense, rtol=1e-12, atol=1e-12)
