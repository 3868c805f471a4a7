"""Barometric height error: zero at the start, variance growing as the Gauss–Markov
closed form σ_b²(1 − e^{−2t/τ}) + σ_n², its own random stream."""

from __future__ import annotations

import numpy as np
import pytest

from uavmission.disturbances.baro import BaroProfile, baro_height_error
from uavmission.disturbances.gps import make_gps_error


def test_variance_follows_the_closed_form_over_many_seeds() -> None:
    p = BaroProfile(bias_sigma=0.5, bias_tau=120.0, noise_sigma=0.1)
    dt, n = 0.1, 1801
    draws = np.array([baro_height_error(n, dt, p, seed) for seed in range(2000)])
    t = np.arange(n) * dt
    expected = p.bias_sigma**2 * (1.0 - np.exp(-2.0 * t / p.bias_tau)) + p.noise_sigma**2
    for i in (0, 300, 900, 1800):
        # a variance of 2,000 normal draws: relative standard error √(2/2000) ≈ 3.2 %
        assert draws[:, i].var() == pytest.approx(expected[i], rel=0.12), t[i]
    assert abs(draws[:, 900].mean()) < 4 * np.sqrt(expected[900] / 2000)


def test_the_offset_is_bounded_by_its_stationary_sigma() -> None:
    """Over a 5-minute flight no seed's offset exceeds 5 σ: the estimate cannot run off."""
    p = BaroProfile()
    worst = max(np.abs(baro_height_error(3001, 0.1, p, s)).max() for s in range(200))
    assert worst < 5 * p.sigma


def test_baro_replaces_only_the_vertical_error() -> None:
    gps = make_gps_error(30.0, None, "gps", seed=4)
    baro = make_gps_error(30.0, None, "gps", seed=4, height=BaroProfile())
    np.testing.assert_array_equal(gps.position[:, :2], baro.position[:, :2])
    np.testing.assert_array_equal(gps.velocity, baro.velocity)
    # GPS vertical σ is 1.5 m; the barometer's starts at 0 and stays within ~0.5 m
    assert baro.position[0, 2] == pytest.approx(0.0, abs=0.5)
    assert np.std(baro.position[:, 2]) < np.std(gps.position[:, 2]) + 1.0
