"""The mission's ``target`` section: search and track a moving ground target (chapter 3).

State of the target: x = [x, y, vx, vy] (m, m/s, local ENU), moving by the linear model
(3.39)–(3.41) on the planner's sample time, x⁺ = A_e x + w with w a Gaussian mixture
(3.25). The sections below are validated like the rest of the mission (unknown keys
forbidden, finite numbers, symmetric positive-definite covariances, weights > 0).

A covariance is given either as a full matrix (``covariance``) or by its diagonal
(``diag``), never both.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    PositiveInt,
    model_validator,
)

from uavmission.config.limits import MAX_WEIGHT, normalise_weights
from uavmission.estimators import DEFAULT_INSCRIBED_MASS, DEFAULT_NOT_SEEN_SECTORS


class _Strict(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False
    )


def _problems(items: list[tuple[str, str]]) -> None:
    if items:
        # Imported here: model.py imports this module (the Mission model's ``target`` field).
        from uavmission.config import model

        raise model.FieldProblemError(items)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _spd_problem(c: np.ndarray, *, allow_zero: bool = False) -> str | None:
    scale = max(float(np.max(np.abs(c))), 1e-300)
    if not np.allclose(c, c.T, rtol=0.0, atol=1e-9 * scale):
        return "not symmetric"
    eig = np.linalg.eigvalsh(0.5 * (c + c.T))
    if allow_zero and eig[0] >= -1e-12 * scale:
        return None
    if not eig[0] > 0:
        what = "positive semi-definite" if allow_zero else "positive definite"
        return f"not {what} (smallest eigenvalue {_fmt(eig[0])})"
    return None


Vec4 = tuple[float, float, float, float]
Mat4 = tuple[Vec4, Vec4, Vec4, Vec4]
Vec2 = tuple[float, float]
Mat2 = tuple[Vec2, Vec2]


class StateComponent(_Strict):
    """One Gaussian component over the state [x, y, vx, vy]."""

    weight: PositiveFloat = Field(
        1.0, le=MAX_WEIGHT, description="Weight (> 0, ≤ 1e12; normalised to sum 1)."
    )
    mean: Vec4 = Field(description="Mean [x, y, vx, vy] (m, m/s).")
    covariance: Mat4 | None = Field(None, description="4×4 covariance (m², m²/s², ...), SPD.")
    diag: Vec4 | None = Field(None, description="Diagonal of the covariance instead (each > 0).")

    @model_validator(mode="after")
    def _shape(self) -> StateComponent:
        if (self.covariance is None) == (self.diag is None):
            _problems([("", "give exactly one of 'covariance' or 'diag'")])
        if self.diag is not None:
            ok = all((d >= 0) if self.allow_semidefinite else (d > 0) for d in self.diag)
            if not ok:
                bound = ">= 0" if self.allow_semidefinite else "> 0"
                _problems([("diag", f"every diagonal entry must be {bound}")])
        if self.covariance is not None:
            msg = _spd_problem(np.asarray(self.covariance, float),
                               allow_zero=self.allow_semidefinite)
            if msg:
                _problems([("covariance", msg)])
        return self

    # A prior component must be positive definite; a noise covariance may be singular
    # (e.g. noise on the velocity only): the prediction P⁺ = A P Aᵀ + Q stays definite.
    allow_semidefinite: ClassVar[bool] = False

    def cov(self) -> np.ndarray:
        if self.diag is not None:
            return np.diag(np.asarray(self.diag, float))
        c = np.asarray(self.covariance, float)
        return 0.5 * (c + c.T)


class NoiseComponent(StateComponent):
    """One component of the process noise (3.25): w ~ N(mean, Q) with weight β.

    ``input`` [ax, ay] (m/s²) adds B_e u to the mean, a known target input (3.39).
    """

    mean: Vec4 = Field((0.0, 0.0, 0.0, 0.0), description="Mean w̄ [x, y, vx, vy].")
    input: Vec2 | None = Field(None, description="Known input u (m/s²): the mean gets B_e u.")
    diag: Vec4 | None = Field(None, description="Diagonal of Q instead (each >= 0).")

    allow_semidefinite: ClassVar[bool] = True


class Prior(_Strict):
    components: list[StateComponent] = Field(
        min_length=1, description="The prior p(x₀) (3.24), at least one component."
    )


class Motion(_Strict):
    noise: list[NoiseComponent] = Field(
        default_factory=lambda: [NoiseComponent(diag=(0.01, 0.01, 0.01, 0.01))],
        min_length=1,
        description="Process-noise mixture (3.25); default N(0, 0.01·I) as the thesis.",
    )


class Truth(_Strict):
    """The real initial target state: given, or drawn from the prior with the run's seed."""

    state: Vec4 | None = Field(None, description="Initial state [x, y, vx, vy] (m, m/s).")
    sample: bool = Field(False, description="Draw the initial state from the prior.")
    turn_rate: float | None = Field(
        None, ge=-3.0, le=3.0, description="Initial turn rate ω (rad/s) of a "
        "`coordinated-turn` target; default: drawn from the turn-rate prior with `sample`, "
        "else the prior's mean.")

    @model_validator(mode="after")
    def _one(self) -> Truth:
        if (self.state is None) == (not self.sample):
            _problems([("", "give exactly one of 'state' or 'sample: true'")])
        return self


