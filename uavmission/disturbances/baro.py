"""Barometric height error: what the altitude estimate carries when, as on PX4 by default,
the barometer is the height reference.

PX4's EKF2 takes its height reference from the barometer (``EKF2_HGT_REF`` = 1, *Baro*,
the default) and fuses GPS height only as an aid whose own offset it estimates against
that reference (``EKF2_GPS_CTRL``; PX4 user guide, *Using the ECL EKF*, "Height"). So the
estimate's vertical error is the barometer's, not the GNSS receiver's (VDOP, ~1.5 m here):
a slowly drifting offset plus a little noise left after the EKF has blended in the
accelerometers.

Model (per mission, own random stream): e_z(t) = b(t) + n(t), with b a first-order
Gauss–Markov offset (σ_b, τ_b) and n white (σ_n), drawn at ``rate_hz`` and interpolated
like the GPS error.  The offset starts at 0 (PX4 zeroes the barometric height on the
ground at arming; the mission begins right after take-off) and its variance grows as
σ_b² (1 − e^{−2t/τ_b}) toward σ_b².

Defaults (our choice, configurable in ``simulation.height``):

==========  =======  ==============================================================
parameter   value    why
==========  =======  ==============================================================
σ_b         0.5 m    Bosch BMP388 datasheet (BST-BMP388-DS001): relative accuracy
                     ±0.08 hPa ≈ ±0.66 m, offset temperature coefficient ±0.75 Pa/K
                     ≈ 6 cm/K; plus a few decimetres of prop-wash and dynamic-pressure
                     error at a few m/s.
τ_b         120 s    weather (≈ 1 hPa in hours) is far slower; self-heating and the
                     airflow change over minutes.
σ_n         0.1 m    in-flight noise after the EKF's fusion with the accelerometers
                     (raw BMP388 noise at ×8 oversampling is ≈ 0.03 Pa ≈ 3 mm; the
                     airframe, not the sensor, dominates).
==========  =======  ==============================================================

The standard deviation of e_z approaches √(σ_b² + σ_n²) ≈ 0.51 m, against the GPS
profile's 1.5 m vertical; the GPS vertical error stays available
(``simulation.height.source: gps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmission.disturbances.gps import gauss_markov


@dataclass(frozen=True)
class BaroProfile:
    """The barometric height error's parameters.

    Parameters
    ----------
    bias_sigma : float
        σ_b of the drifting offset (m).
    bias_tau : float
        τ_b, its correlation time (s).
    noise_sigma : float
        σ_n of the white noise (m).
    rate_hz : float
        Rate the error is drawn at (Hz).
    """

    bias_sigma: float = 0.5
    bias_tau: float = 120.0
    noise_sigma: float = 0.1
    rate_hz: float = 10.0

    @property
    def sigma(self) -> float:
        """Standard deviation √(σ_b² + σ_n²) the height error tends to (m)."""
        return math.hypot(self.bias_sigma, self.noise_sigma)


def baro_height_error(n: int, dt: float, profile: BaroProfile, seed: int) -> np.ndarray:
    """(n,) height error samples every ``dt`` (m), from a stream of their own.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Their spacing (s).
    profile : BaroProfile
        The error's parameters.
    seed : int
        The run's seed (the stream is ``[seed, 2]``: the wind's and the GPS's differ).

    Returns
    -------
    numpy.ndarray
    """
    rng = np.random.default_rng([seed, 2])
    err = np.zeros(n)
    if profile.bias_sigma > 0:
        # zeroed on the ground at arming; the mission starts right after take-off
        err += gauss_markov(profile.bias_sigma, profile.bias_tau, dt, n, rng,
                            stationary=False)
    if profile.noise_sigma > 0:
        err += rng.standard_normal(n) * profile.noise_sigma
    return err
