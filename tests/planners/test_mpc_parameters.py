"""The coverage MPC's parameter encodings, slot selection and area bounds, against
independent closed forms and brute force."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uavmission.config.planner import PlannerSettings
from uavmission.core.geometry import points_in_polygon
from uavmission.core.mixture import GaussianMixture
from uavmission.planners._mpc_field import PastMemory
from uavmission.planners._mpc_nlp import (
    NLPSpec,
    decode_bumps,
    decode_past,
    encode_bumps,
    encode_past,
    make_layout,
    variable_bounds,
)
from uavmission.planners.base import CoverageProblem
from uavmission.planners.coverage_mpc import CoverageMPC


def _spec(**kw) -> NLPSpec:
    mix = GaussianMixture(np.array([1.0]), np.array([[5.0, 5.0]]), np.array([np.eye(2)]))
    base = dict(mixture=mix, h_max=1.0, radius=0.7, max_speed=4.0, max_accel=4.0,
                A=np.eye(4), B=np.zeros((4, 2)), horizon=6, lam=6e-3, gamma=1.3,
                past_slots=9, extended=True, bumps=5, bump_sigma=2.1, attractor_scale=2.4,
                field_weights=(1 / 6,) * 6)
    base.update(kw)
    return NLPSpec(**base)


def test_slot_exponents_equal_the_overlap_and_decode_back() -> None:
    spec = _spec()
    lay = make_layout(spec)
    rng = np.random.default_rng(5)
    origin = np.array([3.0, -1.0, 0.5, 0.2])
    xy = rng.uniform(-5.0, 8.0, (9, 2))
    w = rng.integers(0, 4, 9).astype(float)  # some empty slots (w = 0)
    ab, c = encode_past(spec, origin, xy, w)
    k = spec.gamma / spec.radius**2
    for phi in rng.uniform(-5.0, 8.0, (20, 2)):
        d = phi - origin[:2]
        got = np.exp(c + ab @ d - k * d @ d)
        # (2.18) + 1 weighted, written directly.
        want = w * np.exp(k * (4.0 * spec.radius**2 - np.sum((phi - xy) ** 2, axis=1)))
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-130)  # an empty slot: ≤ e^-300
    p = np.zeros(lay.n_p)
    p[lay.p_x0] = origin
    p[lay.p_past_ab] = ab.ravel()
    p[lay.p_past_c] = c
    back_xy, back_w = decode_past(spec, lay, p)
    np.testing.assert_allclose(back_w, w, rtol=1e-12)
    np.testing.assert_allclose(back_xy[w > 0], xy[w > 0], rtol=0, atol=1e-12)


def test_bump_exponents_equal_the_gaussian_field_and_decode_back() -> None:
    spec = _spec()
    lay = make_layout(spec)
    rng = np.random.default_rng(6)
    origin = np.array([1.0, 2.0, 0.0, 0.0])
    xy = rng.uniform(-3.0, 9.0, (5, 2))
    a = np.array([0.3, 0.0, 1.2, 0.05, 2.0])
    ab, c = encode_bumps(spec, origin, xy, a)
    k = 0.5 / spec.bump_sigma**2
    for phi in rng.uniform(-3.0, 9.0, (20, 2)):
        d = phi - origin[:2]
        want = a * np.exp(-np.sum((phi - xy) ** 2, axis=1) / (2.0 * spec.bump_sigma**2))
        np.testing.assert_allclose(np.exp(c + ab @ d - k * d @ d), want, rtol=1e-11,
                                   atol=1e-130)  # an empty slot: ≤ e^-300
    p = np.zeros(lay.n_p)
    p[lay.p_x0] = origin
    p[lay.p_bump_ab] = ab.ravel()
    p[lay.p_bump_c] = c
    back_xy, back_a = decode_bumps(spec, lay, p)
    np.testing.assert_allclose(back_a, a, rtol=1e-12)
    np.testing.assert_allclose(back_xy[a > 0], xy[a > 0], atol=1e-12)


@pytest.mark.parametrize("ordered", [False, True])
def test_stage_slots_hold_the_nearest_reachable_points(ordered: bool) -> None:
    rng = np.random.default_rng(7)
    mem = PastMemory("bounded", 40, 0.25, 10.0, capacity=64)
    for q in rng.uniform(0.0, 10.0, (300, 2)):
        mem.add(q)
    n = 12
    centres = rng.uniform(2.0, 8.0, (n, 2))
    radii = rng.uniform(0.5, 5.0, n)
    counts = tuple(int(c) for c in rng.integers(4, 41, n))
    near = centres + rng.normal(0.0, 1.0, (n, 2)) if ordered else None
    xy, w, dropped = mem.stage_parameters(centres, radii, counts, near)
    pts, wts = mem.kept()
    off, want_dropped = 0, 0
    for j in range(n):
        # Brute force: every kept point in the disc, sorted by distance to the reference.
        inside = [i for i in range(len(pts)) if np.hypot(*(pts[i] - centres[j])) <= radii[j]]
        ref = centres[j] if near is None else near[j]
        inside.sort(key=lambda i: float(np.sum((pts[i] - ref) ** 2)))
        chosen = inside[: counts[j]]
        want_dropped += len(inside) - len(chosen)
        got = xy[off : off + counts[j]][w[off : off + counts[j]] > 0]
        assert sorted(map(tuple, got)) == sorted(map(tuple, pts[chosen]))
        assert np.sum(w[off : off + counts[j]]) == pytest.approx(np.sum(wts[chosen]))
        off += counts[j]
    assert dropped == want_dropped


def test_axis_aligned_edges_become_bounds_and_the_rest_stay_rows() -> None:
    # A pentagon with two axis-aligned edges (y ≥ 0, x ≥ 0) and three slanted ones.
    poly = np.array([[0.0, 0.0], [10.0, 0.0], [12.0, 6.0], [6.0, 11.0], [0.0, 8.0]])
    from uavmission.core.geometry import convex_halfplanes

    Ah, bh = convex_halfplanes(poly)
    spec = _spec(halfplanes=(Ah, bh), area_bounds=True)
    lay = make_layout(spec)
    assert len(spec.bound_halfplanes) == 2 and len(spec.row_halfplanes) == 3
    assert lay.g_blocks["area"][1] == 3
    lbx, ubx = variable_bounds(spec, lay)
    n = spec.horizon
    px = 2 * n + 4 * np.arange(n)
    np.testing.assert_allclose(lbx[px], 1e-6)  # x ≥ 0, kept AREA_MARGIN inside
    np.testing.assert_allclose(lbx[px + 1], 1e-6)  # y ≥ 0
    assert np.all(np.isinf(ubx[px])) and np.all(np.isinf(lbx[: 2 * n]))
    assert np.all(np.isinf(lbx[px + 2])) and np.all(np.isinf(lbx[px + 3]))  # velocities free
    assert make_layout(replace(spec, area_bounds=False)).g_blocks["area"][1] == 5


def test_polygon_area_holds_with_bounds_and_rows() -> None:
    poly = np.array([[0.0, 0.0], [10.0, 0.0], [12.0, 6.0], [6.0, 11.0], [0.0, 8.0]])
    mix = GaussianMixture(np.array([1.0]), np.array([[9.5, 6.5]]), np.array([np.eye(2)]))
    prob = CoverageProblem(mixture=mix, radius=1.0, max_speed=4.0, max_accel=4.0,
                           sample_time=0.1, duration=2.5, start=np.array([1.0, 1.0, 0, 0]),
                           bounds=(0.0, 0.0, 12.0, 11.0), cell_size=0.1, area=poly)
    mpc = CoverageMPC(PlannerSettings.model_validate(
        {"horizon": 8, "past": {"slots": 40}, "terminal": {"bumps": 16}}))
    mpc.reset(prob)
    assert mpc.spec.area_bounds and len(mpc.spec.bound_halfplanes) == 2
    x = prob.start.copy()
    xs = [x]
    for _ in range(prob.steps):
        res = mpc.step(x)
        assert res.success, res.status
        x = mpc.A @ x + mpc.B @ res.control
        xs.append(x)
    assert np.all(points_in_polygon(np.array(xs)[:, :2], poly))
