"""Planner settings (the ``planner`` section of a mission file).

Owned by the coverage-planning work; the thesis' values are the defaults where it
gives them (Ts = 0.1 s, N = 15, 2.5.1). Values the thesis leaves out are chosen
here and documented on each field. The formulation they parametrise is written out
in docs/formulation.md.

Scale-free weights: the NLP divides its objective (2.11) by π r² max h, so the stage
reward π r² h(φ_j) (2.16) becomes h(φ_j) / max h ∈ [0, 1] and every other weight
(λ, the terminal reward, the attractor) is relative to "one footprint on the peak".
γ is relative to r² (the exponent of (2.18) is γ (4 − d²/r²)). One set of defaults
then works on every map and footprint size.
"""

from __future__ import annotations

from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
)


class _Strict(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False
    )


class PastPenaltySettings(_Strict):
    """How past positions enter the penalty P^B (2.14)."""

    mode: Literal["bounded", "reference"] = Field(
        "bounded",
        description="`reference`: every past position in preallocated slots, as the thesis "
        "(2.3.3), cost grows with the mission; `bounded`: only past positions the horizon "
        "can reach, in a fixed number of slots, nearest first (flat per-step cost).",
    )
    slots: PositiveInt = Field(
        80,
        description="`bounded` mode: the most parameter slots for past positions of one "
        "predicted stage; stage j gets slots in proportion to the area of the disc its "
        "position can reach (count; every slot is an exp() in each NLP evaluation: 80 "
        "nearest the warm start covered as well as 150 and solved ≈ 10% faster; 40 left "
        "holes in densely covered ground that the solver chased for dozens of iterations).",
    )
    cull_margin: NonNegativeFloat = Field(
        1.0,
        description="`bounded` mode: a past position enters stage j only if it lies within "
        "2r + this (in units of r) of the disc φ_j can reach; a culled pair overlaps by at "
        "most exp(γ(4 − (2 + margin)²)) (dimensionless).",
    )
    order: Literal["plan", "reach"] = Field(
        "plan",
        description="`bounded` mode: which of the reachable past positions fill stage j's "
        "slots when there are more than slots: those nearest the warm start's φ_j "
        "(`plan`, where the solution's φ_j lies, so few slots suffice) or nearest the "
        "centre of the disc φ_j can reach (`reach`).",
    )
    merge_distance: NonNegativeFloat = Field(
        0.5,
        description="`bounded` mode: a new past position closer than this (in units of r) "
        "to a kept one is merged into it (its slot weight counts the merged positions), so "
        "hovering or re-crossing does not fill the slots (dimensionless, 0 = never merge).",
    )


class SolverSettings(_Strict):
    """Numerical solver of the MPC's NLP."""

    backend: Literal["ipopt", "rti"] = Field(
        "ipopt",
        description="`ipopt`: interior point, converged each step; `rti`: real-time "
        "iteration (a few warm-started SQP steps per sample) — the fast mode.",
    )
    max_iter: PositiveInt = Field(100, description="Iteration cap per solve (count).")
    tol: PositiveFloat = Field(
        1e-5, description="IPOPT convergence tolerance (dimensionless; 1e-4 lost coverage)."
    )
    warm_barrier: Literal["monotone", "adaptive"] = Field(
        "monotone",
        description="Barrier strategy of the warm-started IPOPT solves: `monotone` from "
        "μ = 1e-6 with the Chen-Goldfarb penalty line search (the shifted plan starts next "
        "to the optimum; measured on the bundled missions ≈ 15% fewer iterations and a "
        "lower p95) or IPOPT's defaults, the `adaptive` oracle and the filter (the first, "
        "cold solve always uses those).",
    )
    first_max_iter: PositiveInt = Field(
        500, description="Iteration cap of the first (cold) solve of a mission (count)."
    )
    rti_iterations: PositiveInt = Field(
        1, le=5, description="`rti`: SQP iterations per sample (count; 1 is the RTI scheme, "
        "more did not cover more on the bundled maps)."
    )
    rti_qp: Literal["daqp", "qpoases", "qrqp"] = Field(
        "daqp",
        description="`rti`: dense QP solver of the condensed SQP step (CasADi conic "
        "plugin); DAQP solved it ≈ 2.5× faster than qpOASES here.",
    )
    rti_converge_every: NonNegativeInt = Field(
        5,
        description="`rti`: every this many solves, solve the step to convergence with "
        "warm-started IPOPT instead (count; 0 = never: pure RTI, the lowest p95 — "
        "recommended for long horizons, where IPOPT is the slow part).",
    )
    ipopt_options: dict[str, str | int | float] = Field(
        default_factory=dict,
        description="Extra IPOPT options (name: value), applied last, e.g. "
        "{nlp_scaling_method: none}.",
    )
    retry_cold: bool = Field(
        True,
        description="On a failed solve, retry once from the shifted guess before falling "
        "back: a failed RTI step with warm-started IPOPT, a failed IPOPT solve cold.",
    )


