"""A search that plans over the belief beyond the tracking MPC's horizon (issue 19, item 2).

The tracking MPC sees 1.5 s of the predicted belief; a search decides in the first seconds
where the mass will be swept and the rest follows. This planner scores whole candidate
routes, each ``lookahead`` seconds long, by the probability that the target is first seen
along them:

1. **Particles from the belief.** ``particles`` states are drawn from the filter's current
   mixture (its not-seen updates already in it) with the planner's own fixed-seed stream,
   and moved by the target's motion model (3.39) — the same linear model and noise mixture
   as the filter — over the look-ahead (a coordinated-turn target's particles move by the
   model's first four rows and columns, the constant-velocity part).
2. **Candidate routes.** Expanding spirals around the predicted belief's mean, which drifts
   with the belief's mean velocity (a moving datum): lane spacing, turn direction, the
   angle at which the spiral is entered and its initial radius are the parameters. Each
   candidate is *flown* from the UAV's state by a pursuit law within v_max and a_max
   (:func:`pursue`), so a route is scored on the path the double integrator can fly —
   the spiral's first turns at 4 m/s are a 4 m radius, not the 1 m a drawn spiral has.
3. **Score.** P(first detection within the look-ahead) = the share of particles that
   come within the footprint radius r of the flown route at the same sample (the exact
   disc likelihood (3.3), no grid): :func:`detection_probability`.
4. **Receding.** The best route is kept and re-planned every ``replan_period`` (by
   default once per 30 s: until the first detection every look is a not-seen look, known
   along the route, so re-planning adds no information), when it runs out, and after the
   target was in view; the tracking MPC follows its next N points (each stage pulled to
   the route point of the same sample, :meth:`RoutePlanner.reference`).

Pure numpy; deterministic for a given belief and seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavmission.core.mixture import GaussianMixture


def sample_belief(belief: GaussianMixture, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` states drawn from a Gaussian mixture (its first four dimensions).

    Parameters
    ----------
    belief : GaussianMixture
        The belief over [x, y, vx, vy, ...].
    n : int
        Number of draws.
    rng : numpy.random.Generator
        The stream.

    Returns
    -------
    numpy.ndarray
        (n, 4) states [x, y, vx, vy].
    """
    w = np.asarray(belief.weights, float)
    comp = rng.choice(len(w), size=int(n), p=w / w.sum())
    mu = np.asarray(belief.means, float)[:, :4]
    P = np.asarray(belief.covs, float)[:, :4, :4]
    L = np.linalg.cholesky(0.5 * (P + np.swapaxes(P, 1, 2)) + 1e-12 * np.eye(4))
    return mu[comp] + np.einsum("nij,nj->ni", L[comp], rng.standard_normal((int(n), 4)))


def propagate(states: np.ndarray, A: np.ndarray, noise: Any, steps: int,
              rng: np.random.Generator) -> np.ndarray:
    """Positions of particles moved by x⁺ = A x + w, w from the noise mixture (3.39).

    Parameters
    ----------
    states : numpy.ndarray
        (P, 4) states at sample 0.
    A : numpy.ndarray
        (4, 4) A_e (3.41).
    noise : ProcessNoise
        The process-noise mixture (weights, means, covs).
    steps : int
        Samples to move.
    rng : numpy.random.Generator
        The stream.

    Returns
    -------
    numpy.ndarray
        (steps, P, 2): the positions at samples 1..steps.
    """
    x = np.asarray(states, float)[:, :4].copy()
    A = np.asarray(A, float)[:4, :4]
    beta = np.asarray(noise.weights, float)
    beta = beta / beta.sum()
    mean = np.asarray(noise.means, float)[:, :4]
    Lq = np.linalg.cholesky(np.asarray(noise.covs, float)[:, :4, :4] + 1e-12 * np.eye(4))
    out = np.empty((int(steps), len(x), 2))
    for k in range(int(steps)):
        m = rng.choice(len(beta), size=len(x), p=beta) if len(beta) > 1 else np.zeros(
            len(x), int)
        x = x @ A.T + mean[m] + np.einsum("nij,nj->ni", Lq[m], rng.standard_normal(x.shape))
        out[k] = x[:, :2]
    return out


