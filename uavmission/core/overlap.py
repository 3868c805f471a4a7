"""Overlap of two equal footprints: exact lens area (2.17) and the smooth surrogate (2.18)."""

from __future__ import annotations

import numpy as np


def _distance(c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    diff = np.asarray(c1, dtype=float) - np.asarray(c2, dtype=float)
    if diff.ndim == 0 or diff.shape[-1] != 2:
        raise ValueError("centres must have shape (..., 2)")
    return np.sqrt(np.sum(diff * diff, axis=-1))


def circle_overlap_area(c1: np.ndarray, c2: np.ndarray, radius: float) -> np.ndarray:
    """Area of the intersection of two discs of equal radius r, broadcast over (..., 2).

    (2.17): a = 2 r^2 acos(d / 2r) - d sqrt(r^2 - d^2/4) for d <= 2r, else 0.
    (The thesis prints sqrt(r^2 - d^2); the lens area needs (d/2) sqrt(4 r^2 - d^2).)
    """
    r = float(radius)
    if not r > 0:
        raise ValueError("radius must be positive")
    d = _distance(c1, c2)
    x = np.clip(d / (2.0 * r), 0.0, 1.0)
    area = 2.0 * r * r * np.arccos(x) - d * np.sqrt(np.maximum(r * r - 0.25 * d * d, 0.0))
    return np.where(d >= 2.0 * r, 0.0, np.maximum(area, 0.0))


def overlap_penalty(c1: np.ndarray, c2: np.ndarray, radius: float, gamma: float) -> np.ndarray:
    """Exponential surrogate of the overlap (2.18): exp(gamma((2r)^2 - |c1 - c2|^2)) - 1.

    It is 0 exactly when the discs touch (d = 2r), positive and growing quickly as they
    overlap (max exp(4 gamma r^2) - 1 at d = 0) and negative, tending to -1, beyond 2r:
    the -1 is a constant that does not change the optimiser's argmin but makes p(2r) = 0.
    """
    r = float(radius)
    d = _distance(c1, c2)
    return np.expm1(float(gamma) * ((2.0 * r) ** 2 - d * d))
