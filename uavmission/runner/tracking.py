"""Search and track as loop parts (thesis chapter 3): the components of a run, its
closed loop without I/O, and the summary's tracking figures.

The loop is :class:`~uavmission.runner.loop.ClosedLoop` with a
:class:`~uavmission.runner.target.TargetScenario` (the true target, detections and the
Gaussian-mixture filter) and a :class:`~uavmission.runner.pilots.TrackingPilot` (the
tracking MPC (3.43) on the belief), flying the planning model (3.40) for the UAV.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from uavmission.config.target import Target
from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture
from uavmission.estimators.gm_filter import GMFilter
from uavmission.planners.base import CoverageProblem
from uavmission.planners.tracking_mpc import TrackingMPC, TrackingProblem
from uavmission.runner.loop import ClosedLoop, Navigation, Progress
from uavmission.runner.pilots import LoopCounts, TrackingPilot
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import RecordList, distance
from uavmission.runner.summary import quantiles
from uavmission.runner.target import TargetScenario, move_truth
from uavmission.vehicles import DoubleIntegratorVehicle


@dataclass(frozen=True)
class TrackParts:
    """The components of a search-and-track run, built from a mission.

    Parameters
    ----------
    problem : CoverageProblem
        The UAV's numbers (Ts, r, limits, start) and the map its coverage is measured on.
    target : Target
        The mission's target section.
    filter : GMFilter
        The Bayes filter.
    horizon : int
        N of the tracking MPC.
    inner_loop_lag : float
        τ of the flown vehicle's inner-loop lag the MPC predicts with (s); 0: the double
        integrator (the planning model flown exactly).
    """

    problem: CoverageProblem
    target: Target
    filter: GMFilter
    horizon: int
    inner_loop_lag: float = 0.0

    @property
    def prior(self) -> GaussianMixture:
        """The initial belief p(x_0) over the filter's state (ω appended for a turn)."""
        return GaussianMixture(*self.target.state_prior_arrays())

    def mpc(self) -> TrackingMPC:
        """A fresh tracking MPC (3.43).

        Returns
        -------
        TrackingMPC
        """
        p = self.problem
        return TrackingMPC(TrackingProblem.from_settings(
            self.target.mpc, radius=p.radius, max_speed=p.max_speed, max_accel=p.max_accel,
            sample_time=p.sample_time, horizon=self.horizon, target_matrix=self.filter.A,
            noise=self.filter.noise, motion=self.filter.motion,
            search=getattr(self.target, "search", None), inner_loop_lag=self.inner_loop_lag))


@dataclass(frozen=True)
class FlightParts:
    """A flown vehicle for a search-and-track loop (``simulate --plant/--wind/--gps``).

    Parameters
    ----------
    vehicle : Vehicle
        What is flown (the quadrotor behind the PX4-like cascade, or the double integrator).
    navigation : Navigation
        The estimate's source (GPS error).
    wind : Disturbance or None
        The wind (logged with each row).
    reference : Reference
        The controller's reference, kept current by the pilot.
    truth_envelope : FlightEnvelope
        The mission's own shapes and band the true path is judged against.
    """

    vehicle: Any
    navigation: Navigation
    wind: Any
    reference: Any
    truth_envelope: Any


def initial_truth(target: Target, prior: GaussianMixture, rng: np.random.Generator
                  ) -> np.ndarray:
    """The target's true initial state: given in the mission, or drawn from the prior.

    Parameters
    ----------
    target : Target
        The target section.
    prior : GaussianMixture
        The prior.
    rng : numpy.random.Generator
        The run's target stream.

    Returns
    -------
    numpy.ndarray
        (4,) state, or (5,) [x, y, vx, vy, ω] for a ``coordinated-turn`` target (ω given,
        else drawn from its prior with ``sample``, else the prior's mean).
    """
    turn = getattr(target, "model", "constant-velocity") == "coordinated-turn"
    if target.truth.state is not None:
        x = np.asarray(target.truth.state, float)
    else:
        m = int(rng.choice(prior.n_components, p=prior.weights / prior.weights.sum()))
        x = rng.multivariate_normal(prior.means[m][:4], prior.covs[m][:4, :4])
    if not turn:
        return x
    tr, omega = target.turn_rate, target.truth.turn_rate
    if omega is None:
        omega = (rng.normal(tr.prior_mean, tr.prior_std) if target.truth.sample
                 else tr.prior_mean)
    return np.append(x, float(omega))


def head_start(parts: TrackParts, prior: GaussianMixture, truth: np.ndarray,
               rng: np.random.Generator) -> tuple[GaussianMixture, np.ndarray]:
    """Late arrival: the target moves ``target.head_start_s`` before the UAV starts.

    The truth moves by its model with the run's target stream; the prior is predicted
    (3.21) (or (3.28)–(3.29)) and reduced (Algorithm 1) once per sample, as the filter
    does between looks, with no look taken.

    Parameters
    ----------
    parts : TrackParts
        The components.
    prior : GaussianMixture
        p(x) when the target starts.
    truth : numpy.ndarray
        The true initial state.
    rng : numpy.random.Generator
        The run's target stream.

    Returns
    -------
    tuple
        (the belief when the UAV starts, the true state then).
    """
    n = int(round(float(getattr(parts.target, "head_start_s", 0.0))
                  / parts.problem.sample_time))
    f = parts.filter
    for _ in range(n):
        prior = f.reduce(f.predict(prior))
        truth = move_truth(truth, f.A, f.noise, rng, f.motion)
    return prior, truth


