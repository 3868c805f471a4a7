"""Overlap of two equal footprints: exact lens area (2.17) and the smooth surrogate (2.18)."""

from __future__ import annotations

import numpy as np


def _distance(c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    diff = np.asarray(c1, dtype=float) - np.asarray(c2, dtype=float)
    if diff.ndim == 0 or diff.shape[-1] != 2:
        raise ValueError("centres must have shape (..., 2)")
    return np.sqrt(np.sum(diff * diff, axis=-1))


def circle_overlap_area(c1: np.ndarray, c2: np.ndarray, radius: float) -> np.ndarray:
    r"""Area of the intersection of two discs of equal radius r (the lens area (2.17)).

    .. math::

        a(\mathbf{c}_1, \mathbf{c}_2) = 2r^2 \arccos\frac{d}{2r} - d\sqrt{r^2 - d^2/4}
        \quad (d = \|\mathbf{c}_1 - \mathbf{c}_2\| \le 2r), \qquad 0 \text{ otherwise}

    The thesis prints √(r² − d²); the lens area needs (d/2)√(4r² − d²), as here.

    Parameters
    ----------
    c1, c2 : numpy.ndarray
        Disc centres, shape (..., 2), broadcast against each other (m).
    radius : float
        The discs' radius r (m), > 0.

    Returns
    -------
    numpy.ndarray
        The overlap area (m²), shape of the broadcast (...).

    Raises
    ------
    ValueError
        For a radius that is not positive or centres whose last axis is not 2.
    """
    r = float(radius)
    if not r > 0:
        raise ValueError("radius must be positive")
    d = _distance(c1, c2)
    x = np.clip(d / (2.0 * r), 0.0, 1.0)
    area = 2.0 * r * r * np.arccos(x) - d * np.sqrt(np.maximum(r * r - 0.25 * d * d, 0.0))
    return np.where(d >= 2.0 * r, 0.0, np.maximum(area, 0.0))


def overlap_penalty(c1: np.ndarray, c2: np.ndarray, radius: float, gamma: float) -> np.ndarray:
    r"""Exponential surrogate of the footprint overlap (2.18).

    .. math::

        p(\mathbf{c}_1, \mathbf{c}_2) = \exp\left\{\gamma\left((2r)^2
        - \|\mathbf{c}_1 - \mathbf{c}_2\|^2\right)\right\} - 1

    It is 0 exactly when the discs touch (d = 2r), positive and growing quickly as they
    overlap (max exp(4γr²) − 1 at d = 0) and negative, tending to −1, beyond 2r: the −1 is a
    constant that does not change the optimiser's argmin but makes p(2r) = 0.

    Parameters
    ----------
    c1, c2 : numpy.ndarray
        Footprint centres, shape (..., 2), broadcast against each other (m).
    radius : float
        Footprint radius r (m).
    gamma : float
        The penalty's steepness γ (1/m²).

    Returns
    -------
    numpy.ndarray
        p(c1, c2), shape of the broadcast (...).
    """
    r = float(radius)
    d = _distance(c1, c2)
    return np.expm1(float(gamma) * ((2.0 * r) ** 2 - d * d))
