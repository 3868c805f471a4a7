"""Integral of a 2-D Gaussian mixture over a disc (the sensor footprint (2.3)).

``disc_mass_small`` is the small-footprint approximation (2.16) used inside the MPC cost;
``disc_mass`` is an accurate quadrature for evaluation and tests, robust to components
much narrower than the disc; ``disc_mass_polar`` is the plain polar product rule about c.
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


def disc_mass_polar(
    mixture: GaussianMixture,
    centers: np.ndarray,
    radius: float,
    n_radial: int = 16,
    n_angular: int = 32,
) -> np.ndarray:
    """Integral of h over B_r(c) by a polar product rule centred on c, (..., 2) -> (...).

    Gauss-Legendre in rho (n_radial nodes) times the periodic trapezoid rule in theta
    (n_angular nodes).  Exponentially accurate when every component is wide against the
    disc (sigma >~ r/3), but it misses most of a component much narrower than the disc
    (sigma = r/30 can lose 50 %): use :func:`disc_mass` unless you need this exact rule.
    """
    _check_2d(mixture)
    r = _check_radius(radius)
    if n_radial < 1 or n_angular < 3:
        raise ValueError("need n_radial >= 1 and n_angular >= 3")
    c = _check_centers(centers)
    offsets, weights = _polar_rule(int(n_radial), int(n_angular))
    flat = c.reshape(-1, 2)
    out = np.empty(flat.shape[0])
    step = max(1, _CHUNK_POINTS // (offsets.shape[0] * mixture.n_components))
    for start in range(0, flat.shape[0], step):
        block = flat[start : start + step]
        pts = block[:, None, :] + r * offsets[None, :, :]
        out[start : start + step] = (r * r) * (mixture.pdf(pts) @ weights)
    return out.reshape(c.shape[:-1])


def _check_centers(centers: np.ndarray) -> np.ndarray:
    c = np.asarray(centers, dtype=float)
    if c.ndim == 0 or c.shape[-1] != 2:
        raise ValueError(f"centers must have shape (..., 2), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("centers must be finite")
    return c


@lru_cache(maxsize=32)
def _arc_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes s in (-1, 1) and weights for int_{-1}^{1} f(s) ds after s = sin(phi).

    Gauss-Legendre in phi on [-pi/2, pi/2]; the substitution clusters nodes at both ends,
    where the angular integrands below have square-root behaviour or thin layers.
    """
    x, w = np.polynomial.legendre.leggauss(n)
    phi = 0.5 * np.pi * x
    s = np.sin(phi)
    ws = 0.5 * np.pi * w * np.cos(phi)
    s.setflags(write=False)
    ws.setflags(write=False)
    return s, ws