class NotSeen(_Strict):
    """The grid approximation (3.33) of the not-seen likelihood (3.32)."""

    cell_size: PositiveFloat | None = Field(
        None, description="Grid cell side (m); default half the footprint radius. The "
        "thesis (3.5.1) uses r: its 4 left-out cells take 4 m² of flat level against the "
        "disc's π m², and a particle filter weighted by that grid likelihood ends 1.1–1.6 m "
        "from the exact one after 150 looks on track-example-1, 0.3 m at r/2. With "
        "`sectors` 8 the mixture's mean ends 0.68 / 0.47 m from a particle filter's on "
        "the thesis' examples, against 1.70 / 1.75 m at s = r with 4 sectors "
        "(bench/bench_filter.py)."
    )
    inscribed_mass: Annotated[float, Field(gt=0.0, lt=1.0)] = Field(
        DEFAULT_INSCRIBED_MASS,
        description="Fraction of each cell Gaussian inside the cell's inscribed circle "
        "(sets its covariance). The thesis text says '0.4 %'; we read it as 0.4: with "
        "0.004 the cell Gaussians are ~11 cells wide, the footprint's hole is a 0.5 % dent "
        "and negative information is almost lost (tests/estimators show both).",
    )
    confidence: Annotated[float, Field(gt=0.0, lt=1.0)] = Field(
        0.95, description="Probability of each component's ellipse bounding the grid (3.34)."
    )
    sectors: Annotated[int, Field(ge=1, le=64)] = Field(
        DEFAULT_NOT_SEEN_SECTORS,
        description="Angular sectors around the sensor into which each component's not-seen "
        "children are merged, in the band within 2 max(r, s) and in the rest of the grid "
        "(beyond the thesis, which keeps every child). Fewer, wider sectors merge into "
        "Gaussians that reach back into the searched disc, and later looks take that mass "
        "again: with 4 the search's mean ends 1.5 m from a particle filter's after 150 "
        "looks on track-example-1 at s = r/2 (bench/bench_filter.py) (count).",
    )


class Reduction(_Strict):
    """Runnalls / thresholded-KL reduction, Algorithm 1."""

    max_components: PositiveInt = Field(200, description="Hard limit M_max (count).")
    min_components: PositiveInt = Field(1, description="M_min (count).")
    threshold: NonNegativeFloat = Field(
        0.001, description="λ: merge while the least cost (3.23) is below it (normalised "
        "weights, so it is independent of how the weights are scaled)."
    )

    @model_validator(mode="after")
    def _order(self) -> Reduction:
        if self.min_components > self.max_components:
            _problems([("min_components", f"min_components {self.min_components} exceeds "
                                          f"max_components {self.max_components}")])
        return self