def detection_probability(route: np.ndarray, positions: np.ndarray, radius: float,
                          weights: np.ndarray | None = None) -> np.ndarray:
    """P(the target comes within ``radius`` of the route at some sample), per route.

    Parameters
    ----------
    route : numpy.ndarray
        (R, K, 2) UAV positions of R routes at samples 1..K, or (K, 2) for one.
    positions : numpy.ndarray
        (K', P, 2) particle positions at samples 1..K' (K' ≥ K).
    radius : float
        Footprint radius r (m): the exact disc (3.3).
    weights : numpy.ndarray, optional
        (P,) particle weights (default equal).

    Returns
    -------
    numpy.ndarray
        (R,) probabilities (a float array of shape () for one route).
    """
    route = np.asarray(route, float)
    one = route.ndim == 2
    route = route[None] if one else route
    K = route.shape[1]
    pos = np.asarray(positions, float)[:K]
    P = pos.shape[1]
    w = np.full(P, 1.0 / P) if weights is None else np.asarray(weights, float) / np.sum(
        weights)
    r2 = float(radius) ** 2
    px, py = pos[..., 0].astype(np.float32), pos[..., 1].astype(np.float32)
    out = np.empty(len(route))
    for i, rt in enumerate(route.astype(np.float32)):
        seen = ((px - rt[:, 0:1]) ** 2 + (py - rt[:, 1:2]) ** 2) < r2  # (K, P)
        out[i] = float(w @ seen.any(axis=0))
    return out[0] if one else out


def pursue(state: np.ndarray, reference: np.ndarray, sample_time: float, max_speed: float,
           max_accel: float, lead: int = 5, gain: float = 1.5) -> np.ndarray:
    """Fly reference paths with the double integrator (3.40) within v_max and a_max.

    Pursuit: at sample k the UAV aims at the reference point ``lead`` samples ahead, with
    the velocity that would reach it in ``lead``·Ts/``gain`` (clipped to v_max), and the
    acceleration that reaches that velocity in one sample (clipped to a_max, and to keep
    the speed within v_max).

    Parameters
    ----------
    state : numpy.ndarray
        (4,) UAV state [x, y, vx, vy].
    reference : numpy.ndarray
        (K, 2) reference positions at samples 1..K, or (R, K, 2) for R routes at once.
    sample_time : float
        Ts (s).
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    lead : int
        Samples ahead aimed at.
    gain : float
        Speed-up of the aim (dimensionless).

    Returns
    -------
    numpy.ndarray
        (K, 4) (or (R, K, 4)) flown states at samples 1..K.
    """
    Ts = float(sample_time)
    ref = np.asarray(reference, float)
    one = ref.ndim == 2
    ref = ref[None] if one else ref
    R, n = ref.shape[:2]
    x = np.repeat(np.asarray(state, float)[None, :4], R, 0)
    out = np.empty((R, n, 4))

    def clip(v: np.ndarray, top: float) -> np.ndarray:
        s = np.hypot(v[:, 0], v[:, 1])[:, None]
        return v * np.minimum(1.0, top / np.maximum(s, 1e-12))

    for k in range(n):
        aim = ref[:, min(k + lead, n - 1)]
        v_des = clip(gain * (aim - x[:, :2]) / (lead * Ts), max_speed)
        u = clip((v_des - x[:, 2:]) / Ts, max_accel)
        v = clip(x[:, 2:] + Ts * u, max_speed)
        u = (v - x[:, 2:]) / Ts
        x = np.concatenate([x[:, :2] + Ts * x[:, 2:] + 0.5 * Ts * Ts * u, v], axis=1)
        out[:, k] = x
    return out[0] if one else out


