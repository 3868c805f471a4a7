"""GPS error: Gauss–Markov bias statistics, profiles, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.disturbances.gps import PROFILES, gauss_markov, make_gps_error


def test_gauss_markov_std_and_correlation_time():
    x = gauss_markov(1.0, 10.0, 0.5, 400_000, np.random.default_rng(0))
    assert np.std(x) == pytest.approx(1.0, rel=0.05)
    lag = 20  # 10 s
    xc = x - x.mean()
    rho = np.dot(xc[:-lag], xc[lag:]) / np.dot(xc, xc)
    assert rho == pytest.approx(math.exp(-1), abs=0.03)


def test_profiles():
    none = make_gps_error(10.0, 0.02, "none")
    assert not np.any(none.position) and not np.any(none.velocity)
    rtk = make_gps_error(600.0, 0.02, "rtk", seed=1)
    gps = make_gps_error(600.0, 0.02, "gps", seed=1)
    assert np.sqrt(np.mean(rtk.position[:, :2] ** 2)) < 0.05
    assert 0.3 < np.sqrt(np.mean(gps.position[:, :2] ** 2)) < 2.0
    assert np.std(gps.velocity[:, 0]) == pytest.approx(PROFILES["gps"].velocity_sigma, rel=0.1)


def test_seeded():
    a = make_gps_error(30.0, 0.02, "gps", seed=5)
    b = make_gps_error(30.0, 0.02, "gps", seed=5)
    c = make_gps_error(30.0, 0.02, "gps", seed=6)
    assert np.array_equal(a.position, b.position)
    assert not np.allclose(a.position, c.position)
    assert a.at(1.0) == pytest.approx(a.position[50].tolist() + a.velocity[50].tolist())


def test_error_is_drawn_at_the_receiver_rate_and_interpolated():
    err = make_gps_error(20.0, None, "gps", seed=2)
    assert err.dt == pytest.approx(1.0 / PROFILES["gps"].rate_hz)
    mid = err.at(1.05)  # halfway between the samples at 1.0 s and 1.1 s
    expected = 0.5 * (np.hstack([err.position[10], err.velocity[10]])
                      + np.hstack([err.position[11], err.velocity[11]]))
    assert np.allclose(mid, expected)
    assert err.at(-1.0) == err.at(0.0) and err.at(1e6) == err.at(err.t[-1])