class TrackingMPC(_Strict):
    """Tracking MPC (3.43): the objective over the predicted belief."""

    objective: Literal["auto", "auto-density", "density", "disc", "stagewise"] = Field(
        "auto",
        description="`density`: (3.38), the position density at the predicted UAV "
        "positions; `disc`: (3.37), the probability inside the footprint (closed-form "
        "approximation); `auto` (default, beyond the thesis): `disc` while the target is "
        "not in view (its search finds the target more often: P(found) 0.71 vs 0.68 and "
        "0.54 vs 0.52 on the thesis' examples, bench/bench_track.py) and, while it is, the "
        "footprint probability of each stage in its edge form for a belief narrower than "
        "the footprint (flat inside, so the UAV does not chase measurement noise; every "
        "stage must keep the target in view); `auto-density`: `disc` while searching and "
        "`stagewise` in view; `stagewise`: the mean over the stages of the log density, so "
        "every predicted position stays on the belief (beyond the thesis).",
    )
    components: PositiveInt = Field(
        20, description="Slots K per horizon step: the propagated belief is reduced to at "
        "most K components per step before it enters the NLP (count)."
    )
    guidance_weight: NonNegativeFloat = Field(
        1.0, description="Beyond-horizon reward (beyond the thesis): weight of the horizon's "
        "last belief smoothed by N(0, σ_s² I), rewarded at the last predicted position and "
        "counted as N stages; 0 switches it off (dimensionless)."
    )
    guidance_sigma: PositiveFloat = Field(
        6.0, description="σ_s of the smoothed reward and the attractor's mode (m). "
        "σ_s 10 with `attractor_gain` 1 measured P(found by 30 s) of a prior-drawn target "
        "0.34 / 0.60 on the thesis' examples against 0.33 / 0.58 (bench/bench_track.py); "
        "within the seeds' spread, so the defaults stay."
    )
    effort_weight: NonNegativeFloat = Field(
        1e-3, description="ρ of the effort term ρ·mean‖u_j‖² added while the target is in "
        "view with `auto`: it settles the plan inside the flat footprint ((m/s²)⁻²)."
    )
    detection_speed_penalty: NonNegativeFloat = Field(
        0.0, description="κ_v (beyond the thesis): while searching, a detection at speed v "
        "counts exp(−κ_v·v²/v_max²) of one at rest, so the search slows where a detection "
        "is likely (braking from full speed takes the target out of view); 0 = off. "
        "Measured on the thesis' examples, 20 seeds each, with σ_s 10 and gain 1: found "
        "and kept 16 (κ_v 0.5) and 17 (κ_v 1, which lost two targets for good right after "
        "detection) against 14, prior-drawn P(found) unchanged."
    )
    control_change_weight: NonNegativeFloat = Field(
        0.0, description="ρ_Δ (beyond the thesis): weight of the control-change penalty "
        "ρ_Δ·Σ_j‖u_j − u_{j−1}‖²/N over the horizon, u_{−1} the last command, against "
        "bang-bang chatter between ±a_max; 0 = off ((m/s²)⁻²)."
    )
    tracking_smoothing: NonNegativeFloat = Field(
        0.0, description="ρ_T (beyond the thesis): the control-change penalty "
        "ρ_T·Σ_j‖u_j − u_{j−1}‖²/N applied only while the target is in view, and gated: in "
        "full while the previous plan, shifted, keeps every stage's footprint probability "
        "(relative to the best at the stage's belief mean) ≥ `smoothing_gate`[1], off when "
        "its worst stage is ≤ `smoothing_gate`[0] (linear between), so the MPC still brakes "
        "hard after a detection or when the target nears the footprint's edge; added to "
        "`control_change_weight` in view; 0 = off ((m/s²)⁻²). Use it with "
        "`tracking_centring` and `tracking_velocity`: alone it lets the target drift out."
    )
    smoothing_gate: tuple[Annotated[float, Field(ge=0.0, le=1.0)],
                          Annotated[float, Field(ge=0.0, le=1.0)]] = Field(
        (0.8, 0.95), description="[P_off, P_full] of `tracking_smoothing`'s gate: the worst "
        "relative per-stage footprint probability of the shifted previous plan below which "
        "the smoothing is off and above which it is in full (probabilities, P_off < P_full)."
    )
    tracking_centring: NonNegativeFloat = Field(
        0.0, description="ρ_c (beyond the thesis): while the target is in view, a pull "
        "ρ_c·Σ_j w_j‖φ_j − μ̄_j‖²/N of the predicted positions toward the stages' belief "
        "means, the last stage weighing w_N = 1 + N (the cost beyond the horizon), the "
        "others 1 (the footprint term is flat inside, so a smoothed plan would otherwise let "
        "the target drift to the edge); 0 = off ((m²)⁻¹)."
    )
    tracking_velocity: NonNegativeFloat = Field(
        0.0, description="ρ_v (beyond the thesis): while the target is in view, "
        "ρ_v·Σ_j w_j‖v_j − ν̄_j‖²/N (w_j as `tracking_centring`'s), ν̄_j the belief's "
        "predicted mean velocity: matching the target's velocity damps the centring's pull; "
        "0 = off ((m/s)⁻²)."
    )
    attractor_gain: NonNegativeFloat = Field(
        3.0, description="Pull of the last predicted position toward the smoothed belief's "
        "best mode while the density where the UAV is stays below 1/m² (per m); 0 = off."
    )
    inner_loop_lag: NonNegativeFloat = Field(
        0.0, le=1.0, description="τ (s, beyond the thesis), used only when the mission is "
        "flown on the quadrotor (`simulate --plant quadrotor`; the double integrator flies "
        "the plan exactly and ignores it): the MPC predicts with the double integrator "
        "behind a first-order lag ȧ = (u − a)/τ of the realised acceleration, carried from "
        "sample to sample, so the planned acceleration is continuous as the attitude loop "
        "makes it; 0 = off (s, at most 1)."
    )


    @model_validator(mode="after")
    def _gate(self) -> TrackingMPC:
        lo, hi = self.smoothing_gate
        if lo >= hi:
            _problems([("smoothing_gate", f"smoothing_gate [{lo:g}, {hi:g}]: the first "
                                          "probability must be below the second")])
        return self


