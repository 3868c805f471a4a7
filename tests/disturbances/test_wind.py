"""Wind: Dryden turbulence by its statistics, MIL-F-8785C scales, gusts, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.disturbances.wind import (
    FT,
    KNOT,
    DrydenParameters,
    Gust,
    dryden_low_altitude,
    dryden_series,
    make_wind,
    wind_vector,
)


def _autocorrelation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


@pytest.fixture(scope="module")
def long_series():
    # L/V = 2 s for every component, 0.05 s steps, 20 000 correlation times.
    params = DrydenParameters((4.0, 4.0, 4.0), (1.5, 1.2, 0.8))
    return params, dryden_series(params, 2.0, 0.05, 800_000, np.random.default_rng(3))


def test_dryden_rms_within_ten_percent(long_series):
    params, turb = long_series
    rms = np.sqrt(np.mean(turb**2, axis=0))
    assert np.allclose(rms, params.sigmas, rtol=0.1)


def test_dryden_autocorrelation_at_l_over_v(long_series):
    _, turb = long_series
    lag = int(round(2.0 / 0.05))
    # longitudinal: exp(-V τ / L) -> e^-1 at τ = L/V
    assert _autocorrelation(turb[:, 0], lag) == pytest.approx(math.exp(-1), abs=0.03)
    # lateral and vertical: (1 - V τ / 2L) exp(-V τ / L) -> e^-1 / 2
    for col in (1, 2):
        assert _autocorrelation(turb[:, col], lag) == pytest.approx(0.5 * math.exp(-1),
                                                                    abs=0.03)


def test_mil_f_8785c_low_altitude_scales():
    # At 1000 ft the low-altitude model meets the medium-altitude one: L = 1000 ft,
    # σ_u = σ_v = σ_w = 0.1 W20.
    p = dryden_low_altitude(1000 * FT, 15 * KNOT)
    assert np.allclose(p.lengths, [1000 * FT] * 3)
    assert np.allclose(p.sigmas, [0.1 * 15 * KNOT] * 3)
    # At 100 ft: L_u = 100 / (0.177 + 0.0823)^1.2 ft, σ_u = σ_w / (0.2593)^0.4
    p = dryden_low_altitude(100 * FT, 10.0)
    assert p.lengths[0] == pytest.approx(100 / 0.2593**1.2 * FT)
    assert p.lengths[2] == pytest.approx(100 * FT)
    assert p.sigmas[0] == pytest.approx(1.0 / 0.2593**0.4)


def test_wind_direction_is_where_it_blows_from():
    assert np.allclose(wind_vector(5.0, 0.0), [0.0, -5.0, 0.0])  # from north -> south
    assert np.allclose(wind_vector(5.0, 90.0), [-5.0, 0.0, 0.0])  # from east -> west


def test_one_minus_cos_gust_shape():
    g = Gust(start=1.0, duration=2.0, amplitude=4.0, direction_deg=270.0)  # from west
    v = g.velocity(np.array([0.5, 1.0, 2.0, 3.0, 3.5]))
    assert np.allclose(v[:, 0], [0.0, 0.0, 4.0, 0.0, 0.0], atol=1e-12)
    assert np.allclose(v[:, 1:], 0.0, atol=1e-12)


def test_same_seed_same_wind_and_mean_is_kept():
    a = make_wind(60.0, 0.02, speed=3.0, direction_deg=45.0, turbulence="moderate", seed=7)
    b = make_wind(60.0, 0.02, speed=3.0, direction_deg=45.0, turbulence="moderate", seed=7)
    c = make_wind(60.0, 0.02, speed=3.0, direction_deg=45.0, turbulence="moderate", seed=8)
    assert np.array_equal(a.velocity, b.velocity)
    assert not np.allclose(a.velocity, c.velocity)
    calm = make_wind(10.0, 0.02, speed=3.0, direction_deg=45.0)
    assert np.allclose(calm.velocity, wind_vector(3.0, 45.0))
    assert calm.at(3.33) == pytest.approx(list(wind_vector(3.0, 45.0)))
