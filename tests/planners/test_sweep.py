"""The sweep reference (planners/sweep.py): its timing obeys v_max and a_max (checked
numerically on the sampled path), hand-computed profiles on a circle and a line, and its
lanes cover the component."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.core.coverage import coverage_metric
from uavmission.core.mixture import GaussianMixture
from uavmission.planners.sweep import LATERAL_FRACTION, speed_profile, spiral_sweep

VMAX, AMAX, TS = 4.0, 4.0, 0.1


def _sampled(path, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, path.duration, dt)  # within the path (at_time holds the end after)
    xy = np.array([path.at_time(s) for s in t])
    v = np.diff(xy, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return xy, np.hypot(*v.T), np.hypot(*a.T)


@pytest.mark.parametrize("cov", [2.0 * np.eye(2), np.array([[5.0, 3.0], [3.0, 5.0]])])
@pytest.mark.parametrize("approach", [None, (10.0, 2.0)])
def test_spiral_is_timed_within_the_speed_and_acceleration_limits(cov, approach) -> None:
    path = spiral_sweep(np.array([15.0, 5.0]), cov, 1.8, 2.0, np.array([1.0, 0.0]), VMAX,
                        AMAX, v_start=VMAX,
                        approach_from=None if approach is None else np.array(approach))
    # The profile itself: v ≤ v_max, v² κ ≤ a_lat, |dv/dt| = |Δ(v²)| / (2 Δs) ≤ a_t.
    assert np.all(path.v <= VMAX + 1e-12)
    seg = np.diff(path.s)
    dv2 = np.abs(np.diff(path.v**2)) / (2.0 * seg)
    assert np.all(dv2 <= math.sqrt(1.0 - LATERAL_FRACTION**2) * AMAX * (1 + 1e-9))
    p = path.xy
    d1, d2 = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    kappa = 2.0 * cross / (np.hypot(*d1.T) * np.hypot(*d2.T) * np.hypot(*(p[2:] - p[:-2]).T))
    assert np.all(path.v[1:-1] ** 2 * kappa <= LATERAL_FRACTION * AMAX * (1 + 1e-6))
    # Flown as the MPC sees it (samples Ts apart): speed and acceleration by differences.
    _, speed, accel = _sampled(path, TS)
    assert speed.max() <= VMAX * (1 + 1e-9)
    assert accel.max() <= AMAX * 1.02  # a finite difference of a piecewise-linear path
    assert np.all(np.diff(path.t) > 0)


def test_speed_profile_on_a_circle_is_the_lateral_limit() -> None:
    R = 2.0
    th = np.linspace(0.0, 2.0 * math.pi, 2001)
    xy = R * np.stack([np.cos(th), np.sin(th)], axis=1)
    s, v, t = speed_profile(xy, VMAX, AMAX, v_start=None)
    v_circle = math.sqrt(LATERAL_FRACTION * AMAX * R)  # √(a_lat R) = 2.53 m/s < v_max
    np.testing.assert_allclose(v, v_circle, rtol=1e-4)
    assert t[-1] == pytest.approx(2.0 * math.pi * R / v_circle, rel=1e-4)
    assert s[-1] == pytest.approx(2.0 * math.pi * R, rel=1e-5)


def test_speed_profile_on_a_line_is_the_trapezoid_from_rest() -> None:
    xy = np.stack([np.linspace(0.0, 20.0, 4001), np.zeros(4001)], axis=1)
    _, v, t = speed_profile(xy, VMAX, AMAX, v_start=0.0)
    a_t = math.sqrt(1.0 - LATERAL_FRACTION**2) * AMAX  # 2.4 m/s² along the path
    # From rest: v/a_t to reach v_max over v²/(2 a_t), then cruise (the end is free).
    expected = VMAX / a_t + (20.0 - VMAX**2 / (2.0 * a_t)) / VMAX
    assert t[-1] == pytest.approx(expected, rel=1e-3)
    assert v[0] == 0.0 and v[-1] == pytest.approx(VMAX)


def test_spiral_lanes_cover_the_component_to_its_end_radius() -> None:
    cov = 2.0 * np.eye(2)
    mix = GaussianMixture([1.0], [[10.0, 10.0]], cov[None])
    path = spiral_sweep(np.array([10.0, 10.0]), cov, 1.8, 2.0, np.array([0.0, 1.0]), VMAX,
                        AMAX)
    H = coverage_metric(mix, path.xy, 1.0, 0.05, (0.0, 0.0, 20.0, 20.0))
    # Lanes 1.8 apart with r = 1 leave no gap: all within Mahalanobis 2 (mass 1 − e⁻²) is
    # covered, and the last lane's footprint reaches beyond it.
    assert H[-1] >= 1.0 - math.exp(-2.0)
    # It starts on the first lane, within one spacing of the mean, and its last turn lies
    # past 2σ − spacing / 2 (the lane whose footprint reaches 2σ).
    assert np.hypot(*(path.xy[0] - 10.0)) <= 1.8
    assert np.hypot(*(path.xy[-1] - 10.0)) >= 2.0 * math.sqrt(2.0) - 0.9


def test_progress_moves_forward_only_and_finds_the_nearest_point() -> None:
    path = spiral_sweep(np.array([0.0, 0.0]), np.eye(2), 1.8, 2.0, np.array([1.0, 0.0]),
                        VMAX, AMAX)
    k = len(path.s) // 2
    s = path.progress(path.xy[k] + 0.01, path.s[k] - 0.5, 1.0)
    assert s == pytest.approx(path.s[k], abs=0.06)
    # A position behind the progress made does not move it back.
    assert path.progress(path.xy[0], s, 1.0) >= s
    assert path.time_at(path.s[-1]) == pytest.approx(path.duration)