def spiral_reference(start: np.ndarray, centre: np.ndarray, drift: np.ndarray, steps: int,
                     sample_time: float, max_speed: float, max_accel: float, spacing: float,
                     direction: float, entry_angle: float, radius0: float) -> np.ndarray:
    """A drawn route: straight at v_max to a point on an expanding spiral, then the spiral.

    The spiral's centre is ``centre`` + ``drift``·t (the predicted mean drifting with the
    mean velocity); its radius grows by ``spacing`` per turn from ``radius0`` at the
    ``entry_angle``; ``direction`` +1 turns counter-clockwise. Along it the speed relative
    to the centre is min(v_max − ‖drift‖, √(a_max·R)) so each turn is flyable.

    Parameters
    ----------
    start : numpy.ndarray
        (2,) UAV position.
    centre : numpy.ndarray
        (2,) the datum at t = 0.
    drift : numpy.ndarray
        (2,) its velocity (m/s).
    steps : int
        Samples K.
    sample_time : float
        Ts (s).
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    spacing : float
        Radius gained per turn (m).
    direction : float
        +1 counter-clockwise, −1 clockwise.
    entry_angle : float
        Polar angle of the entry point (rad).
    radius0 : float
        Radius at the entry (m).

    Returns
    -------
    numpy.ndarray
        (K, 2) reference positions at samples 1..K.
    """
    Ts, vmax = float(sample_time), float(max_speed)
    c0, vd = np.asarray(centre, float), np.asarray(drift, float)
    pos = np.asarray(start, float)[:2].copy()
    out = np.empty((int(steps), 2))
    b = float(spacing) / (2.0 * np.pi)
    e = np.array([np.cos(entry_angle), np.sin(entry_angle)])
    # Approach: straight at v_max to where the entry point will be.
    k = 0
    while k < steps:
        t = (k + 1) * Ts
        goal = c0 + vd * t + radius0 * e
        d = goal - pos
        nd = float(np.hypot(*d))
        if nd <= vmax * Ts:
            break
        pos = pos + vmax * Ts * d / nd
        out[k] = pos
        k += 1
    theta, R = 0.0, float(radius0)
    rel_max = max(vmax - float(np.hypot(*vd)), 0.25 * vmax)
    while k < steps:
        t = (k + 1) * Ts
        w = min(rel_max, float(np.sqrt(max_accel * max(R, 1e-3))))
        theta += w * Ts / max(R, 0.25 * float(spacing))
        R = float(radius0) + b * theta
        ang = entry_angle + direction * theta
        out[k] = c0 + vd * t + R * np.array([np.cos(ang), np.sin(ang)])
        k += 1
    return out


@dataclass
class RouteSettings:
    """The route search's numbers (``target.search`` of a mission).

    Parameters
    ----------
    lookahead : float
        Length of a candidate route (s).
    replan_period : float
        Time between re-plans while searching (s).
    particles : int
        Particles drawn from the belief per plan.
    spacings : tuple of float
        Lane spacings tried, as multiples of the footprint radius.
    radii : tuple of float
        Initial spiral radii tried, as multiples of the footprint radius.
    angles : int
        Entry angles tried (equally spaced).
    datums : int
        Spiral centres tried: the belief's mean and the heaviest components' means.
    seed : int
        The planner's own stream (the route does not depend on the run's seed).
    """

    lookahead: float = 30.0
    replan_period: float = 30.0
    particles: int = 1000
    spacings: tuple[float, ...] = (1.5, 2.0, 3.0)
    radii: tuple[float, ...] = (0.5, 1.5, 3.0)
    angles: int = 8
    datums: int = 4
    seed: int = 0


@dataclass
class RoutePlan:
    """One planned route.

    Parameters
    ----------
    k0 : int
        Sample at which it was planned (its first point is sample k0 + 1).
    states : numpy.ndarray
        (K, 4) flown states at samples k0+1..k0+K.
    score : float
        Its P(first detection within the look-ahead) on the planner's particles.
    params : dict
        The winning candidate's parameters.
    """

    k0: int
    states: np.ndarray
    score: float
    params: dict = field(default_factory=dict)


