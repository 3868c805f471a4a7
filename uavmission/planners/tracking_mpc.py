"""Tracking MPC (3.43): fly where the target's predicted position density is high.

Objective (3.38): J = Σ_{j=1..N} p(φ^e_{k+j} | Y_k) evaluated at the predicted UAV
positions φ_j (j = 0 is a constant and left out). The belief is propagated over the
horizon *outside* the NLP — prediction (3.21) and, when it has more components than the
NLP has slots, a Runnalls reduction (Algorithm 1) to K — and enters as parameters in
K fixed-size slots per stage (unused slots get weight 0), so the solver is built once.

Scaling: IPOPT maximises log J, computed as a log-sum-exp over every (stage, slot) term
log w + log N(φ_j; μ, Σ). log is monotone, so the maximiser is the thesis' (3.38); far
from the belief the density underflows to 0 and has no gradient, but its log is ≈ −½ the
least Mahalanobis distance — a smooth pull toward the belief from anywhere.

Option ``objective="disc"`` (3.37): the probability inside the footprint B_r(φ_j),
approximated in closed form by π r² N(φ_j; μ, Σ + (r²/4) I) (the Gaussian convolved with
the footprint's own second moment, r²/4 per axis; exact for wide components). It only
changes the parameters, not the NLP.

Option ``objective="auto"`` (beyond the thesis, the default of the mission section): "disc"
while the target is not in view — the reward is the chance of detecting it — and, while it
is, (3.37) again but in its edge form for a belief narrower than the footprint
(``edge_parameters``): the mean over stages of log P_j(target in the footprint), flat
inside the footprint and steep at its edge, plus a small effort term. Every stage must keep
the target in view, and the UAV does not chase the measurement noise (the density's sharp
peak did: full-authority corrections that overshot a slow target into an orbit). No
beyond-horizon guidance or attractor in view: nothing is lost. "auto-density" is the
earlier pairing ("disc" searching, "stagewise" in view). Two NLPs are built; the step
picks one.

In-view smoothing (beyond the thesis; ``tracking_smoothing``, ``tracking_centring``,
``tracking_velocity``, all off by default): the edge form is flat inside the footprint, so
a plan re-made on each noisy belief follows every measurement with full-authority changes
(Δu RMS ≈ 2 m/s² per sample on the thesis' examples). In view only, three terms make it
a damped tracker: ρ_c Σ w_j‖φ_j − μ̄_j‖²/N and ρ_v Σ w_j‖v_j − ν̄_j‖²/N toward the stages'
belief means and predicted mean velocities (the last stage weighing 1 + N for the cost
beyond the horizon), and ρ_T Σ‖u_j − u_{j−1}‖²/N from the last command, gated off when the
shifted previous plan brings a stage near the footprint's edge (the braking after a
detection is not smoothed). The search's NLP is unchanged.

Option ``objective="stagewise"`` (beyond the thesis): maximise the mean over stages of
log p_j(φ_j), so every predicted position must stay on the belief, not only the best one;
better conditioned when tracking (same slots; the NLP differs only in where the
log-sum-exp is taken).

Beyond-horizon guidance (beyond the thesis; the coverage MPC's fix for the same myopia):
with a 1.5 s horizon, (3.38) sees nothing once the belief has spread or the UAV is away
from the mass. Two extra terms, both parameters of the one NLP: (i) the horizon's last
belief, reduced to ``guidance_slots`` and convolved with N(0, σ_s² I) (closed form: add
σ_s² I to each covariance), is rewarded at φ_N inside the same log-sum-exp with weight
``guidance_weight``·N; (ii) while the density at the UAV is below ``attractor_level``,
``attractor_gain``·√(‖φ_N − a‖² + 1) pulls φ_N toward a, the component mean where that
smoothed density is largest (belief only — never the truth). Gain 0 / weight 0 turn
them off.

Inner-loop lag (beyond the thesis; ``inner_loop_lag`` τ, off by default, the quadrotor's
only): a multirotor realises a commanded acceleration only after its attitude loop has
tilted it, so the bang-bang plans of (3.40), re-made every sample, are not what it flies
(example 1, seed 2: ≈ 70 % of the planned first acceleration where it exceeds 3.5 m/s²). With τ > 0
the prediction is the double integrator behind ȧ = (u − a)/τ
(``core.discretise.lagged_double_integrator``), a_k carried from sample to sample (the
first command through the lag) and given to the NLP as a parameter: the planned
acceleration is continuous, and the step's control is the first sample's mean realised
acceleration (what the reference feeds forward). Same decision variables and rows.

Limits, warm start and fallback as the coverage MPC: ‖v_j‖² ≤ v_max², ‖u_j‖² ≤ a_max²;
the previous solution shifted (1.4)–(1.5), primal and multipliers; a failed solve uses the
shifted plan if still feasible, else brakes (``coverage_mpc.braking_control``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.special import logsumexp

from uavmission.core.discretise import double_integrator, lagged_double_integrator
from uavmission.core.mixture import GaussianMixture
from uavmission.errors import RunError
from uavmission.estimators.gm_filter import ProcessNoise, predict_linear_arrays
from uavmission.estimators.reduction import runnalls_reduce
from uavmission.planners._nlp_call import BufferedSolver
from uavmission.planners.base import StepResult
from uavmission.planners.limits import braking_control, project_control

_IPOPT_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
# objective -> ((slot parameters, NLP form) while searching, (...) while the target is in
# view): the slots are (3.38) "density" or (3.37) "disc"; the NLP maximises the log of the
# stage sum ("sum") or the mean of the per-stage logs ("stagewise").
_MODES = {
    "density": (("density", "sum"), ("density", "sum")),
    "disc": (("disc", "sum"), ("disc", "sum")),
    "stagewise": (("density", "stagewise"), ("density", "stagewise")),
    "auto": (("disc", "sum"), ("edge", "edge")),
    "auto-density": (("disc", "sum"), ("density", "stagewise")),
}
# 1.702·z: the logistic that matches the standard normal CDF to within 0.01 (Bowling 2009).
_LOGISTIC_PROBIT = 1.702
_EDGE_MIN_SIGMA = 0.02  # m: floor of the edge scale, so a fresh fix does not make a cliff
_LOG_ZERO = -1.0e4  # log-weight of an unused slot: exp underflows to exactly 0
_PER_SLOT = 7  # log w, μx, μy, Λxx, Λxy, Λyy, log-normaliser
_ROWS = 6  # constraint rows per stage: dynamics (4), speed, accel
_TERMINAL = 1.0  # the in-view centring's last stage weighs 1 + _TERMINAL·N stages
_SMOOTH = 3  # u_{−1} (x, y) and ρ_Δ of the control-change penalty, before the attractor


@dataclass(frozen=True)
class TrackingProblem:
    """Everything the tracking MPC needs, in SI units."""

    radius: float  # footprint radius r (m)
    max_speed: float  # v_max (m/s)
    max_accel: float  # a_max (m/s²)
    sample_time: float  # Ts (s)
    horizon: int  # N
    target_matrix: np.ndarray  # (4, 4) target model A_e (3.41)
    noise: ProcessNoise  # target process noise (3.25)
    slots: int = 20  # K components per stage in the NLP
    objective: str = "density"  # "density" (3.38), "disc" (3.37), "auto" or "stagewise"
    # Beyond-horizon guidance (the coverage MPC's fix for the same myopia, docs/formulation.md):
    # the horizon's last belief, reduced to ``guidance_slots`` and smoothed by σ_s² I, is
    # also rewarded at φ_N with weight ``guidance_weight``·N (0 switches it off), and the
    # terminal position is pulled toward the smoothed belief's best mode with gain
    # ``attractor_gain`` (per metre, 0 = off) while the in-horizon density is small.
    guidance_weight: float = 0.0
    guidance_sigma: float = 6.0  # σ_s (m)
    guidance_slots: int = 8
    attractor_gain: float = 0.0
    attractor_level: float = 1.0  # density at the UAV below which the pull acts (1/m²)
    effort_weight: float = 1e-3  # ρ of ρ Σ‖u_j‖²/N in the "edge" form ((m/s²)⁻², per stage)
    # κ_v: while searching a detection at speed v counts exp(−κ_v v²/v_max²) (braking from
    # v takes v²/(2 a_max) > r beyond 2.8 m/s at the thesis' limits: the target is lost).
    detection_speed_penalty: float = 0.0
    # ρ_Δ of ρ_Δ Σ_j ‖u_j − u_{j−1}‖²/N (u_{−1} the last command; (m/s²)⁻², per stage):
    # a penalty on control changes against bang-bang chatter (beyond the thesis); 0 = off
    # (the NLP is then built without it).
    control_change_weight: float = 0.0
    # ρ_T of the in-view smoothing: the same penalty, but only in the "edge" form (target in
    # view) and gated by the shifted previous plan's worst per-stage footprint probability
    # P_min: full weight when P_min ≥ ``smoothing_gate[1]``, none when it is ≤
    # ``smoothing_gate[0]`` (linear between), so the MPC brakes hard when the target nears
    # the edge and is smooth while it is safely inside; 0 = off (beyond the thesis).
    tracking_smoothing: float = 0.0
    smoothing_gate: tuple[float, float] = (0.8, 0.95)
    # ρ_c of ρ_c Σ_j w_j‖φ_j − μ̄_j‖²/N in the "edge" form, μ̄_j the stage's belief mean,
    # w_N = 1 + N ((m²)⁻¹, per stage): with the smoothing, the plan does not drift to the edge.
    tracking_centring: float = 0.0
    tracking_velocity: float = 0.0  # ρ_v of ρ_v Σ_j ‖v_j − ν̄_j‖²/N ((m/s)⁻², per stage)
    # A nonlinear target model for the horizon's prediction (3.28)–(3.29) (the coordinated
    # turn, :class:`uavmission.estimators.motion.TargetMotion`); None: A_e (3.21).
    motion: Any = None
    # The route search (``target.search.planner: route``): a
    # :class:`~uavmission.planners.search_route.RouteSettings`; None: the MPC's own search.
    search: Any = None
    search_tolerance: float = 0.25  # m: edge radius of the route's points while following
    # τ of the inner loop's lag (s, beyond the thesis): the prediction is the double
    # integrator behind ȧ = (u − a)/τ, the realised acceleration a a state carried from
    # sample to sample (the plan's acceleration is continuous, as a multirotor's attitude
    # loop makes it); 0 = off, the double integrator (3.40) exactly.
    inner_loop_lag: float = 0.0
    tol: float = 1e-6
    max_iter: int = 100
    first_max_iter: int = 500

    @classmethod
    def from_settings(cls, mpc: Any, *, radius: float, max_speed: float, max_accel: float,
                      sample_time: float, horizon: int, target_matrix: np.ndarray,
                      noise: ProcessNoise, motion: Any = None,
                      search: Any = None, inner_loop_lag: float = 0.0) -> TrackingProblem:
        """The problem from a mission's ``target.mpc`` section and the UAV's numbers.

        Parameters
        ----------
        mpc : uavmission.config.target.TrackingMPC
            The mission's ``target.mpc`` section.
        radius : float
            Footprint radius r (m).
        max_speed : float
            v_max (m/s).
        max_accel : float
            a_max (m/s²).
        sample_time : float
            Ts (s).
        horizon : int
            N.
        target_matrix : numpy.ndarray
            (4, 4) A_e (3.41).
        noise : ProcessNoise
            The target's process noise (3.25).
        motion : TargetMotion, optional
            A nonlinear target model (the coordinated turn); None: ``target_matrix``.
        search : uavmission.config.target.Search, optional
            The mission's ``target.search`` section; ``planner: route`` makes the MPC
            follow the route search while the target is not in view.
        inner_loop_lag : float
            τ of the inner loop's lag (s); 0: the double integrator. The caller decides
            whether the flown vehicle has one (``target.mpc.inner_loop_lag`` is applied
            on the quadrotor only).

        Returns
        -------
        TrackingProblem
        """
        route = None
        tolerance = 0.25
        if search is not None and search.planner == "route":
            from uavmission.planners.search_route import RouteSettings

            route = RouteSettings(
                lookahead=float(search.lookahead), replan_period=float(search.replan_period),
                particles=int(search.particles), spacings=tuple(search.spacings),
                radii=tuple(search.radii), angles=int(search.angles),
                datums=int(search.datums), seed=int(search.seed))
            tolerance = float(search.tolerance)
        return cls(radius=float(radius), max_speed=float(max_speed),
                   max_accel=float(max_accel), sample_time=float(sample_time),
                   horizon=int(horizon), target_matrix=target_matrix, noise=noise,
                   slots=int(mpc.components), objective=mpc.objective,
                   guidance_weight=float(mpc.guidance_weight),
                   guidance_sigma=float(mpc.guidance_sigma),
                   attractor_gain=float(mpc.attractor_gain), attractor_level=1.0,
                   effort_weight=float(mpc.effort_weight),
                   detection_speed_penalty=float(mpc.detection_speed_penalty),
                   control_change_weight=float(getattr(mpc, "control_change_weight", 0.0)),
                   tracking_smoothing=float(getattr(mpc, "tracking_smoothing", 0.0)),
                   smoothing_gate=tuple(getattr(mpc, "smoothing_gate", (0.8, 0.95))),
                   tracking_centring=float(getattr(mpc, "tracking_centring", 0.0)),
                   tracking_velocity=float(getattr(mpc, "tracking_velocity", 0.0)),
                   motion=motion, search=route, search_tolerance=tolerance,
                   inner_loop_lag=float(inner_loop_lag))


@dataclass
class _Solution:
    w: np.ndarray
    lam_g: np.ndarray
    k: int


def horizon_beliefs(belief: GaussianMixture, A: np.ndarray, noise: ProcessNoise, n: int,
                    slots: int, motion: Any = None
                    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Position marginals of p(x_{k+j} | Y_k), j = 1..N, each with at most ``slots`` parts.

    Each stage predicts the (reduced) previous one (3.21) and reduces it to ``slots``
    components by Runnalls (threshold 0: only the hard limit), so a multi-component noise
    (M → M·K per step) stays tractable over the horizon (the thesis' open problem, 4.2).
    ``motion``: a nonlinear model predicted by its linearisation (3.28)–(3.29).
    """
    w, mu, P = belief.weights, belief.means, belief.covs
    out = []
    for _ in range(n):
        pred = (predict_linear_arrays(w, mu, P, A, noise) if motion is None
                else motion.predict_arrays(w, mu, P, noise))
        w, mu, P = _limit(*pred, slots)
        out.append((w / w.sum(), mu[:, :2].copy(), P[:, :2, :2].copy()))
    return out


