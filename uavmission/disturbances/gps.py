"""GPS-like navigation error: a Gauss–Markov bias plus white noise, and velocity noise.

The estimate the planner and controller see is ``truth + error(t)``. The error is drawn at
the receiver's rate (``rate_hz``, 10 Hz) and interpolated linearly in between, as a
navigation filter's output is continuous (white noise drawn at the controller's 250 Hz
would be far rougher than any EKF estimate). The bias is a
first-order Gauss–Markov process per axis, b' = -b / τ + w, discretised exactly:
b[k+1] = a b[k] + σ sqrt(1 - a²) n[k], a = exp(-dt / τ), started in its stationary
distribution (so its standard deviation is σ at every time). White position noise and
white velocity noise are added on top.

Profiles (horizontal σ; vertical is 1.5× for the bias, as GNSS VDOP > HDOP):

=======  ==========  ======  ===========  ============
profile  bias σ (m)  τ (s)   white σ (m)  vel. σ (m/s)
=======  ==========  ======  ===========  ============
none     0           —       0            0
gps      1.0         30      0.05         0.05
rtk      0.02        30      0.005        0.01
=======  ==========  ======  ===========  ============

(GPS: a single-frequency receiver's ~1–2 m CEP drifting over tens of seconds; RTK:
centimetre-level fixed solution.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal


@dataclass(frozen=True)
class GpsProfile:
    bias_sigma: float  # m, horizontal, per axis
    bias_tau: float  # s
    noise_sigma: float  # m, white, per axis
    velocity_sigma: float  # m/s, white, per axis
    vertical_factor: float = 1.5  # vertical σ relative to horizontal
    rate_hz: float = 10.0  # receiver update rate: samples of the error

    @property
    def horizontal_sigma(self) -> float:
        """Per-axis σ of the horizontal position error, √(σ_bias² + σ_white²) (m)."""
        return math.hypot(self.bias_sigma, self.noise_sigma)


PROFILES: dict[str, GpsProfile] = {
    "none": GpsProfile(0.0, 30.0, 0.0, 0.0),
    "gps": GpsProfile(1.0, 30.0, 0.05, 0.05),
    "rtk": GpsProfile(0.02, 30.0, 0.005, 0.01),
}


def gauss_markov(sigma: float, tau: float, dt: float, n: int,
                 rng: np.random.Generator, *, stationary: bool = True) -> np.ndarray:
    """(n,) first-order Gauss–Markov samples every ``dt`` (std σ, time τ).

    Parameters
    ----------
    sigma, tau : float
        Stationary standard deviation and correlation time.
    dt : float
        Sample spacing (s).
    n : int
        Samples.
    rng : numpy.random.Generator
        The stream.
    stationary : bool
        Start in the stationary distribution (std σ at every time); False starts at 0,
        the variance then growing as σ² (1 − e^{−2t/τ}).

    Returns
    -------
    numpy.ndarray
    """
    a = math.exp(-dt / tau)
    drive = rng.standard_normal(n) * sigma * math.sqrt(1.0 - a * a)
    start = rng.standard_normal() * sigma
    drive[0] = start if stationary else 0.0
    return signal.lfilter([1.0], [1.0, -a], drive)


class NavigationError:
    """Position and velocity error (m, m/s, ENU) sampled every ``dt``, linear in between."""

    def __init__(self, t: np.ndarray, position: np.ndarray, velocity: np.ndarray):
        self.t = np.asarray(t, dtype=float)
        self.position = np.asarray(position, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0
        self._rows = np.hstack([self.position, self.velocity]).tolist()

    def at(self, t: float) -> list[float]:
        """[ex, ey, ez, evx, evy, evz] at time ``t`` (held constant outside the grid)."""
        s = (t - self.t[0]) / self.dt
        last = len(self._rows) - 1
        if s <= 0.0 or last == 0:
            return self._rows[0]
        i = int(s)
        if i >= last:
            return self._rows[last]
        f = s - i
        if f < 1e-9:
            return self._rows[i]
        a, b = self._rows[i], self._rows[i + 1]
        return [x + f * (y - x) for x, y in zip(a, b, strict=True)]


def make_gps_error(duration: float, dt: float | None = None,
                   profile: str | GpsProfile = "none", seed: int = 0,
                   height: Any = None) -> NavigationError:
    """Navigation error over [0, duration] for a profile, sampled every ``dt``.

    Parameters
    ----------
    duration : float
        Span to cover (s).
    dt : float, optional
        Sample spacing (s); default the profile's receiver period 1 / rate_hz.
    profile : str or GpsProfile
        The horizontal (and GPS vertical) error.
    seed : int
        The run's seed.
    height : BaroProfile, optional
        Barometric height: the vertical error is the barometer's
        (:mod:`uavmission.disturbances.baro`) in place of the GPS's.

    Returns
    -------
    NavigationError
    """
    p = PROFILES[profile] if isinstance(profile, str) else profile
    dt = 1.0 / p.rate_hz if dt is None else dt
    n = int(math.floor(duration / dt + 1e-9)) + 2
    t = np.arange(n) * dt
    # Own stream, separate from the wind's, so changing one never changes the other.
    rng = np.random.default_rng([seed, 1])
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    scale = (1.0, 1.0, p.vertical_factor)
    for axis in range(3):
        if p.bias_sigma > 0:
            pos[:, axis] = gauss_markov(p.bias_sigma * scale[axis], p.bias_tau, dt, n, rng)
        if p.noise_sigma > 0:
            pos[:, axis] += rng.standard_normal(n) * p.noise_sigma * scale[axis]
        if p.velocity_sigma > 0:
            vel[:, axis] = rng.standard_normal(n) * p.velocity_sigma * scale[axis]
    if height is not None:
        from uavmission.disturbances.baro import baro_height_error

        pos[:, 2] = baro_height_error(n, dt, height, seed)
    return NavigationError(t, pos, vel)