def _ray_terms(
    theta: np.ndarray, chol: np.ndarray, delta: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of |rho L u - delta|^2 - r^2 = a rho^2 - 2 b rho + q along u(theta).

    theta (K, M, n); chol (M, 2, 2); delta (K, M, 2); q (K, M).  Returns a, b, D = b^2 - a q.
    """
    u = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (K, M, n, 2)
    lu = np.einsum("mij,kmnj->kmni", chol, u)
    a = np.sum(lu * lu, axis=-1)
    b = np.einsum("kmni,kmi->kmn", lu, delta)
    return a, b, b * b - a * q[..., None]


def _component_disc_probs(
    mixture: GaussianMixture, c: np.ndarray, r: float, n_angular: int
) -> np.ndarray:
    """P(X_m in B_r(c_k)) for every centre k (K, 2) and component m: (K, M)."""
    chol = np.linalg.cholesky(mixture.covs)  # Sigma = L L^T
    chol_inv = np.linalg.inv(chol)
    delta = c[:, None, :] - mixture.means[None, :, :]  # (K, M, 2)
    q = np.sum(delta * delta, axis=-1) - r * r  # < 0: the mean is inside the disc
    s, ws = _arc_rule(max(2, n_angular // 2))

    # Mean inside: P = 1/2pi int (1 - exp(-rho_out^2 / 2)) dtheta in whitened polar
    # coordinates z = L^-1 (p - mu) (exact in rho).  Split the turn into two half-turns
    # at the directions parallel to the rim's tangent at the rim point nearest the mean:
    # the integrand's thin layers, when the mean hugs the rim, sit at those split points.
    dist = np.sqrt(np.sum(delta * delta, axis=-1))
    safe = np.where(dist > 0, dist, 1.0)[..., None]
    tangent = np.where(
        (dist > 0)[..., None],
        np.stack([-delta[..., 1], delta[..., 0]], axis=-1) / safe,
        np.array([1.0, 0.0]),
    )
    zt = np.einsum("mij,kmj->kmi", chol_inv, tangent)
    th0 = np.arctan2(zt[..., 1], zt[..., 0])[..., None]
    half = 0.5 * np.pi * s
    theta_in = np.concatenate([th0 + 0.5 * np.pi + half, th0 + 1.5 * np.pi + half], axis=-1)
    w_in = np.concatenate([0.5 * np.pi * ws] * 2)
    a, b, disc = _ray_terms(theta_in, chol, delta, q)
    sq = np.sqrt(np.maximum(disc, 0.0))
    qn = q[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        # Stable larger root of a rho^2 - 2 b rho + q = 0 (q < 0, so it is positive).
        rho_out = np.where(b >= 0, (b + sq) / a, -qn / (sq - b))
    p_in = np.sum(w_in * -np.expm1(-0.5 * rho_out * rho_out), axis=-1) / (2.0 * np.pi)

    # Mean outside: rays meet the disc for rho in [rho_in, rho_out] only inside the sector
    # of directions u with u^T Q u >= 0, Q = g g^T - q L^T L, g = L^T delta (tangent rays
    # at its edges, found in closed form); P = 1/2pi int exp(-rho_in^2/2) - exp(-rho_out^2/2).
    g = np.einsum("mji,kmj->kmi", chol, delta)
    ltl = np.einsum("mki,mkj->mij", chol, chol)
    qm = np.einsum("kmi,kmj->kmij", g, g) - q[..., None, None] * ltl[None]
    amean = 0.5 * (qm[..., 0, 0] + qm[..., 1, 1])
    bdiff = 0.5 * (qm[..., 0, 0] - qm[..., 1, 1])
    rad = np.hypot(bdiff, qm[..., 0, 1])
    psi = 0.5 * np.arctan2(qm[..., 0, 1], bdiff)
    toward = np.cos(psi) * g[..., 0] + np.sin(psi) * g[..., 1]
    psi = np.where(toward < 0, psi + np.pi, psi)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.arccos(np.clip(-amean / np.where(rad > 0, rad, 1.0), -1.0, 1.0))
    s_out, ws_out = s, ws
    theta_out = psi[..., None] + 0.5 * beta[..., None] * s_out
    a, b, disc = _ray_terms(theta_out, chol, delta, q)
    sq = np.sqrt(np.maximum(disc, 0.0))
    root_sum = np.maximum(b + sq, 1e-300)
    rho_in = np.maximum(qn, 0.0) / root_sum
    rho_out = root_sum / a
    f = np.maximum(np.exp(-0.5 * rho_in**2) - np.exp(-0.5 * rho_out**2), 0.0)
    f = np.where(b > 0, f, 0.0)
    p_out = 0.5 * beta * np.sum(ws_out * f, axis=-1) / (2.0 * np.pi)
    return np.clip(np.where(q < 0, p_in, p_out), 0.0, 1.0)


# Components whose smallest standard deviation is at least this fraction of r are
# integrated with the polar rule about c (error < 2e-8 there); narrower ones with the
# whitened ray rule, which does not lose them.
_WIDE_SIGMA_OVER_R = 0.2


def disc_mass(
    mixture: GaussianMixture,
    centers: np.ndarray,
    radius: float,
    n_radial: int = 16,
    n_angular: int = 32,
) -> np.ndarray:
    """Integral of h over the open disc B_r(c) for centers (..., 2) -> (...).

    Each component is integrated by whichever of two rules suits its width:
    - sigma_min >= r/5: the polar product rule about c (:func:`disc_mass_polar`,
      n_radial x n_angular nodes), smooth integrand, error < 2e-8 per unit weight;
    - narrower: polar coordinates about the component's mean in whitened space
      z = L^-1 (p - mu), where the radial integral along each ray is exact
      (exp(-rho^2/2) between the ray's entry and exit of the disc) and only the angle is
      integrated, by Gauss-Legendre after a sine substitution on arcs that end at the
      tangent directions (n_angular nodes per turn).  Error < 1e-3 per unit weight in the
      worst case (a needle-thin component straddling the rim), far smaller elsewhere;
      doubling n_angular cuts it about 30x.
    """
    _check_2d(mixture)
    r = _check_radius(radius)
    if n_radial < 1 or n_angular < 4:
        raise ValueError("need n_radial >= 1 and n_angular >= 4")
    c = _check_centers(centers)
    sigma_min = np.sqrt(np.linalg.eigvalsh(mixture.covs)[:, 0])
    wide = sigma_min >= _WIDE_SIGMA_OVER_R * r
    out = np.zeros(c.shape[:-1])
    if np.any(wide):
        sub = _subset(mixture, wide)
        out = out + disc_mass_polar(sub, c, r, n_radial, n_angular)
    if not np.all(wide):
        sub = _subset(mixture, ~wide)
        flat = c.reshape(-1, 2)
        narrow = np.empty(flat.shape[0])
        step = max(1, _CHUNK_POINTS // (sub.n_components * int(n_angular) * 8))
        for start in range(0, flat.shape[0], step):
            probs = _component_disc_probs(sub, flat[start : start + step], r, int(n_angular))
            narrow[start : start + step] = probs @ sub.weights
        out = out + narrow.reshape(c.shape[:-1])
    return out


def _subset(mixture: GaussianMixture, keep: np.ndarray) -> GaussianMixture:
    return GaussianMixture(mixture.weights[keep], mixture.means[keep], mixture.covs[keep])