class Search(_Strict):
    """How the UAV searches while the target is not in view (issue 19, item 2).

    `mpc`: the tracking MPC's own search — (3.37) over its 1.5 s horizon with the
    beyond-horizon guidance and attractor of ``target.mpc``. `route`: candidate routes
    (expanding spirals around the predicted belief's mean and heaviest components, each
    drifting with its mean velocity, flown within v_max and a_max) scored by the
    probability of first detection over ``lookahead`` seconds on particles drawn from the
    belief and moved by the motion model, re-planned every ``replan_period``; the MPC
    follows the best route's points (docs/formulation.md, "Search and track: the route
    search"). One plan's cost, candidates × particles × samples, is limited (the "route
    search" limit).
    """

    planner: Literal["mpc", "route"] = Field(
        "mpc", description="`mpc` (default) the tracking MPC's own search; `route` the "
        "route search over the predicted belief (bench/bench_track.py measures both).")
    lookahead: float = Field(
        30.0, ge=1.0, le=120.0, description="Length of a candidate route (s, 1–120). Until the "
        "first detection every look is a not-seen look, known in advance along a route, "
        "so one route over the whole search is as good as re-planning; the default covers "
        "the thesis' 30 s (a 8 s look-ahead re-planned every 2 s measured P(found by 30 s) "
        "0.321 / 0.612 on the thesis' examples against 0.346 / 0.625).")
    replan_period: float = Field(
        30.0, ge=0.1, le=120.0, description="Time between re-plans while searching (s, 0.1–120); a "
        "route is also re-planned when it runs out and after the target was in view.")
    particles: int = Field(
        1000, ge=100, le=20000, description="Particles drawn from the belief per plan "
        "(count, 100–20000; the plan's cost grows linearly with it).")
    spacings: tuple[Annotated[float, Field(ge=0.5, le=10.0)], ...] = Field(
        (1.5, 2.0, 3.0), min_length=1, max_length=8, description="Spiral lane spacings "
        "tried, in footprint radii (1–8 values, each 0.5–10).")
    radii: tuple[Annotated[float, Field(ge=0.0, le=20.0)], ...] = Field(
        (0.5, 1.5, 3.0), min_length=1, max_length=8, description="Initial spiral radii "
        "tried, in footprint radii (1–8 values, each 0–20).")
    angles: int = Field(8, ge=1, le=36, description="Entry angles tried (count, 1–36, "
                        "equally spaced).")
    datums: int = Field(4, ge=1, le=8, description="Spiral centres tried: the belief's "
                        "mean and the means of its datums − 1 heaviest components (count, 1–8).")
    tolerance: float = Field(
        0.25, gt=0.0, le=5.0, description="How close the MPC keeps each predicted "
        "position to the route's point of the same sample (m): the radius of the edge "
        "form it tracks the route with (0–5 m).")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="The route planner's own "
                      "random stream (0 ≤ seed < 2³¹): the search does not depend on the "
                      "run's seed.")


