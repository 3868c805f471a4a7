"""Means with 95 % confidence intervals, over cells and over paired differences.

The interval is Student's t on the cell values, mean ± t(0.975, n − 1) · s / √n with the
sample standard deviation s: the seeds and starts of a group are independent
replications, and t is exact for normal values and close for the bounded, unimodal
figures here (coverage, times) at n ≥ 5.  Paired differences use the same interval on the
per-pair differences (the paired t interval).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95


@dataclass(frozen=True)
class MeanCI:
    """Mean of ``n`` finite values and its 95 % t interval (``lo = hi = mean`` for n = 1).

    Parameters
    ----------
    n : int
        Number of finite values.
    mean : float
        Their mean (nan for n = 0).
    lo, hi : float
        The interval's ends.
    """

    n: int
    mean: float
    lo: float
    hi: float

    @property
    def half_width(self) -> float:
        """Half the interval's width (the ± of mean ± half_width)."""
        return (self.hi - self.lo) / 2


def mean_ci(values: Sequence[float | None], level: float = LEVEL) -> MeanCI:
    """The mean of the finite entries of ``values`` with its ``level`` t interval.

    Parameters
    ----------
    values
        Cell values; None and nan (a figure a cell does not have) are left out.
    level
        Confidence level of the two-sided interval.

    Returns
    -------
    MeanCI
        ``n = 0`` and nan entries when no value is finite.
    """
    x = np.array([float(v) for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return MeanCI(0, math.nan, math.nan, math.nan)
    mean = float(np.mean(x))
    if n == 1:
        return MeanCI(1, mean, mean, mean)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
    return MeanCI(n, mean, mean - half, mean + half)


def paired_ci(a: Sequence[float | None], b: Sequence[float | None],
              level: float = LEVEL) -> MeanCI:
    """Mean of ``a[i] − b[i]`` over the pairs where both are finite, with its t interval.

    Parameters
    ----------
    a, b : sequence of float or None
        The paired values (same length); a pair with None or nan is left out.
    level : float
        Confidence level of the two-sided interval.

    Returns
    -------
    MeanCI
        The paired t interval of the differences.
    """
    diffs = []
    for x, y in zip(a, b, strict=True):
        if x is None or y is None:
            continue
        d = float(x) - float(y)
        if math.isfinite(d):
            diffs.append(d)
    return mean_ci(diffs, level)
