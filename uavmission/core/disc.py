"""Integral of a 2-D Gaussian mixture over a disc (the sensor footprint (2.3)).

``disc_mass_small`` is the small-footprint approximation (2.16) used inside the MPC cost;
``disc_mass`` is an accurate polar quadrature used for evaluation and tests.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from uavmission.core.mixture import GaussianMixture

# Evaluate at most this many quadrature points per chunk to bound memory.
_CHUNK_POINTS = 200_000


def _check_2d(mixture: GaussianMixture) -> None:
    if mixture.dim != 2:
        raise ValueError(f"disc integrals need a 2-D mixture, got dimension {mixture.dim}")


def _check_radius(radius: float) -> float:
    r = float(radius)
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"radius must be positive and finite, got {radius!r}")
    return r


def disc_mass_small(mixture: GaussianMixture, centers: np.ndarray, radius: float) -> np.ndarray:
    """pi r^2 h(c): the small-footprint approximation (2.16), centers (..., 2) -> (...).

    Its relative error is O((r/sigma)^2): for a centred isotropic component it is
    (r^2/2s^2) / (1 - exp(-r^2/2s^2)) - 1 ~ r^2/(4 s^2).
    """
    _check_2d(mixture)
    r = _check_radius(radius)
    return np.pi * r * r * mixture.pdf(centers)


@lru_cache(maxsize=32)
def _polar_rule(n_radial: int, n_angular: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-disc rule: offsets (n, 2) and weights (n,) summing to pi.

    Radial: Gauss-Legendre on rho in [0, 1] with the Jacobian rho folded into the weights.
    Angular: the trapezoid rule on a periodic integrand (spectrally accurate), offset by half
    a step so no node sits on the x axis (avoids a systematic alignment with grids).
    """
    x, w = np.polynomial.legendre.leggauss(n_radial)
    rho = 0.5 * (x + 1.0)
    w_rho = 0.5 * w * rho
    theta = (np.arange(n_angular) + 0.5) * (2.0 * np.pi / n_angular)
    w_theta = np.full(n_angular, 2.0 * np.pi / n_angular)
    offsets = np.stack(
        [np.outer(rho, np.cos(theta)), np.outer(rho, np.sin(theta))], axis=-1
    ).reshape(-1, 2)
    weights = np.outer(w_rho, w_theta).reshape(-1)
    offsets.setflags(write=False)
    weights.setflags(write=False)
    return offsets, weights


def disc_mass(
    mixture: GaussianMixture,
    centers: np.ndarray,
    radius: float,
    n_radial: int = 16,
    n_angular: int = 32,
) -> np.ndarray:
    """Integral of h over the disc B_r(c) for centers (..., 2) -> (...).

    Polar product rule centred on c: Gauss-Legendre in rho (n_radial nodes) times the
    periodic trapezoid rule in theta (n_angular nodes).  The rule converges exponentially
    for components whose standard deviation is not small against r; for a component much
    narrower than the disc (sigma << r) straddling the rim, raise n_radial/n_angular.
    """
    _check_2d(mixture)
    r = _check_radius(radius)
    if n_radial < 1 or n_angular < 3:
        raise ValueError("need n_radial >= 1 and n_angular >= 3")
    c = np.asarray(centers, dtype=float)
    if c.ndim == 0 or c.shape[-1] != 2:
        raise ValueError(f"centers must have shape (..., 2), got {c.shape}")
    offsets, weights = _polar_rule(int(n_radial), int(n_angular))
    flat = c.reshape(-1, 2)
    out = np.empty(flat.shape[0])
    step = max(1, _CHUNK_POINTS // (offsets.shape[0] * mixture.n_components))
    for start in range(0, flat.shape[0], step):
        block = flat[start : start + step]
        pts = block[:, None, :] + r * offsets[None, :, :]
        out[start : start + step] = (r * r) * (mixture.pdf(pts) @ weights)
    return out.reshape(c.shape[:-1])