class RoutePlanner:
    """Candidate routes over the predicted belief, scored by first-detection probability.

    Parameters
    ----------
    settings : RouteSettings
        The route search's numbers.
    radius : float
        Footprint radius r (m).
    max_speed : float
        v_max (m/s).
    max_accel : float
        a_max (m/s²).
    sample_time : float
        Ts (s).
    target_matrix : numpy.ndarray
        A_e (3.41) (its first four rows and columns are used).
    noise : ProcessNoise
        The target's process noise (3.25).
    """

    def __init__(self, settings: RouteSettings, *, radius: float, max_speed: float,
                 max_accel: float, sample_time: float, target_matrix: np.ndarray,
                 noise: Any) -> None:
        self.settings = settings
        self.radius, self.max_speed = float(radius), float(max_speed)
        self.max_accel, self.Ts = float(max_accel), float(sample_time)
        self.A, self.noise = np.asarray(target_matrix, float), noise
        self.reset()

    def reset(self) -> None:
        """Forget the current route (a new run)."""
        self.plan: RoutePlan | None = None
        self.plans = 0

    def candidates(self, state: np.ndarray, belief: GaussianMixture, steps: int
                   ) -> tuple[list[dict], np.ndarray]:
        """The candidate routes' parameters and their flown states (R, K, 4).

        Parameters
        ----------
        state : numpy.ndarray
            (4,) UAV state.
        belief : GaussianMixture
            The current belief.
        steps : int
            Samples per route.

        Returns
        -------
        tuple
            (list of parameter dicts, (R, K, 4) flown states).
        """
        s = self.settings
        params, refs = [], []
        for c0, vd, label in self.datums(belief):
            for sp in s.spacings:
                for r0 in s.radii:
                    for direction in (1.0, -1.0):
                        for i in range(int(s.angles)):
                            ang = 2.0 * np.pi * i / int(s.angles)
                            refs.append(spiral_reference(
                                state[:2], c0, vd, steps, self.Ts, self.max_speed,
                                self.max_accel, sp * self.radius, direction, ang,
                                r0 * self.radius))
                            params.append({"datum": label, "spacing": sp, "radius0": r0,
                                           "direction": direction, "entry_angle": ang})
        flown = pursue(state, np.array(refs), self.Ts, self.max_speed, self.max_accel)
        return params, flown

    def datums(self, belief: GaussianMixture) -> list[tuple[np.ndarray, np.ndarray, str]]:
        """The spirals' centres: the belief's mean and, for a mixture, the means of its
        ``datums`` − 1 heaviest components (each drifting with its own mean velocity).

        Parameters
        ----------
        belief : GaussianMixture
            The current belief.

        Returns
        -------
        list of tuple
            ((2,) position, (2,) velocity, label) per datum.
        """
        mean = np.asarray(belief.mean(), float)
        out = [(mean[:2], mean[2:4], "mean")]
        extra = int(self.settings.datums) - 1
        if extra > 0 and belief.n_components > 1:
            w = np.asarray(belief.weights, float)
            for i in np.argsort(-w, kind="stable")[:extra]:
                mu = np.asarray(belief.means[i], float)
                out.append((mu[:2], mu[2:4], f"component {int(i)}"))
        return out

    def replan(self, k: int, state: np.ndarray, belief: GaussianMixture) -> RoutePlan:
        """Plan a route from ``state`` on ``belief`` at sample ``k``.

        Parameters
        ----------
        k : int
            Sample index.
        state : numpy.ndarray
            (4,) UAV state.
        belief : GaussianMixture
            The current belief.

        Returns
        -------
        RoutePlan
        """
        s = self.settings
        steps = max(1, int(round(s.lookahead / self.Ts)))
        rng = np.random.default_rng([int(s.seed), int(k)])
        pos = propagate(sample_belief(belief, s.particles, rng), self.A, self.noise, steps,
                        rng)
        x = np.asarray(state, float)[:4]
        params, flown = self.candidates(x, belief, steps)
        score = detection_probability(flown[:, :, :2], pos, self.radius)
        best = int(np.argmax(score))
        self.plan = RoutePlan(int(k), flown[best], float(score[best]), params[best])
        self.plans += 1
        return self.plan

    def reference(self, k: int, state: np.ndarray, belief: GaussianMixture, n: int
                  ) -> np.ndarray:
        """The route's positions at samples k+1..k+n, re-planning when it is due.

        Parameters
        ----------
        k : int
            Sample index.
        state : numpy.ndarray
            (4,) UAV state.
        belief : GaussianMixture
            The current belief (updated at this sample).
        n : int
            Points wanted (the MPC's horizon).

        Returns
        -------
        numpy.ndarray
            (n, 2) positions.
        """
        plan = self.plan
        period = max(1, int(round(self.settings.replan_period / self.Ts)))
        if plan is None or k - plan.k0 >= period or k - plan.k0 + n > len(plan.states):
            plan = self.replan(k, state, belief)
        i = k - plan.k0
        return plan.states[i: i + n, :2]