class TerminalSettings(_Strict):
    """Reward of the smoothed uncovered mass on the predicted positions (beyond the thesis,
    'no myopia'; on the last position only with ``stages: last``)."""

    weight: NonNegativeFloat = Field(
        3.0,
        description="Weight of the field reward; the field is a density divided by max h, "
        "like the stage reward (dimensionless).",
    )
    sigma: PositiveFloat = Field(
        3.0,
        description="Std of the Gaussian that smooths the uncovered mass, in units of the "
        "footprint radius r (dimensionless; 3 = 3 m at r = 1 m).",
    )
    stages: Literal["all", "last"] = Field(
        "all",
        description="Where the field reward and the attractor apply: `last` predicted "
        "position only, or the mean over `all` predicted positions (arriving sooner pays; "
        "a last-position-only reward lets the plan park its end on a reachable peak and "
        "creep toward it).",
    )
    bumps: PositiveInt = Field(
        24,
        description="Parameter slots of the smoothed field: the uncovered mass binned on a "
        "grid of pitch sigma, the heaviest bins kept (count).",
    )
    refresh_every: PositiveInt = Field(
        1, description="Recompute the field every this many solves (count)."
    )


class AttractorSettings(_Strict):
    """Pull of the predicted positions toward uncovered mass the horizon cannot see."""

    weight: NonNegativeFloat = Field(
        2.0,
        description="Weight of the attractor; the NLP scales it by the smoothed peak "
        "uncovered density / max h, i.e. by what there is to gain (dimensionless).",
    )
    threshold: NonNegativeFloat = Field(
        0.3,
        description="Engage when the uncovered mass the current plan would cover is below "
        "this fraction of what a full-speed pass through the densest uncovered region "
        "would (dimensionless); the pull grows linearly as it falls to 0.",
    )
    distance_scale: PositiveFloat = Field(
        10.0,
        description="Length over which a component's uncovered mass is discounted by "
        "distance when choosing the target, mass / (1 + d / (scale r)), in units of r "
        "(dimensionless).",
    )


class OfflineSettings(_Strict):
    """The whole-mission trajectory optimisation (``plan --mode offline``)."""

    max_iter: PositiveInt = Field(100, description="IPOPT iteration cap (count).")
    tol: PositiveFloat = Field(1e-5, description="IPOPT tolerance (dimensionless).")
    band: PositiveInt = Field(
        10, description="Penalty pairs kept: every pair at most this many samples apart "
        "(count) ..."
    )
    near: NonNegativeFloat = Field(
        1.0, description="... and every pair closer than 2r + near·r in the warm start; "
        "positions then move at most near·r/2 from the warm start (dimensionless)."
    )
    routes: NonNegativeInt = Field(
        3,
        description="Search: fly the route-following MPC along this many of the route "
        "model's best visiting orders (count; 0 = only the NLP from the receding result).",
    )
    leave_fractions: tuple[float, ...] = Field(
        (0.4, 0.25),
        description="Search: for each order, one flight per value of `route.done_fraction` "
        "(when a region is left) listed here (dimensionless).",
    )
    discount: NonNegativeFloat = Field(
        1.0,
        description="Weight of covering sooner: stage k counts 1 + discount (K − k)/K "
        "(dimensionless; 0 = only H(T)).",
    )


