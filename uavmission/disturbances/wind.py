"""Wind: a constant mean wind, Dryden turbulence (MIL-F-8785C low altitude), 1−cos gusts.

Everything is generated up front on a fixed time grid (seeded, vectorised with
``scipy.signal.lfilter``), so the simulator's inner loop only looks values up.

Directions follow the meteorological convention: ``direction_deg`` is where the wind
blows FROM, clockwise from north (0 = from the north, blowing towards -y in ENU).

Dryden model (MIL-F-8785C, low altitude h < 1000 ft), with h in feet and the wind speed
W20 at 20 ft:

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    σ_w = 0.1 W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4

The longitudinal component (along the mean wind, or +x when calm) has the first-order
spectrum Φ_u(ω) = σ_u² (2 L_u / πV) / (1 + (L_u ω / V)²), i.e. autocorrelation
σ_u² exp(-V τ / L_u); the lateral and vertical components have the second-order Dryden
spectrum σ² (L / πV) (1 + 3 (L ω / V)²) / (1 + (L ω / V)²)², autocorrelation
σ² (1 - V τ / (2L)) exp(-V τ / L). V is the speed of the vehicle through the air mass
(frozen-turbulence hypothesis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

FT = 0.3048  # m per foot
KNOT = 0.514444  # m/s per knot

# MIL-F-8785C wind speed at 20 ft for each turbulence severity (knots).
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


def wind_vector(speed: float, direction_deg: float) -> np.ndarray:
    """ENU horizontal wind (m/s) blowing FROM ``direction_deg`` (clockwise from north)."""
    d = math.radians(direction_deg)
    return np.array([-speed * math.sin(d), -speed * math.cos(d), 0.0])


@dataclass(frozen=True)
class DrydenParameters:
    """Scale lengths (m) and intensities (m/s) of the three components u, v, w."""

    lengths: tuple[float, float, float]
    sigmas: tuple[float, float, float]


def dryden_low_altitude(altitude_m: float, w20: float) -> DrydenParameters:
    """MIL-F-8785C low-altitude lengths and intensities at ``altitude_m`` for W20 (m/s)."""
    h = max(altitude_m / FT, 10.0)  # the model is not defined near the ground
    h = min(h, 1000.0)
    lw = h
    lu = h / (0.177 + 0.000823 * h) ** 1.2
    sw = 0.1 * w20
    su = sw / (0.177 + 0.000823 * h) ** 0.4
    return DrydenParameters((lu * FT, lu * FT, lw * FT), (su, su, sw))


def _first_order(sigma: float, length: float, airspeed: float, dt: float, n: int,
                 rng: np.random.Generator) -> np.ndarray:
    """Exact discretisation of the Dryden u filter: an AR(1) with stationary start."""
    a = math.exp(-airspeed * dt / length)
    noise = rng.standard_normal(n) * sigma * math.sqrt(1.0 - a * a)
    noise[0] = rng.standard_normal() * sigma  # start in the stationary distribution
    return signal.lfilter([1.0], [1.0, -a], noise)


def _second_order(sigma: float, length: float, airspeed: float, dt: float, n: int,
                  rng: np.random.Generator) -> np.ndarray:
    """Dryden v/w filter σ sqrt(L/πV) (1 + √3 (L/V) s) / (1 + (L/V) s)² on white noise.

    Discretised with the bilinear (Tustin) transform at a step much shorter than L/V;
    the white input has PSD 1 (variance 1/dt per sample, two-sided π-normalised).
    A warm-up of 5 L/V is run and dropped so the output starts stationary.
    """
    tl = length / airspeed
    k = sigma * math.sqrt(tl / math.pi)
    num = [k * math.sqrt(3.0) * tl, k]
    den = [tl * tl, 2.0 * tl, 1.0]
    b, a = signal.bilinear(num, den, fs=1.0 / dt)
    warm = int(math.ceil(5.0 * tl / dt))
    white = rng.standard_normal(n + warm) * math.sqrt(math.pi / dt)
    return signal.lfilter(b, a, white)[warm:]


def dryden_series(params: DrydenParameters, airspeed: float, dt: float, n: int,
                  rng: np.random.Generator) -> np.ndarray:
    """(n, 3) turbulence [u, v, w] (m/s) sampled every ``dt`` seconds, in the wind frame."""
    v = max(airspeed, 0.5)  # frozen turbulence needs relative motion; hover: slow drift
    (lu, lv, lw), (su, sv, sw) = params.lengths, params.sigmas
    return np.column_stack([
        _first_order(su, lu, v, dt, n, rng),
        _second_order(sv, lv, v, dt, n, rng),
        _second_order(sw, lw, v, dt, n, rng),
    ])


@dataclass(frozen=True)
class Gust:
    """A discrete 1−cos gust: rises from 0 to ``amplitude`` and back over ``duration``."""

    start: float  # s
    duration: float  # s
    amplitude: float  # m/s, peak speed
    direction_deg: float = 0.0  # from, clockwise from north (horizontal gust)
    vertical: float = 0.0  # m/s peak vertical component (+ up)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """(len(t), 3) gust velocity at times ``t``."""
        s = (np.asarray(t, dtype=float) - self.start) / self.duration
        shape = np.where((s >= 0) & (s <= 1), 0.5 * (1.0 - np.cos(2.0 * np.pi * s)), 0.0)
        horiz = wind_vector(self.amplitude, self.direction_deg)
        horiz[2] = self.vertical
        return shape[:, None] * horiz[None, :]


class WindField:
    """Wind velocity (m/s, ENU) at any time, precomputed on a grid of step ``dt``.

    ``at(t)`` holds the sample at or before ``t`` (zero-order hold on the grid).
    """

    def __init__(self, t: np.ndarray, velocity: np.ndarray):
        self.t = np.asarray(t, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0
        self._rows = self.velocity.tolist()

    def at(self, t: float) -> list[float]:
        i = int((t - self.t[0]) / self.dt + 1e-9)
        return self._rows[min(max(i, 0), len(self._rows) - 1)]

    @property
    def mean(self) -> np.ndarray:
        return self.velocity.mean(axis=0)


def make_wind(duration: float, dt: float, *, speed: float = 0.0, direction_deg: float = 0.0,
              turbulence: str = "none", altitude: float = 10.0, airspeed: float = 2.0,
              w20: float | None = None, gusts: tuple[Gust, ...] = (),
              seed: int = 0) -> WindField:
    """Mean wind + optional Dryden turbulence + gusts over [0, duration] every ``dt``.

    ``turbulence`` is none/light/moderate/severe (W20 from MIL-F-8785C unless ``w20`` in
    m/s is given); ``airspeed`` is the vehicle's typical speed through the air (the
    turbulence is rotated into the mean-wind frame and V = max(|mean wind|, airspeed)).
    """
    n = int(math.floor(duration / dt + 1e-9)) + 2
    t = np.arange(n) * dt
    mean = wind_vector(speed, direction_deg)
    vel = np.tile(mean, (n, 1))
    if turbulence != "none":
        if turbulence not in W20_KNOTS:
            raise ValueError(f"unknown turbulence {turbulence!r}")
        w20_ms = w20 if w20 is not None else W20_KNOTS[turbulence] * KNOT
        params = dryden_low_altitude(altitude, w20_ms)
        rng = np.random.default_rng([seed, 0])  # stream 0: wind (1: GPS)
        turb = dryden_series(params, max(speed, airspeed), dt, n, rng)
        # u along the mean wind (its "to" direction), v to its left, w up.
        heading = math.atan2(mean[1], mean[0]) if speed > 0 else 0.0
        c, s = math.cos(heading), math.sin(heading)
        vel[:, 0] += c * turb[:, 0] - s * turb[:, 1]
        vel[:, 1] += s * turb[:, 0] + c * turb[:, 1]
        vel[:, 2] += turb[:, 2]
    for gust in gusts:
        vel += gust.velocity(t)
    return WindField(t, vel)
