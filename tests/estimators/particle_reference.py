"""A bootstrap particle filter: the independent reference for the Gaussian-mixture filter.

Used only by tests and benches. It knows nothing of the grid (3.33): the not-seen update is
the exact disc likelihood (3.32) with the detection model of the mission (3.3) — the target
is seen iff ‖φ^e − φ^p‖ < r — so a "not seen" look gives every particle inside the open
footprint disc weight 0 and every other particle the same weight. The prediction draws
x⁺ = A x + w with w from the process-noise mixture (3.25).
"""

from __future__ import annotations

import numpy as np

from uavmission.core.mixture import GaussianMixture


def sample_mixture(mix: GaussianMixture, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` draws from a Gaussian mixture, shape (n, d)."""
    counts = rng.multinomial(n, mix.weights / mix.weights.sum())
    idx = np.repeat(np.arange(mix.n_components), counts)
    L = np.linalg.cholesky(mix.covs)
    x = mix.means[idx] + np.einsum("nij,nj->ni", L[idx], rng.standard_normal((n, mix.dim)))
    return x[rng.permutation(n)]


class ParticleFilter:
    """Bootstrap particle filter over [x, y, vx, vy] with 0/1 not-seen weights.

    The weights are 0 or 1, so after a not-seen look the survivors are an exact, equally
    weighted sample of the posterior: they are all kept, and the dropped particles are
    replaced by copies of survivors drawn uniformly (resampling only what was lost keeps the
    Monte-Carlo noise of a long search at the dropped fraction per step, not the whole
    population's).
    """

    def __init__(self, prior: GaussianMixture, n: int, A: np.ndarray,
                 noise_weights: np.ndarray, noise_means: np.ndarray, noise_covs: np.ndarray,
                 rng: np.random.Generator) -> None:
        self.rng = rng
        self.n = int(n)
        self.x = sample_mixture(prior, self.n, rng)
        self.A = np.asarray(A, float)
        b = np.asarray(noise_weights, float)
        self.beta = b / b.sum()
        self.wbar = np.asarray(noise_means, float)
        # Q may be singular (noise on some states only): a square root by eigh.
        lam, V = np.linalg.eigh(np.asarray(noise_covs, float))
        self.Lq = V * np.sqrt(np.maximum(lam, 0.0))[:, None, :]

    def not_seen(self, sensor: np.ndarray, radius: float) -> float:
        """Condition on "not seen from ``sensor``": drop the particles inside the disc.

        Returns the fraction of particles that were inside (the prior P(seen))."""
        inside = np.sum((self.x[:, :2] - np.asarray(sensor, float)[:2]) ** 2, 1) < radius**2
        keep = np.flatnonzero(~inside)
        refill = self.rng.choice(keep, size=self.n - len(keep), replace=True)
        self.x = self.x[np.concatenate([keep, refill])]
        return float(np.mean(inside))

    def predict(self) -> None:
        """x⁺ = A x + w, w drawn from the noise mixture (3.25)."""
        m = self.rng.choice(len(self.beta), size=self.n, p=self.beta)
        z = self.rng.standard_normal((self.n, self.x.shape[1]))
        self.x = self.x @ self.A.T + self.wbar[m] + np.einsum("nij,nj->ni", self.Lq[m], z)

    def position_mean(self) -> np.ndarray:
        """Mean of the particles' positions, shape (2,)."""
        return self.x[:, :2].mean(axis=0)

    def position_cov(self) -> np.ndarray:
        """Covariance of the particles' positions, shape (2, 2)."""
        return np.cov(self.x[:, :2].T)

    def mass_in_disc(self, centre: np.ndarray, radius: float) -> float:
        """Fraction of the particles inside the disc."""
        d2 = np.sum((self.x[:, :2] - np.asarray(centre, float)[:2]) ** 2, 1)
        return float(np.mean(d2 < radius**2))


def compare(mix: GaussianMixture, pf: ParticleFilter) -> tuple[float, float, float]:
    """Position mean error (m), trace ratio and √det ratio of the mixture's position
    covariance to the particles'."""
    pos = mix.marginal([0, 1])
    m, P = pos.mean(), pos.covariance()
    Q = pf.position_cov()
    err = float(np.linalg.norm(m - pf.position_mean()))
    return err, float(np.trace(P) / np.trace(Q)), float(np.sqrt(np.linalg.det(P)
                                                               / np.linalg.det(Q)))