class RouteSettings(_Strict):
    """The whole-map route the default MPC (``kind: mpc``) follows
    (uavmission/planners/route.py, route_mpc.py); ``kind: mpc-local`` ignores it."""

    sweep_efficiency: PositiveFloat = Field(
        0.25, le=1.0,
        description="Fresh area a sweep covers per second, as a fraction of 2 r v_max: the "
        "route's model of how fast a region is covered (dimensionless; the MPC's passes "
        "overshoot and turn at a_max, so 0.25 — measured on coverage-example-3/4 and "
        "coverage-nofly, 0.6 and 1.0 chose levels too low and left regions too late).",
    )
    region_extent: NonNegativeFloat = Field(
        0.0,
        description="Components that touch form one region; a region whose component means "
        "span more than this many horizon lengths (v_max N Ts) is split into compact "
        "clusters, so the route orders the arcs of a ring or the segments of a line "
        "(dimensionless; 0 = never split, the default: measured on coverage-ring and "
        "coverage-river, splitting at 3 lowered the mean coverage by up to 0.08 — the MPC "
        "already follows a connected line or ring, and arcs invite back-and-forth).",
    )
    exact_regions: PositiveInt = Field(
        7, le=8,
        description="Up to this many regions every visiting order is evaluated; beyond, "
        "a constructed order is improved by insertion and swap moves (count).",
    )
    next_weight: NonNegativeFloat = Field(
        0.3, le=1.0,
        description="Weight of the next region's uncovered mass in the field reward, "
        "relative to the current region's (dimensionless; 0 = the current region only).",
    )
    leave: Literal["level", "rate"] = Field(
        "level",
        description="When the current region is left: `rate` when the mass gained over "
        "the last `rate_window` seconds, per second, is below `leave_ratio` times the best "
        "rate of going to another region and sweeping it (the marginal value rule, on "
        "measured rates); `level` when its cells denser than the route's level hold less "
        "than `done_fraction` of what they held when the route turned to it (measured on "
        "examples 3/4 and coverage-nofly, 8 runs: `rate` 2-4 points lower mean).",
    )
    rate_window: PositiveFloat = Field(
        1.5, description="`rate`: window of the measured rate of gain (s)."
    )
    leave_ratio: PositiveFloat = Field(
        1.0, description="`rate`: leave below this fraction of the best other rate "
        "(dimensionless)."
    )
    done_fraction: NonNegativeFloat = Field(
        0.4, lt=1.0,
        description="`level`: the current region is left when its cells denser than the "
        "route's level hold less than this fraction of what they held uncovered when the "
        "route turned to it (dimensionless; "
        "bench_plan route table, 8 missions x 3 starts: 0.25 won on example 4 and lost "
        "more on coverage-scattered and coverage-nofly; 0.1 chased the last holes of a "
        "region while others waited).",
    )
    pull: NonNegativeFloat = Field(
        5.0,
        description="Attractor weight toward the current region when the plan would cover "
        "little of it, relative to N c / max h (c the route's density level): enough to "
        "beat the local gain of the mass left behind, which is below c (dimensionless).",
    )
    replan_period: PositiveFloat = Field(
        2.0, description="Re-plan the route at least this often (s)."
    )
    revisit: bool = Field(
        True,
        description="Whether a region left as done may come back later in the route; "
        "`false` closes it for good (unless nothing else is left). Measured (issue 15, "
        "docs/benchmarks.md): with `done_fraction: 0.15`, `false` raised example 4's mean "
        "coverage from all three starts (+0.01 to +0.03) but lowered coverage-scattered "
        "(−0.05 to −0.12) and example 3 from (18.5, 18.5) (−0.05), so it is not the default.",
    )
    sweep: Literal["none", "spiral"] = Field(
        "none",
        description="Inside a region that is one component of spread ≥ r/2: `spiral` makes "
        "the plan follow an outward spiral from its mean, timed within v_max and a_max "
        "(planners/sweep.py), until the density falls to the route's level; `none` leaves "
        "the sweep to the MPC's own terms (the default: measured on examples 3 and 4, the "
        "spiral's slower tight lanes covered less per second than the MPC's fast loops, "
        "mean coverage −0.01 to −0.03 on 5 of 6 runs; docs/benchmarks.md, issue 15).",
    )
    sweep_spacing: PositiveFloat = Field(
        1.8, le=2.0,
        description="`spiral`: largest distance between neighbouring lanes, in footprint "
        "radii (dimensionless; ≤ 2 so that no gap is left between lanes).",
    )
    sweep_weight: NonNegativeFloat = Field(
        5.0, le=1000.0,
        description="`spiral`: weight of the pull toward the spiral's point for each stage, "
        "relative to N h_c / max h (h_c the component's peak density; dimensionless).",
    )
    switch_gain: NonNegativeFloat = Field(
        0.03,
        description="A re-planned route that leaves the current region unfinished must be "
        "worth this much more than the best one that finishes it (relative; hysteresis).",
    )


