"""The target part of a search-and-track run (thesis chapter 3): the true target, the
detections and the Gaussian-mixture Bayes filter.

Per sample: the true target (3.39) is seen when it lies in the footprint B_r (3.3) around
the *true* UAV position, and then measured, y = C_e x^e + v, v ~ N(0, R_v) (3.4); the
filter updates the belief at the *estimated* UAV position (detection (3.17)–(3.18) or the
grid not-seen update (3.33)) and reduces it (Algorithm 1).  After the step the belief is
predicted (3.21) and the target moves.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.gm_filter import GMFilter, ProcessNoise
from uavmission.runner.record import TargetStep

REGION_CONFIDENCE = 0.95


def sample_noise(noise: ProcessNoise, rng: np.random.Generator) -> np.ndarray:
    """One draw of the process-noise mixture (3.25).

    Parameters
    ----------
    noise : ProcessNoise
        The mixture.
    rng : numpy.random.Generator
        The random stream.

    Returns
    -------
    numpy.ndarray
        (4,) a disturbance.
    """
    beta = noise.weights / noise.weights.sum()
    m = int(rng.choice(len(beta), p=beta))
    return rng.multivariate_normal(noise.means[m], noise.covs[m], method="eigh")


def in_hpd_region(belief: GaussianMixture, point: np.ndarray, rng: np.random.Generator,
                  confidence: float = REGION_CONFIDENCE, samples: int = 1000) -> bool:
    """Is ``point`` in the position marginal's highest-density region of ``confidence``?

    The region {p : h(p) ≥ c} with P(h(X) ≥ c) = confidence; c is the (1 − confidence)
    quantile of h at samples X drawn from h (Monte Carlo, seeded).

    Parameters
    ----------
    belief : GaussianMixture
        The belief over [x, y, vx, vy].
    point : numpy.ndarray
        (2,) position.
    rng : numpy.random.Generator
        The region test's own stream.
    confidence : float
        Probability mass of the region.
    samples : int
        Monte Carlo samples.

    Returns
    -------
    bool
    """
    pos = belief.marginal([0, 1])
    counts = rng.multinomial(samples, pos.weights / pos.weights.sum())
    L = np.linalg.cholesky(pos.covs)
    idx = np.repeat(np.arange(pos.n_components), counts)
    z = rng.standard_normal((samples, 2))
    x = pos.means[idx] + np.einsum("nij,nj->ni", L[idx], z)
    level = float(np.quantile(pos.log_pdf(x), 1.0 - confidence))
    return bool(pos.log_pdf(np.asarray(point, float)) >= level)


class TargetScenario:
    """The moving target, its detections and the filter's belief.

    Parameters
    ----------
    truth : numpy.ndarray
        (4,) the target's true initial state.
    A : numpy.ndarray
        (4, 4) the target's motion model (3.41).
    noise : ProcessNoise
        The process-noise mixture (3.25).
    R : numpy.ndarray
        (2, 2) measurement covariance R_v.
    filt : GMFilter
        The Bayes filter.
    prior : GaussianMixture
        The initial belief.
    radius : float
        Footprint radius r (m).
    rng : numpy.random.Generator
        Stream of the target's disturbance and the measurement noise.
    region_rng : numpy.random.Generator
        The region test's own stream (so it cannot change the run).
    timing : bool
        Keep the filter's wall time (False: NaN).
    motion : TargetMotion, optional
        A nonlinear true motion (the coordinated turn, state [x, y, vx, vy, ω]); None: A.
    measurement_rng : numpy.random.Generator, optional
        A stream of its own for the measurement noise, so the target's path does not
        depend on when it was seen (two UAVs on the same seed then chase the same
        target); None: ``rng``'s (the default, a draw after each detection).
    """

    def __init__(self, truth: np.ndarray, A: np.ndarray, noise: ProcessNoise, R: np.ndarray,
                 filt: GMFilter, prior: GaussianMixture, radius: float,
                 rng: np.random.Generator, region_rng: np.random.Generator,
                 timing: bool = True, motion: Any = None,
                 measurement_rng: np.random.Generator | None = None) -> None:
        self.truth = np.asarray(truth, float)
        self.A, self.noise, self.R = A, noise, R
        self.motion = motion
        self.filt = filt
        self.belief = prior
        self.radius = float(radius)
        self.rng, self.region_rng = rng, region_rng
        self.measurement_rng = rng if measurement_rng is None else measurement_rng
        self.timing = timing

    def observe(self, uav: np.ndarray, estimate: np.ndarray) -> TargetStep:
        """Look from ``uav`` (true position decides detection), update at ``estimate``.

        Parameters
        ----------
        uav : numpy.ndarray
            (≥ 2,) true UAV position.
        estimate : numpy.ndarray
            (≥ 2,) estimated UAV position (the filter's footprint).

        Returns
        -------
        TargetStep
        """
        truth = self.truth
        y = None
        if float(np.hypot(*(truth[:2] - uav[:2]))) < self.radius:  # (3.3)
            y = truth[:2] + self.measurement_rng.multivariate_normal(np.zeros(2), self.R)  # (3.4)
        t0 = time.perf_counter()
        self.belief = self.filt.reduce(self.filt.update(self.belief, estimate[:2], y))
        f_ms = 1000.0 * (time.perf_counter() - t0) if self.timing else float("nan")
        return TargetStep(truth[:4].copy(), y, self.belief, f_ms,
                          in_hpd_region(self.belief, truth[:2], self.region_rng))

    def final(self) -> TargetStep:
        """The view at the closing row: the predicted belief, no look taken.

        Returns
        -------
        TargetStep
        """
        return TargetStep(self.truth[:4].copy(), None, self.belief, float("nan"),
                          in_hpd_region(self.belief, self.truth[:2], self.region_rng))

    def advance(self) -> None:
        """Predict the belief (3.21) and move the target (3.39) one sample."""
        self.belief = self.filt.predict(self.belief)
        self.truth = move_truth(self.truth, self.A, self.noise, self.rng, self.motion)


def move_truth(truth: np.ndarray, A: np.ndarray, noise: ProcessNoise,
               rng: np.random.Generator, motion: Any = None) -> np.ndarray:
    """The true target one sample on: A x + w (3.39), or f(x) + w for a nonlinear model.

    Parameters
    ----------
    truth : numpy.ndarray
        (d,) true state.
    A : numpy.ndarray
        (d, d) A_e (3.41).
    noise : ProcessNoise
        The disturbance mixture (3.25) over the same state.
    rng : numpy.random.Generator
        The target's stream.
    motion : TargetMotion, optional
        The nonlinear model (None: A).

    Returns
    -------
    numpy.ndarray
        (d,) the next state.
    """
    nxt = A @ truth if motion is None else motion.step(truth)
    return nxt + sample_noise(noise, rng)
