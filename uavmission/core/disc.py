"""Integral of a 2-D Gaussian mixture over a disc (the sensor footprint (2.3)).

``disc_mass_small`` is the small-footprint approximation (2.16) used inside the MPC cost;
``disc_mass`` is an accurate quadrature for evaluation and tests, robust to components
much narrower than the disc; ``disc_mass_polar`` is the plain polar product rule about c.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import ndtr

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
    r"""Small-footprint approximation of the map mass in a footprint, π r² h(c) (2.16).

    .. math::

        \int_{\mathcal{B}_r(\mathbf{c})} h(\mathbf{p}) \, d\mathbf{p} \approx \pi r^2 h(\mathbf{c})

    Its relative error is O((r/σ)²): for a centred isotropic component it is
    (r²/2σ²) / (1 − exp(−r²/2σ²)) − 1 ≈ r²/(4σ²).

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    centers : numpy.ndarray
        Footprint centres c, shape (..., 2), m.
    radius : float
        Footprint radius r (m), > 0.

    Returns
    -------
    numpy.ndarray
        π r² h(c), shape (...).

    Raises
    ------
    ValueError
        For a mixture that is not 2-D or a radius that is not positive and finite.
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
    r"""Integral of h over the disc B_r(c) (2.3) by a polar product rule centred on c.

    .. math::

        \int_{\mathcal{B}_r(\mathbf{c})} h(\mathbf{p}) \, d\mathbf{p}
        = r^2 \int_0^{2\pi} \int_0^1 h(\mathbf{c} + r\rho [\cos\theta, \sin\theta]^\top)
          \, \rho \, d\rho \, d\theta

    Gauss-Legendre in ρ (``n_radial`` nodes) times the periodic trapezoid rule in θ
    (``n_angular`` nodes).  Exponentially accurate when every component is wide against the
    disc (σ ≳ r/3), but it misses most of a component much narrower than the disc (σ = r/30
    can lose 50 %): use :func:`disc_mass` unless you need this exact rule.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    centers : numpy.ndarray
        Footprint centres c, shape (..., 2), m.
    radius : float
        Footprint radius r (m), > 0.
    n_radial : int, optional
        Gauss-Legendre nodes in ρ (≥ 1, default 16).
    n_angular : int, optional
        Trapezoid nodes in θ (≥ 3, default 32).

    Returns
    -------
    numpy.ndarray
        The mass in each disc, shape (...).

    Raises
    ------
    ValueError
        For a mixture that is not 2-D, a bad radius, too few nodes or non-finite centres.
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


# Narrow-component rule: Gauss-Legendre nodes per sub-interval, how far along the major
# axis the Gaussian is integrated (in sigma), and the grading of sub-intervals about the
# points where the rim crosses the component's major axis (in layer widths).
_CHORD_NODES = 8
_CHORD_SPAN = 8.0
_CHORD_GRADES = (1.0, 5.0, 25.0)


def _chord_disc_probs(mixture: GaussianMixture, c: np.ndarray, r: float) -> np.ndarray:
    """P(X_m in B_r(c_k)) for centres (K, 2) and components m, (K, M), any width.

    In the component's principal frame X = (u, v) ~ N(0, diag(s_maj^2, s_min^2)) and the
    disc (centre (cu, cv)) is still a disc, so
        P = int N(u; s_maj) [Phi((cv + h(u)) / s_min) - Phi((cv - h(u)) / s_min)] du
    with the inner integral exact.  With u = cu + r sin(phi), h = r cos(phi) the chord
    ends' square-root behaviour disappears; phi is then integrated by Gauss-Legendre on
    sub-intervals split where the Gaussian lives (0, +-2.5 s_maj, +-8 s_maj) and graded
    about the angles where the rim meets the axis v = 0 (the inner Phi steps there over
    a width ~ s_min / (r sin phi*)).  Error < 2e-5 per unit weight on needles down to
    s_min = r/1000 in any pose, < 4e-7 on isotropic components.
    """
    lam, vec = np.linalg.eigh(mixture.covs)  # ascending: column 0 minor, 1 major
    s_min = np.sqrt(lam[:, 0])[None, :]
    s_maj = np.sqrt(lam[:, 1])[None, :]
    delta = c[:, None, :] - mixture.means[None, :, :]  # (K, M, 2)
    cu = np.einsum("mi,kmi->km", vec[:, :, 1], delta)
    cv = np.einsum("mi,kmi->km", vec[:, :, 0], delta)

    def phi_at(u: np.ndarray) -> np.ndarray:
        return np.arcsin(np.clip((u - cu) / r, -1.0, 1.0))

    lo, hi = phi_at(-_CHORD_SPAN * s_maj), phi_at(_CHORD_SPAN * s_maj)
    crossing = np.arccos(np.clip(np.abs(cv) / r, 0.0, 1.0))
    # Layer width in phi: s_min / (r sin phi*), or sqrt(2 s_min / r) where the rim is
    # tangent to the axis (phi* = 0).
    layer = np.minimum(s_min / (r * np.maximum(np.sin(crossing), 1e-12)), np.sqrt(2.0 * s_min / r))
    cuts = [lo, hi, -crossing, crossing]
    cuts += [phi_at(k * s_maj) for k in (-2.5, 0.0, 2.5)]
    for grade in _CHORD_GRADES:
        for sign in (-1.0, 1.0):
            cuts += [crossing + sign * grade * layer, -crossing + sign * grade * layer]
    edges = np.sort(np.clip(np.stack(cuts, axis=-1), lo[..., None], hi[..., None]), axis=-1)
    x, w = np.polynomial.legendre.leggauss(_CHORD_NODES)
    left, right = edges[..., :-1, None], edges[..., 1:, None]  # (K, M, S, 1)
    half = 0.5 * (right - left)
    phi = 0.5 * (left + right) + half * x  # (K, M, S, n)
    h = r * np.cos(phi)
    u = cu[..., None, None] + r * np.sin(phi)
    smaj = s_maj[..., None, None]
    smin = s_min[..., None, None]
    dens = np.exp(-0.5 * (u / smaj) ** 2) / (smaj * np.sqrt(2.0 * np.pi))
    upper = (cv[..., None, None] + h) / smin
    lower = (cv[..., None, None] - h) / smin
    # Phi(upper) - Phi(lower) without cancellation when both are near 1.
    inner = np.where(lower > 0, ndtr(-lower) - ndtr(-upper), ndtr(upper) - ndtr(lower))
    total = np.sum(half * (w * h * dens * inner), axis=(-2, -1))
    return np.clip(total, 0.0, 1.0)


# Components whose smallest standard deviation is at least this fraction of r are
# integrated with the polar rule about c (error < 2e-8 there); narrower ones with the
# chord rule, which does not lose them.
_WIDE_SIGMA_OVER_R = 0.2


def disc_mass(
    mixture: GaussianMixture,
    centers: np.ndarray,
    radius: float,
    n_radial: int = 16,
    n_angular: int = 32,
) -> np.ndarray:
    r"""Integral of h over the open disc B_r(c) (2.3), accurate for components of any width.

    .. math::

        \int_{\mathcal{B}_r(\mathbf{c})} h(\mathbf{p}) \, d\mathbf{p}
        = \sum_{m=1}^{M} w_m \, P\!\left(\mathbf{X}_m \in \mathcal{B}_r(\mathbf{c})\right),
        \quad \mathbf{X}_m \sim \mathcal{N}(\boldsymbol{\mu}_m, \boldsymbol{\Sigma}_m)

    Each component is integrated by whichever of two rules suits its width:

    - σ_min ≥ r/5: the polar product rule about c (:func:`disc_mass_polar`,
      ``n_radial`` × ``n_angular`` nodes), smooth integrand, error < 2e-8 per unit weight;
    - narrower (down to needles and near-points): a chord rule exact across the component's
      minor axis, error < 2e-5 per unit weight in any pose, including astride the rim.

    Parameters
    ----------
    mixture : GaussianMixture
        The 2-D map h (2.1).
    centers : numpy.ndarray
        Footprint centres c, shape (..., 2), m.
    radius : float
        Footprint radius r (m), > 0.
    n_radial : int, optional
        Radial nodes of the polar rule (≥ 1, default 16).
    n_angular : int, optional
        Angular nodes of the polar rule (≥ 3, default 32).

    Returns
    -------
    numpy.ndarray
        The mass in each disc, shape (...).

    Raises
    ------
    ValueError
        For a mixture that is not 2-D, a bad radius, too few nodes or non-finite centres.
    """
    _check_2d(mixture)
    r = _check_radius(radius)
    if n_radial < 1 or n_angular < 3:
        raise ValueError("need n_radial >= 1 and n_angular >= 3")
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
        nodes = 2 * (3 + 4 * len(_CHORD_GRADES)) * _CHORD_NODES
        step = max(1, _CHUNK_POINTS // (sub.n_components * nodes))
        for start in range(0, flat.shape[0], step):
            probs = _chord_disc_probs(sub, flat[start : start + step], r)
            narrow[start : start + step] = probs @ sub.weights
        out = out + narrow.reshape(c.shape[:-1])
    return out


def _subset(mixture: GaussianMixture, keep: np.ndarray) -> GaussianMixture:
    return GaussianMixture(mixture.weights[keep], mixture.means[keep], mixture.covs[keep])