def _limit(w: np.ndarray, mu: np.ndarray, P: np.ndarray, slots: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if len(w) <= slots:
        return w, mu, P
    return tuple(runnalls_reduce(w, mu, P, max_components=slots, threshold=0.0))


def _blank_slots(n: int, slots: int) -> np.ndarray:
    """(n, K, 7) unused slots: weight exp(−10⁴) = 0 and a harmless unit precision."""
    out = np.zeros((n, slots, _PER_SLOT))
    out[:, :, 0] = _LOG_ZERO
    out[:, :, 3] = out[:, :, 5] = 1.0
    return out


def slot_parameters(stages: list[tuple[np.ndarray, np.ndarray, np.ndarray]], slots: int,
                    objective: str, radius: float) -> np.ndarray:
    """(N, K, 7) slot parameters [log w, μ, Λ (xx, xy, yy), log-normaliser] per stage."""
    out = _blank_slots(len(stages), slots)
    for j, (w, mu, P) in enumerate(stages):
        cov = P
        logw = np.log(np.maximum(w, 1e-300))
        if objective == "disc":
            # (3.37) ≈ π r² N(φ; μ, Σ + r²/4 I): convolve with the disc's second moment.
            cov = P + (radius * radius / 4.0) * np.eye(2)
            logw = logw + math.log(math.pi * radius * radius)
        m = len(w)
        inv = np.linalg.inv(cov)
        _, logdet = np.linalg.slogdet(cov)
        out[j, :m, 0] = logw
        out[j, :m, 1:3] = mu
        out[j, :m, 3] = inv[:, 0, 0]
        out[j, :m, 4] = inv[:, 0, 1]
        out[j, :m, 5] = inv[:, 1, 1]
        out[j, :m, 6] = -math.log(2.0 * math.pi) - 0.5 * logdet
    return out


def edge_parameters(stages: list[tuple[np.ndarray, np.ndarray, np.ndarray]], slots: int,
                    radius: float) -> np.ndarray:
    """(N, K, 7) slots [log w, μ, 1/s, r, 0, 0] of the footprint probability, edge form.

    For a component narrower than the footprint, P(‖X − φ‖ ≤ r) with X ~ N(μ, Σ) is, to
    first order in σ/r, Φ((r − d)/σ), d = ‖φ − μ‖ (the footprint's edge is locally
    straight); Φ(z) ≈ logistic(1.702 z), and d − r ≈ (d² − r²)/(2r) near the edge, so
    log P ≈ −softplus((d² − r²)/(2 r s)), s = σ/1.702, σ the component's largest standard
    deviation (d², not d: no square root to make the NLP singular above the target).
    Unlike a Gaussian it is flat inside the footprint — the UAV does not chase the
    measurement noise — and pulls hard near the edge and beyond: the footprint
    probability (3.37) for the tight belief of a target in view.
    """
    out = _blank_slots(len(stages), slots)
    out[:, :, 4] = radius
    for j, (w, mu, P) in enumerate(stages):
        m = len(w)
        sigma = np.sqrt(np.maximum(np.linalg.eigvalsh(P)[:, -1], 0.0))
        s = np.maximum(sigma, _EDGE_MIN_SIGMA) / _LOGISTIC_PROBIT
        out[j, :m, 0] = np.log(np.maximum(w, 1e-300))
        out[j, :m, 1:3] = mu
        out[j, :m, 3] = 1.0 / s
    return out


def route_parameters(points: np.ndarray, slots: int, tolerance: float) -> np.ndarray:
    """(N, K, 7) edge slots that keep stage j within ``tolerance`` of route point j.

    One slot per stage, the route's point as its mean, the edge radius ``tolerance`` and
    the edge scale ``tolerance``/4: inside that disc the stage's term is flat, outside it
    falls steeply, so the MPC follows the route without fighting its own sampling.
    """
    pts = np.asarray(points, float)
    out = _blank_slots(len(pts), slots)
    out[:, :, 4] = tolerance
    out[:, 0, 0] = 0.0
    out[:, 0, 1:3] = pts
    out[:, 0, 3] = _LOGISTIC_PROBIT / max(0.25 * tolerance, _EDGE_MIN_SIGMA)
    return out


def edge_log_probability(positions: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Per-stage log P(target in the footprint) (N,) of edge slots (N, K, 7) at φ (N, 2)."""
    d2 = np.sum((positions[:, None, :] - params[:, :, 1:3]) ** 2, axis=-1)
    r = params[:, :, 4]
    z = params[:, :, 0] - np.logaddexp(0.0, (d2 - r * r) * params[:, :, 3] / (2 * r))
    return logsumexp(z, axis=1)


def relative_edge_log_probability(positions: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Per-stage log of P_j(φ_j)/P_j(μ̄_j) (N,): the footprint probability of edge slots at
    φ relative to the one over the stage's weighted mean μ̄_j, so a stage whose belief has
    spread (late in the horizon) is not judged "near the edge" for being wide."""
    w = np.exp(params[:, :, 0])
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    centre = np.einsum("nk,nki->ni", w, params[:, :, 1:3])
    return edge_log_probability(positions, params) - edge_log_probability(centre, params)


def log_objective_numpy(positions: np.ndarray, params: np.ndarray,
                        stagewise: bool = False) -> float:
    """log J (3.38) of positions φ_1..φ_N (N, 2) under slot parameters (N, K, 7).

    ``stagewise``: the mean over stages of log p_j(φ_j) instead (objective "stagewise").
    """
    d = positions[:, None, :] - params[:, :, 1:3]
    q = (params[:, :, 3] * d[..., 0] ** 2 + 2 * params[:, :, 4] * d[..., 0] * d[..., 1]
         + params[:, :, 5] * d[..., 1] ** 2)
    z = params[:, :, 0] + params[:, :, 6] - 0.5 * q
    if stagewise:
        return float(np.mean(logsumexp(z, axis=1)))
    return float(logsumexp(z))


def smoothed_guidance(stage: tuple[np.ndarray, np.ndarray, np.ndarray], slots: int,
                      sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stage's position mixture reduced to ``slots`` parts, convolved with N(0, σ² I).

    Convolution is closed form for a Gaussian mixture (add σ² I to every covariance); its
    density reaches metres beyond each component, so its gradient guides from afar.
    """
    w, mu, P = _limit(*stage, slots)
    return w / w.sum(), mu, P + (sigma * sigma) * np.eye(2)


def guidance_parameters(stage: tuple[np.ndarray, np.ndarray, np.ndarray], slots: int, n: int,
                        pr: TrackingProblem, slot: np.ndarray, state: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """((Ks, 7) smoothed terminal slots, [gain, ax, ay, κ_v] attractor and speed factor)."""
    w, mu, P = smoothed_guidance(stage, slots, pr.guidance_sigma)
    out = slot_parameters([(w, mu, P)], slots, "density", pr.radius)[0]
    if pr.guidance_weight > 0:
        out[: len(w), 0] += math.log(pr.guidance_weight * n)
    else:
        out[:, 0] = _LOG_ZERO
    attr = np.array([0.0, 0.0, 0.0, pr.detection_speed_penalty])  # [gain, ax, ay, κ_v]
    if pr.attractor_gain > 0:
        # Best mode of the smoothed mass among the component means (no peeking: belief only).
        d = mu[:, None, :] - mu[None, :, :]
        inv = np.linalg.inv(P)
        q = np.einsum("mji,jik,mjk->mj", d, inv, d)
        _, ld = np.linalg.slogdet(P)
        val = logsumexp(np.log(w)[None, :] - 0.5 * ld[None, :] - 0.5 * q, axis=1)
        a = mu[int(np.argmax(val))]
        # In-horizon density at the current position drifting on: small means "lost".
        here = log_objective_numpy(np.repeat(state[None, :2], n, 0), slot, True)
        if here < math.log(pr.attractor_level):
            attr[:3] = pr.attractor_gain, a[0], a[1]
    return out, attr


def _lse(v: ca.SX) -> ca.SX:
    """log Σ exp(v); the shift by max(v) cancels in value and gradient."""
    m = ca.mmax(v)
    return m + ca.log(ca.sum1(ca.exp(v - m)))


def _mean_stage_lse(z: ca.SX, n: int, k: int, last: ca.SX | None = None) -> ca.SX:
    """Mean over the n stages of the log-sum-exp of each stage's k terms (``last``: extra
    terms of the final stage)."""
    out = 0
    for j in range(n):
        zj = z[j * k : (j + 1) * k]
        if last is not None and j == n - 1:
            zj = ca.vertcat(zj, last)
        out = out + _lse(zj) / n
    return out


class TrackingMPC:
    """The tracking MPC (3.43) on the double integrator (3.40)–(3.41)."""

    name = "track_mpc"

    def __init__(self, problem: TrackingProblem) -> None:
        if problem.objective not in _MODES:
            raise ValueError(f"unknown objective {problem.objective!r}")
        self.problem = problem
        self.N = int(problem.horizon)
        self.K = int(problem.slots)
        self.Ks = max(1, int(problem.guidance_slots))
        self.Ts = float(problem.sample_time)
        self.A, self.B = double_integrator(self.Ts)
        self.lag = float(problem.inner_loop_lag)
        if self.lag > 0:
            # [p, v, a] behind the lag: x_{j+1} = A_l [x_j; a_j] + B_l u_j (4 rows),
            # a_{j+1} = β a_j + (1 − β) u_j.
            Al, Bl = lagged_double_integrator(self.Ts, self.lag)
            self.A_lag, self.B_lag = Al[:4], Bl[:4]
            self.beta = float(Al[4, 4])
        self.route = None
        if problem.search is not None:
            from uavmission.planners.search_route import RoutePlanner

            self.route = RoutePlanner(problem.search, radius=problem.radius,
                                      max_speed=problem.max_speed,
                                      max_accel=problem.max_accel,
                                      sample_time=problem.sample_time,
                                      target_matrix=problem.target_matrix,
                                      noise=problem.noise)
        self._build()
        self.reset()

    # ------------------------------------------------------------------ NLP, built once
    def _build(self) -> None:
        n, k = self.N, self.K
        pr = self.problem
        w = ca.SX.sym("w", 6 * n)  # [u_0..u_{N-1}, x_1..x_N]
        ks = self.Ks
        n_cen = 4 * n + 2
        lagged = self.lag > 0
        p = ca.SX.sym("p", 4 + n * k * _PER_SLOT + ks * _PER_SLOT + _SMOOTH + 4 + n_cen
                      + (2 if lagged else 0))  # a_0 last, with the lag
        U = ca.reshape(w[: 2 * n], 2, n)
        X = ca.reshape(w[2 * n :], 4, n)
        x0 = p[:4]
        slots = ca.reshape(p[4 : 4 + n * k * _PER_SLOT], _PER_SLOT, n * k)  # column j*K + c
        off = 4 + n * k * _PER_SLOT
        gslots = ca.reshape(p[off : off + ks * _PER_SLOT], _PER_SLOT, ks)
        smooth = p[off + ks * _PER_SLOT : off + ks * _PER_SLOT + _SMOOTH]  # [u_{−1}, ρ_Δ]
        attr = p[off + ks * _PER_SLOT + _SMOOTH : off + ks * _PER_SLOT + _SMOOTH + 4]
        # [gain, ax, ay, κ_v]; then the in-view centring: the stages' belief means and
        # mean velocities, ρ_c, ρ_v
        c0 = off + ks * _PER_SLOT + _SMOOTH + 4
        cen = p[c0 : c0 + n_cen]
        centre = ca.reshape(cen[: 2 * n], 2, n)
        cvel = ca.reshape(cen[2 * n : 4 * n], 2, n)
        A, B = ca.DM(self.A), ca.DM(self.B)
        vmax2 = float(self.problem.max_speed) ** 2
        terms = []
        edge_terms = []
        g = []
        prev = x0
        acc = p[c0 + n_cen :] if lagged else None  # the realised acceleration a_j
        if lagged:
            Al, Bl = ca.DM(self.A_lag), ca.DM(self.B_lag)
        for j in range(n):
            xn = X[:, j]
            for c in range(k):
                s = slots[:, j * k + c]
                dx = xn[0] - s[1]
                dy = xn[1] - s[2]
                q = s[3] * dx * dx + 2 * s[4] * dx * dy + s[5] * dy * dy
                # κ_v: a detection at speed is worth exp(−κ_v ‖v‖²/v_max²) of one at rest
                terms.append(s[0] + s[6] - 0.5 * q
                             - attr[3] * (xn[2] * xn[2] + xn[3] * xn[3]) / vmax2)
                # Edge form: log w − softplus((d² − r²)/(2 r s)), softplus written stably.
                e = (dx * dx + dy * dy - s[4] * s[4]) * s[3] / (2 * s[4])
                edge_terms.append(s[0] - ca.fmax(e, 0) - ca.log(1 + ca.exp(-ca.fabs(e))))
            if lagged:
                model = Al @ ca.vertcat(prev, acc) + Bl @ U[:, j]
                acc = self.beta * acc + (1.0 - self.beta) * U[:, j]
            else:
                model = A @ prev + B @ U[:, j]
            g += [xn - model,
                  xn[2] ** 2 + xn[3] ** 2,
                  U[0, j] ** 2 + U[1, j] ** 2]
            prev = xn
        # Smoothed terminal reward: the same log-sum-exp, so its mass counts beside J.
        gterms = []
        for c in range(ks):
            s = gslots[:, c]
            dx = prev[0] - s[1]
            dy = prev[1] - s[2]
            gterms.append(s[0] + s[6] - 0.5 * (s[3] * dx * dx + 2 * s[4] * dx * dy
                                               + s[5] * dy * dy))
        z = ca.vertcat(*terms)
        zg = ca.vertcat(*gterms)
        inf = np.inf
        lbg = np.tile([0, 0, 0, 0, -inf, -inf], n).astype(float)
        ubg = np.tile([0, 0, 0, 0, pr.max_speed**2, pr.max_accel**2], n).astype(float)
        self.lbg, self.ubg = lbg, ubg
        self.n_w, self.n_g = 6 * n, len(lbg)
        self._buffers: dict[tuple[str, str], BufferedSolver] = {}
        self._f_funs: dict[str, ca.Function] = {}
        ze = ca.vertcat(*edge_terms)
        effort = ca.sumsqr(U) / n
        # Control changes Σ_j ‖u_j − u_{j−1}‖²/N from the last command u_{−1}: only built
        # when the penalty is on, so ρ_Δ = 0 is the NLP without it, exactly.
        dU = U - ca.horzcat(smooth[:2], U[:, : n - 1])
        for form in self._forms():
            change = 0
            if pr.control_change_weight > 0:
                change = smooth[2] * ca.sumsqr(dU) / n
            elif form == "edge" and pr.tracking_smoothing > 0:
                change = smooth[2] * ca.sumsqr(dU) / n  # the in-view smoothing (gated ρ_T)
            extra = 0
            if form == "edge":
                # Σ_j log P_j(in footprint)/N: every stage must keep the target in view; a
                # small effort term settles the choice inside the flat footprint.
                logj = _mean_stage_lse(ze, n, k)
                extra = pr.effort_weight * effort
                if pr.tracking_centring > 0 or pr.tracking_velocity > 0:
                    # ρ_c Σ_j ‖φ_j − μ̄_j‖²/N + ρ_v Σ_j ‖v_j − ν̄_j‖²/N: a damped pull
                    # toward the stages' belief means (position and velocity)
                    # The last stage counts ``_TERMINAL`` times more: the cost to go beyond
                    # the 1.5 s horizon of a plan that ends off the target's mean motion.
                    wt = ca.DM(np.r_[np.ones(n - 1), 1.0 + _TERMINAL * n])[:, 0].T
                    ep = ca.sum1((X[:2, :] - centre) ** 2)
                    ev = ca.sum1((X[2:, :] - cvel) ** 2)
                    extra = (extra + cen[4 * n] * ca.sum2(ep * wt) / n
                             + cen[4 * n + 1] * ca.sum2(ev * wt) / n)
            elif form == "stagewise":
                # Σ_j log p_j(φ_j): every stage must stay on the belief (per-stage LSE).
                logj = _mean_stage_lse(z, n, k, last=zg)
            else:
                logj = _lse(ca.vertcat(z, zg))
            # Attractor: gain·√(‖φ_N − a‖² + 1), a smooth distance to the best remaining mass.
            f = -logj + attr[0] * ca.sqrt((prev[0] - attr[1]) ** 2 + (prev[1] - attr[2]) ** 2
                                          + 1) + extra + change
            nlp = {"x": w, "p": p, "f": f, "g": ca.vertcat(*g)}
            self._f_funs[form] = ca.Function("f", [w, p], [f])  # tests: the NLP's objective
            for kind in ("cold", "warm"):
                ipopt = {"print_level": 0, "sb": "yes", "hessian_approximation": "exact",
                         "mu_strategy": "adaptive", "tol": float(pr.tol),
                         "max_iter": int(pr.max_iter if kind == "warm" else pr.first_max_iter)}
                if kind == "warm":
                    ipopt.update({"warm_start_init_point": "yes",
                                  "warm_start_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
                                  "warm_start_slack_bound_push": 1e-6,
                                  "warm_start_slack_bound_frac": 1e-6,
                                  "warm_start_mult_bound_push": 1e-6})
                solver = ca.nlpsol(f"track_{form}_{kind}", "ipopt", nlp,
                                   {"ipopt": ipopt, "print_time": False,
                                    "error_on_fail": False, "calc_lam_p": False})
                # Called through the zero-copy buffer: p holds ≈ 2 000 slot entries.
                self._buffers[form, kind] = BufferedSolver(
                    solver, lbg, ubg, np.full(self.n_w, -np.inf), np.full(self.n_w, np.inf))
        self._f_fun = self._f_funs[self._mode(False)[1]]

    def _forms(self) -> list[str]:
        """The NLP forms this objective needs (both for "auto"; "edge" for the route)."""
        forms = [form for _, form in _MODES[self.problem.objective]]
        if self.problem.search is not None:
            forms.append("edge")
        return list(dict.fromkeys(forms))

    def _mode(self, in_view: bool) -> tuple[str, str]:
        """(slot parameters, NLP form) at a sample with or without the target in view."""
        if not in_view and self.problem.search is not None:
            return "route", "edge"
        return _MODES[self.problem.objective][int(in_view)]

    def reset(self) -> None:
        self.k = -1
        self._last: _Solution | None = None
        self.failures = 0
        self.last_params: np.ndarray | None = None
        self.last_gate: float | None = None  # the in-view smoothing gate of the last sample
        self._u_prev = np.zeros(2)  # the last command u_{−1} (the UAV starts unaccelerated)
        self._a = np.zeros(2)  # the realised acceleration a_k behind the lag (at rest)
        if self.route is not None:
            self.route.reset()

    # ------------------------------------------------------------------ helpers
    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.N
        return w[: 2 * n].reshape(n, 2), w[2 * n :].reshape(n, 4)

    def join(self, U: np.ndarray, X: np.ndarray) -> np.ndarray:
        return np.concatenate([np.ravel(U), np.ravel(X)])

    def rollout(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """States x_1..x_n (n, 4) under commands U (n, 2) from x (with the lag: from the
        carried acceleration a_k)."""
        out = np.empty((len(U), 4))
        a = self._a
        for j, u in enumerate(U):
            if self.lag > 0:
                x = self.A_lag @ np.concatenate([x, a]) + self.B_lag @ u
                a = self.beta * a + (1.0 - self.beta) * u
            else:
                x = self.A @ x + self.B @ u
            out[j] = x
        return out

    def parameters(self, state: np.ndarray, belief: GaussianMixture,
                   in_view: bool = False) -> np.ndarray:
        """The NLP's parameter vector: x_k and the horizon's slot parameters (``in_view``:
        the target was detected at this sample, which picks the "auto" objective's form)."""
        pr = self.problem
        kind = self._mode(in_view)[0]
        stages = [] if kind == "route" else horizon_beliefs(
            belief, pr.target_matrix, pr.noise, self.N, self.K, pr.motion)
        if self.route is not None and in_view:
            self.route.reset()  # a search after a loss re-plans from the belief then
        if kind == "route":
            # Follow the route search: every stage kept within the tolerance of the
            # route's point of the same sample (the edge form, one slot per stage).
            ref = self.route.reference(max(self.k, 0), np.asarray(state, float), belief,
                                       self.N)
            slot = route_parameters(ref, self.K, pr.search_tolerance)
            guide = _blank_slots(1, self.Ks)[0]
            attr = np.zeros(4)
        elif kind == "edge":
            # The target is in view: no beyond-horizon guidance, no attractor (nothing lost).
            slot = edge_parameters(stages, self.K, pr.radius)
            guide = _blank_slots(1, self.Ks)[0]
            attr = np.zeros(4)
        else:
            slot = slot_parameters(stages, self.K, kind, pr.radius)
            guide, attr = guidance_parameters(stages[-1], self.Ks, self.N, pr, slot,
                                              np.asarray(state, float))
        smooth = np.array([*self._u_prev, pr.control_change_weight])
        lag = [self._a] if self.lag > 0 else []
        return np.concatenate([np.asarray(state, float), slot.reshape(-1), guide.reshape(-1),
                               smooth, attr, self._centring(stages, kind, belief), *lag])

    @property
    def _smooth_index(self) -> int:
        """Offset of [u_{−1}, ρ_Δ] in the parameter vector."""
        return 4 + self.N * self.K * _PER_SLOT + self.Ks * _PER_SLOT

    @property
    def _attr_index(self) -> int:
        """Offset of the attractor and speed factor [gain, ax, ay, κ_v] in the parameters
        (the in-view centring block [μ̄, ν̄, ρ_c, ρ_v] follows them)."""
        return self._smooth_index + _SMOOTH

    def smoothing_weight(self, guess: np.ndarray, params: np.ndarray) -> float:
        """ρ_Δ of an in-view sample: ``control_change_weight`` plus the gated ρ_T.

        The gate is the worst per-stage footprint probability P_min of the warm start (the
        previous plan shifted and rolled out from the current state) under this sample's
        edge slots, relative to the stage's best (over its mean,
        :func:`relative_edge_log_probability`): ρ_T in full when P_min ≥ gate[1], 0 when
        P_min ≤ gate[0], linear in between. On the first in-view sample after a search the
        guess is the search's plan, which the braking manoeuvre is free to leave.
        """
        pr = self.problem
        rho = pr.control_change_weight
        if pr.tracking_smoothing <= 0:
            return rho
        _, X = self.split(guess)
        slot = params[4 : 4 + self.N * self.K * _PER_SLOT].reshape(self.N, self.K, _PER_SLOT)
        p_min = float(np.exp(np.min(relative_edge_log_probability(X[:, :2], slot))))
        lo, hi = pr.smoothing_gate
        gate = min(1.0, max(0.0, (p_min - lo) / max(hi - lo, 1e-12)))
        self.last_gate = gate
        return rho + pr.tracking_smoothing * gate

    def _centring(self, stages: list, kind: str, belief: GaussianMixture) -> np.ndarray:
        """[μ̄_1..μ̄_N, ν̄_1..ν̄_N, ρ_c, ρ_v]: the stages' belief means, the predicted mean
        velocities and the weights (only in the in-view "edge" form; zeros elsewhere).

        ν̄_j is the belief's mean propagated by A_e (3.41) (a nonlinear model: the current
        mean velocity, held)."""
        pr = self.problem
        n = self.N
        out = np.zeros(4 * n + 2)
        if kind != "edge" or (pr.tracking_centring <= 0 and pr.tracking_velocity <= 0):
            return out
        out[: 2 * n] = np.ravel([w @ mu / w.sum() for w, mu, _ in stages])
        m = np.asarray(belief.mean(), float)
        vel = []
        for _ in range(n):
            if pr.motion is None:
                m = pr.target_matrix @ m
            vel.append(m[2:4])
        out[2 * n : 4 * n] = np.ravel(vel)
        out[4 * n :] = pr.tracking_centring, pr.tracking_velocity
        return out

    def log_objective(self, U: np.ndarray, state: np.ndarray, params: np.ndarray) -> float:
        """log J of controls U (N, 2) from ``state`` (numpy twin of the NLP's objective)."""
        X = self.rollout(np.asarray(state, float), np.asarray(U, float))
        return float(-self._f_fun(self.join(U, X), params))

    def _guess(self, x: np.ndarray, belief: GaussianMixture) -> tuple[np.ndarray, bool]:
        last = self._last
        if last is not None and 0 < self.k - last.k < self.N:
            sh = self.k - last.k
            U, _ = self.split(last.w)
            U = np.concatenate([U[sh:], np.repeat(U[-1:], sh, axis=0)])  # (1.5)
            return self.join(U, self.rollout(x, U)), True
        # First solve: accelerate toward the belief's mean at half the limit.
        pr = self.problem
        d = belief.mean()[:2] - x[:2]
        nd = float(np.linalg.norm(d))
        d = d / nd if nd > 1e-9 else np.array([1.0, 0.0])
        U = np.zeros((self.N, 2))
        v = x[2:].copy()
        for j in range(self.N):
            U[j] = project_control(0.5 * pr.max_accel * d, v, pr.max_accel, pr.max_speed,
                                   self.Ts)
            v = v + self.Ts * U[j]
        return self.join(U, self.rollout(x, U)), False

    # ------------------------------------------------------------------ per sample
    def step(self, state: np.ndarray, belief: GaussianMixture,
             in_view: bool = False) -> StepResult:
        """Plan from UAV ``state`` (4,) on the target ``belief`` (updated at this sample);
        ``in_view``: the target was detected at this sample."""
        t0 = time.perf_counter()
        x = np.asarray(state, float).reshape(4)
        self.k += 1
        params = self.parameters(x, belief, in_view)
        self.last_params = params
        guess, warm = self._guess(x, belief)
        lam_g = np.zeros(self.n_g)
        if warm and self._last is not None:  # warm implies a last solution
            sh = self.k - self._last.k
            blk = self._last.lam_g.reshape(self.N, _ROWS)
            lam_g = np.concatenate([blk[sh:], np.repeat(blk[-1:], sh, axis=0)]).ravel()
        form = self._mode(in_view)[1]
        if form == "edge" and self._mode(in_view)[0] == "edge":
            params[self._smooth_index + 2] = self.smoothing_weight(guess, params)
        status, ok, it, sol = self._call(form, "warm" if warm else "cold", guess, params,
                                         lam_g)
        if not ok and warm:
            status2, ok, it2, sol = self._call(form, "cold", guess, params,
                                               np.zeros(self.n_g))
            status, it = f"{status}; retry: {status2}", it + it2
        if ok:
            if sol is None:
                raise RunError(f"TrackingMPC: the solver reported success ({status}) "
                               "but returned no solution")
            w, lg, f = sol
            self._last = _Solution(w, lg, self.k)
            U, X = self.split(w)
            res = self._result(x, U, X, True, status, it, -f)
        else:
            self.failures += 1
            res = self._fallback(x, status, it)
        res.solve_time_s = time.perf_counter() - t0
        self._u_prev = np.asarray(res.control, float).copy()
        if self.lag > 0:
            # The realised acceleration at the next sample: the first command through the
            # lag (``res.control`` is the first sample's mean realised acceleration).
            self._a = self.beta * self._a + (1.0 - self.beta) * self._u0
        return res

    def _call(self, form: str, kind: str, guess: np.ndarray, params: np.ndarray,
              lam_g: np.ndarray):
        solver = self._buffers[form, kind]
        try:
            r, stats = solver(guess, params, lam_g, np.zeros(self.n_w))
        except Exception as exc:  # casadi raises RuntimeError on evaluation errors
            return f"exception: {exc}".splitlines()[0][:200], False, 0, None
        status = str(stats.get("return_status", "unknown"))
        it = int(stats.get("iter_count", 0) or 0)
        w = np.asarray(r["x"]).ravel()
        lg = np.asarray(r["lam_g"]).ravel()
        f = float(r["f"][0])
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(lg)) and math.isfinite(f)):
            return f"{status}; non-finite result", False, it, None
        return status, status in _IPOPT_OK, it, (w, lg, f)

    def _result(self, x: np.ndarray, U: np.ndarray, X: np.ndarray, ok: bool, status: str,
                it: int, objective: float) -> StepResult:
        """The step's result; with the lag the control is the first sample's mean
        realised acceleration (Δv/Ts of the prediction), what the vehicle is to fly."""
        pr = self.problem
        self._u0 = np.asarray(U[0], float).copy()
        first = (X[0, 2:] - x[2:]) / self.Ts if self.lag > 0 else U[0]
        u = project_control(first, x[2:], pr.max_accel, pr.max_speed, self.Ts)
        return StepResult(control=u, predicted=np.vstack([x, X]), success=ok, status=status,
                          iterations=it, objective=objective)

    def _fallback(self, x: np.ndarray, status: str, it: int) -> StepResult:
        """The shifted previous plan if still within the limits, else braking."""
        pr = self.problem
        last = self._last
        if last is not None and 0 < self.k - last.k < self.N:
            sh = self.k - last.k
            U, _ = self.split(last.w)
            U = np.concatenate([U[sh:], np.repeat(U[-1:], sh, axis=0)])
            X = self.rollout(x, U)
            if (np.all(np.sum(U * U, 1) <= pr.max_accel**2 + 1e-6)
                    and np.all(np.sum(X[:, 2:] ** 2, 1) <= pr.max_speed**2 + 1e-6)):
                return self._result(x, U, X, False, f"{status}; fallback: shifted plan", it,
                                    float("nan"))
        U = np.zeros((self.N, 2))
        v = x[2:].copy()
        for j in range(self.N):
            U[j] = braking_control(v, pr.max_accel, self.Ts)
            v = v + self.Ts * U[j]
        return self._result(x, U, self.rollout(x, U), False, f"{status}; fallback: braking",
                            it, float("nan"))