class RolloutSettings(_Strict):
    """Rollout over the greedy baseline around the default MPC (``kind: mpc``,
    uavmission/planners/rollout.py): every sample one candidate plan — in turn the MPC's
    plan, the greedy's, and the greedy's with each of ``alternatives`` other first goals,
    each completed by the greedy — is flown on the coverage grid for ``horizon`` seconds;
    it replaces the plan being flown when it covers more."""

    enabled: bool = Field(
        True,
        description="Decide between the MPC's plan and the greedy's by rollout (`false`: "
        "the route-following MPC alone, the default before issue 15's rollout; measured on "
        "every multi-component bundled mission from three starts, docs/benchmarks.md).",
    )
    alternatives: NonNegativeInt = Field(
        2, le=16,
        description="Greedy candidates with another first goal: the next best by the "
        "greedy's rate of gain (count; the candidates take turns, one per sample, so the "
        "MPC is solved every alternatives + 2 samples; coverage-example-4, three starts: "
        "2 and 8 gave 0.659 / 0.631 / 0.632 and 0.658 / 0.624 / 0.626 mean coverage, 4 "
        "gave 0.642 / 0.609 / 0.625).",
    )
    horizon: NonNegativeFloat = Field(
        10.0, le=3600.0,
        description="Seconds each candidate is flown for its score; what it holds at the "
        "end counts until T (0 = to the mission's end; 5 s lost 0.02-0.03 mean coverage "
        "on coverage-example-4 against 10 s).",
    )
    spacing: PositiveFloat = Field(
        2.0, le=100.0,
        description="The alternative first goals lie at least this many footprint radii "
        "apart (dimensionless).",
    )
    tail_weight: NonNegativeFloat = Field(
        0.5, le=10.0,
        description="Weight of what the rest of the mission can still add after a "
        "candidate's end, valued by the whole-map route model from where the candidate "
        "leaves the vehicle (dimensionless; 0 = a candidate is valued by its horizon "
        "alone, which fell below the greedy on coverage-scattered; 0.5 and 1 measured "
        "on every multi-component bundled mission, docs/benchmarks.md; not used on a map "
        "of one region).",
    )
    period: PositiveInt = Field(
        1, le=50,
        description="A candidate is built every `period` samples; in between, while the "
        "vehicle is on it, the stored plan flies unchanged (samples; 1 = every sample).",
    )


class PlannerSettings(_Strict):
    """The ``planner`` section."""

    kind: Literal["mpc", "mpc-local", "lawnmower", "greedy"] = Field(
        "mpc",
        description="Which planner: `mpc` the coverage MPC following a whole-map route "
        "(`route`), `mpc-local` the coverage MPC without it (its field and attractor see "
        "the whole map), the lawnmower sweep, or greedy.",
    )
    sample_time: PositiveFloat = Field(0.1, description="Sample time Ts (s). Thesis 2.5.1.")
    horizon: PositiveInt = Field(15, description="Prediction horizon N (steps). Thesis 2.5.1.")
    duration: PositiveFloat = Field(30.0, description="Mission duration T (s).")
    formulation: Literal["extended", "thesis"] = Field(
        "extended",
        description="`thesis`: (2.28) with the objective (2.11)–(2.16) only; `extended`: "
        "adds the terminal reward and the attractor (docs/formulation.md).",
    )
    lambda_: PositiveFloat | None = Field(
        None,
        alias="lambda",
        description="Penalty weight λ of (2.11), normalised: the NLP uses λ·π r² max h so "
        "one value works across maps (dimensionless). Default: 4e-4 for `thesis` "
        "(λ e^{4γ} ≈ 0.02, the spiral band), 6e-3 for `extended`, where λ Σ overlaps is "
        "the covered fraction of a footprint (docs/formulation.md).",
    )
    gamma: PositiveFloat = Field(
        1.0,
        description="Exponent γ of the overlap penalty (2.18), normalised by r² "
        "(dimensionless; the NLP uses γ/r²).",
    )
    no_fly_margin: NonNegativeFloat = Field(
        0.1,
        description="Clearance kept from no-fly zones on top of the chord sag between "
        "samples (m).",
    )
    obstacle_slots: PositiveInt = Field(
        6, le=32,
        description="Obstacles (convex pieces of holes, no-fly polygons and the pockets of "
        "a non-convex area) each MPC stage is kept out of per solve (count): the nearest "
        "pieces the stage can reach each get a separating half-plane; a plan is still "
        "checked against every piece.",
    )
    density_components: PositiveInt = Field(
        8, le=256,
        description="Map components the MPC's NLP sees per solve (count): a map with more "
        "has the components of highest peak density within the horizon's reach chosen "
        "every solve, so set-up and per-step time stop growing with the map's size; a map "
        "with at most this many is built into the NLP exactly.",
    )
    past: PastPenaltySettings = Field(default_factory=PastPenaltySettings)
    solver: SolverSettings = Field(default_factory=SolverSettings)
    terminal: TerminalSettings = Field(default_factory=TerminalSettings)
    attractor: AttractorSettings = Field(default_factory=AttractorSettings)
    offline: OfflineSettings = Field(default_factory=OfflineSettings)
    route: RouteSettings = Field(default_factory=RouteSettings)
    rollout: RolloutSettings = Field(default_factory=RolloutSettings)

    @property
    def effective_lambda(self) -> float:
        """λ as used by the NLP (normalised), with the formulation's default."""
        if self.lambda_ is not None:
            return float(self.lambda_)
        return DEFAULT_LAMBDA[self.formulation]


DEFAULT_LAMBDA = {"thesis": 4e-4, "extended": 6e-3}