class TurnRate(_Strict):
    """The turn rate ω of a ``coordinated-turn`` target (beyond the thesis, 3.4.1's
    nonlinear model): its prior, independent of [x, y, vx, vy] in every component, and its
    random walk ω⁺ = ω + n, n ~ N(0, noise²) per sample."""

    prior_mean: float = Field(0.0, ge=-3.0, le=3.0, description="Prior mean of ω (rad/s).")
    prior_std: PositiveFloat = Field(
        0.3, le=3.0, description="Prior standard deviation of ω (rad/s).")
    noise: NonNegativeFloat = Field(
        0.02, le=1.0, description="Standard deviation of ω's change per sample (rad/s).")


class Target(_Strict):
    """The ``target`` section of a mission."""

    prior: Prior
    model: Literal["constant-velocity", "coordinated-turn"] = Field(
        "constant-velocity", description="`constant-velocity`: the linear model (3.41) "
        "(the thesis); `coordinated-turn`: the nearly-constant-turn model over "
        "[x, y, vx, vy, ω], predicted through its Jacobian (3.28)–(3.29) (beyond the "
        "thesis: its open direction, nonlinear targets).")
    turn_rate: TurnRate = Field(default_factory=TurnRate)
    head_start_s: NonNegativeFloat = Field(
        0.0, le=600.0, description="Late arrival: the target moves this long (s) before "
        "the UAV starts, and the prior is predicted forward by as much (rounded to samples).")
    motion: Motion = Field(default_factory=Motion)
    truth: Truth
    measurement_noise: Mat2 = Field(
        ((0.01, 0.0), (0.0, 0.01)), description="R_v of (3.31) (m²), SPD; default 0.01·I."
    )
    not_seen: NotSeen = Field(default_factory=NotSeen)
    reduction: Reduction = Field(default_factory=Reduction)
    mpc: TrackingMPC = Field(default_factory=TrackingMPC)
    search: Search = Field(default_factory=Search)

    @model_validator(mode="after")
    def _checks(self) -> Target:
        msg = _spd_problem(np.asarray(self.measurement_noise, float))
        if msg:
            _problems([("measurement_noise", msg)])
        return self

    # ------------------------------------------------------------------ numeric views
    def prior_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(weights normalised (M,), means (M, 4), covs (M, 4, 4))."""
        comps = self.prior.components
        w = normalise_weights([c.weight for c in comps])
        return (w, np.array([c.mean for c in comps], float),
                np.stack([c.cov() for c in comps]))

    def state_prior_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The filter's prior over its state: :meth:`prior_arrays`, with ω appended
        (independent, N(prior_mean, prior_std²)) for a ``coordinated-turn`` target."""
        w, mu, P = self.prior_arrays()
        if self.model != "coordinated-turn":
            return w, mu, P
        from uavmission.estimators.motion import augment_turn_rate

        tr = self.turn_rate
        return augment_turn_rate(w, mu, P, tr.prior_mean, tr.prior_std ** 2)

    def state_noise_arrays(self, sample_time: float
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`noise_arrays` over the filter's state (ω's noise appended for a turn)."""
        w, mu, Q = self.noise_arrays(sample_time)
        if self.model != "coordinated-turn":
            return w, mu, Q
        from uavmission.estimators.motion import augment_turn_rate

        return augment_turn_rate(w, mu, Q, 0.0, self.turn_rate.noise ** 2)

    def noise_arrays(self, sample_time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(β normalised (K,), w̄ (K, 4) incl. B_e u, Q (K, 4, 4)) on sample time Ts."""
        t = float(sample_time)
        B = np.vstack([0.5 * t * t * np.eye(2), t * np.eye(2)])
        comps = self.motion.noise
        w = normalise_weights([c.weight for c in comps])
        means = np.array([np.asarray(c.mean, float)
                          + (B @ np.asarray(c.input, float) if c.input is not None else 0.0)
                          for c in comps])
        return w, means, np.stack([c.cov() for c in comps])

    def measurement_cov(self) -> np.ndarray:
        c = np.asarray(self.measurement_noise, float)
        return 0.5 * (c + c.T)