def tracking_loop(parts: TrackParts, seed: int, sinks: list[Any], *, timing: bool = True,
                  counts: LoopCounts | None = None, stop: Any = None,
                  progress: Progress | None = None, build_mpc: bool = True,
                  flight: FlightParts | None = None, common_paths: bool = False
                  ) -> ClosedLoop:
    """The closed loop of a search-and-track run.

    Random streams (``seed``): the initial truth (if sampled), the target's disturbance
    and the measurement noise share one generator; the region test has its own, so it
    cannot change the run.

    Parameters
    ----------
    parts : TrackParts
        The components.
    seed : int
        The run's seed.
    sinks : list
        The loop's outputs.
    timing : bool
        Keep wall-clock times (False: NaN).
    counts : LoopCounts, optional
        Counters.
    stop : object, optional
        The stop mechanism.
    progress : callable, optional
        ``progress(done, total)``.
    build_mpc : bool
        Build the tracking MPC now; False: the caller sets ``loop.pilot.mpc`` before
        running (so the build can be interrupted, :func:`uavmission.util.signals.
        interruptible`).
    flight : FlightParts, optional
        A flown vehicle (the quadrotor, wind, navigation error): the estimate drives the
        filter's footprint and the planner, the truth decides the detections; None: the
        planning model (3.40) flown exactly.
    common_paths : bool
        Draw the measurement noise from a stream of its own (``[seed, 2]``), so the
        target's path depends on the seed only, not on when it was seen: runs of two
        vehicles or planners on one seed chase the same target (the bench's paired
        comparison). False (the default): the one stream above.

    Returns
    -------
    ClosedLoop
    """
    p = parts.problem
    rng = np.random.default_rng(seed)
    prior = parts.prior
    truth = initial_truth(parts.target, prior, rng)
    prior, truth = head_start(parts, prior, truth, rng)
    scenario = TargetScenario(truth, parts.filter.A, parts.filter.noise, parts.filter.R,
                              parts.filter, prior, p.radius, rng,
                              np.random.default_rng([seed, 1]), timing,
                              motion=parts.filter.motion,
                              measurement_rng=(np.random.default_rng([seed, 2])
                                               if common_paths else None))
    counts = counts or LoopCounts()
    loop: ClosedLoop
    f = flight
    pilot = TrackingPilot(parts.mpc() if build_mpc else None, p.envelope, counts,
                          lambda *e: loop.emit(*e), timing,
                          reference=None if f is None else f.reference)
    loop = ClosedLoop(
        pilot=pilot,
        vehicle=(DoubleIntegratorVehicle(p.start, p.sample_time, 0.0, None) if f is None
                 else f.vehicle),
        grid=CoverageGrid(p.mixture, p.bounds, p.cell_size, p.radius),
        envelope=p.envelope if f is None else f.truth_envelope,
        steps=p.steps, counts=counts, sinks=sinks, target=scenario, stop=stop,
        progress=progress, navigation=None if f is None else f.navigation,
        wind=None if f is None else f.wind)
    return loop


def track_loop(parts: TrackParts, steps: int, seed: int, *, timing: bool = True,
               common_paths: bool = False) -> list[StepRecord]:
    """Run the search-and-track loop for ``steps`` samples without I/O (deterministic).

    Parameters
    ----------
    parts : TrackParts
        The components.
    steps : int
        Samples to run.
    seed : int
        The run's seed.
    timing : bool
        Keep wall-clock times.
    common_paths : bool
        The measurement noise on a stream of its own (see :func:`tracking_loop`).

    Returns
    -------
    list of StepRecord
        One per sample (the closing row left out).
    """
    rows = RecordList()
    loop = tracking_loop(parts, seed, [rows], timing=timing, common_paths=common_paths)
    loop.K = int(steps)
    outcome = loop.run()
    if outcome.failure is not None:
        raise outcome.failure
    return rows.records[:-1]


def track_figures(records: list[StepRecord], radius: float) -> dict[str, Any]:
    """The summary's tracking figures.

    Parameters
    ----------
    records : list of StepRecord
        The run's samples (without the closing row).
    radius : float
        Footprint radius r (m).

    Returns
    -------
    dict
        first_detection_s, in_view_fraction, distance_after_detection_m, components,
        filter_time_ms, solve_time_ms, truth_in_region_fraction, solver_failures,
        footprint_radius_m.
    """
    det = [i for i, s in enumerate(records) if s.target.detected]
    first = det[0] if det else None
    after = records[first:] if first is not None else []
    dist = [distance(s) for s in after]
    comps = [s.target.belief.n_components for s in records]
    f_ms = [s.target.filter_ms for s in records]
    s_ms = [1000.0 * float(s.solve.solve_time_s) for s in records if s.solve is not None]
    return {
        "first_detection_s": None if first is None else float(records[first].t),
        "in_view_fraction": (float(np.mean([s.target.detected for s in after]))
                             if after else None),
        "distance_after_detection_m": {
            "mean": float(np.mean(dist)) if dist else None,
            "max": float(np.max(dist)) if dist else None},
        "components": {"median": float(np.median(comps)) if comps else None,
                       "max": int(max(comps)) if comps else None},
        "filter_time_ms": {k: v for k, v in quantiles(f_ms).items() if k in ("median", "p95")},
        "solve_time_ms": {k: v for k, v in quantiles(s_ms).items() if k in ("median", "p95")},
        "truth_in_region_fraction": (float(np.mean([s.target.in_region for s in records]))
                                     if records else None),
        "solver_failures": int(sum(not s.solve.success for s in records if s.solve)),
        "footprint_radius_m": radius,
    }


