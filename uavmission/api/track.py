"""Search and track a moving target (thesis chapter 3): the ``simulate`` path of a mission
with a ``target`` section.

The closed loop is :class:`~uavmission.runner.loop.ClosedLoop` with a
:class:`~uavmission.runner.target.TargetScenario` (the true target, detections and the
Gaussian-mixture filter) and a :class:`~uavmission.runner.pilots.TrackingPilot` (the
tracking MPC (3.43) on the belief), flying the planning model (3.40) for the UAV.
:func:`track_loop` runs it without I/O (the bench uses it); :func:`run_track` writes the
run folder like ``simulate``: trajectory.csv (the plan columns, then the target's),
summary.json (with the tracking figures) and run.mcap with ``/target/truth``,
``/target/measurement``, ``/target/belief`` and ``/target/components``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.problem import coverage_problem
from uavmission.api.run import (
    RunWriter,
    base_summary,
    clean_json,
    quantiles,
)
from uavmission.config.loader import LoadedMission
from uavmission.config.target import Target
from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture
from uavmission.errors import InputError, Problem
from uavmission.estimators.gm_filter import GMFilter
from uavmission.planners.base import CoverageProblem
from uavmission.planners.tracking_mpc import TrackingMPC, TrackingProblem
from uavmission.runner.loop import ClosedLoop, Progress
from uavmission.runner.pilots import LoopCounts, TrackingPilot
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import CsvSink, McapSink, RecordList, csv_columns, distance
from uavmission.runner.target import TargetScenario
from uavmission.vehicles import DoubleIntegratorVehicle


# ----------------------------------------------------------------------------- settings
def target_settings(mission: Any, file: str = "<mission>") -> Target:
    """The mission's ``target`` section as a :class:`Target` (validating a plain dict).

    Parameters
    ----------
    mission : Mission
        The mission (or any object with a ``target`` attribute).
    file : str
        Named in errors.

    Returns
    -------
    Target

    Raises
    ------
    InputError
        No target section, or an invalid one.
    """
    raw = getattr(mission, "target", None)
    if raw is None:
        raise InputError(Problem(file, "the mission has no 'target' section", "target"))
    if isinstance(raw, Target):
        return raw
    from pydantic import ValidationError

    try:
        return Target.model_validate(raw)
    except ValidationError as exc:
        raise InputError([
            Problem(file, str(e["msg"]).removeprefix("Value error, "),
                    ".".join(["target", *[str(p) for p in e["loc"]]]))
            for e in exc.errors()
        ]) from None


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
    """

    problem: CoverageProblem
    target: Target
    filter: GMFilter
    horizon: int

    @property
    def prior(self) -> GaussianMixture:
        """The initial belief p(x_0)."""
        return GaussianMixture(*self.target.prior_arrays())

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
            noise=self.filter.noise))


def track_parts(mission: Any, target: Target, *, duration: float | None = None,
                max_components: int | None = None,
                threshold: float | None = None) -> TrackParts:
    """Build the components of a search-and-track run.

    Parameters
    ----------
    mission : Mission
        The mission.
    target : Target
        Its target section (see :func:`target_settings`).
    duration : float, optional
        Overrides T (s).
    max_components : int, optional
        Overrides the filter's reduction cap.
    threshold : float, optional
        Overrides the reduction threshold.

    Returns
    -------
    TrackParts
    """
    problem = coverage_problem(mission, duration=duration)
    filt = GMFilter.from_settings(target, radius=problem.radius,
                                  sample_time=problem.sample_time,
                                  max_components=max_components, threshold=threshold)
    return TrackParts(problem, target, filt, int(mission.planner.horizon))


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
        (4,) state.
    """
    if target.truth.state is not None:
        return np.asarray(target.truth.state, float)
    m = int(rng.choice(prior.n_components, p=prior.weights / prior.weights.sum()))
    return rng.multivariate_normal(prior.means[m], prior.covs[m])


def tracking_loop(parts: TrackParts, seed: int, sinks: list[Any], *, timing: bool = True,
                  counts: LoopCounts | None = None, stop: Any = None,
                  progress: Progress | None = None) -> ClosedLoop:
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

    Returns
    -------
    ClosedLoop
    """
    p = parts.problem
    rng = np.random.default_rng(seed)
    prior = parts.prior
    truth = initial_truth(parts.target, prior, rng)
    scenario = TargetScenario(truth, parts.filter.A, parts.filter.noise, parts.filter.R,
                              parts.filter, prior, p.radius, rng,
                              np.random.default_rng([seed, 1]), timing)
    counts = counts or LoopCounts()
    loop: ClosedLoop
    pilot = TrackingPilot(parts.mpc(), p.envelope, counts, lambda *e: loop.emit(*e), timing)
    loop = ClosedLoop(
        pilot=pilot, vehicle=DoubleIntegratorVehicle(p.start, p.sample_time, 0.0, None),
        grid=CoverageGrid(p.mixture, p.bounds, p.cell_size, p.radius), envelope=p.envelope,
        steps=p.steps, counts=counts, sinks=sinks, target=scenario, stop=stop,
        progress=progress)
    return loop


def track_loop(parts: TrackParts, steps: int, seed: int, *, timing: bool = True
               ) -> list[StepRecord]:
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

    Returns
    -------
    list of StepRecord
        One per sample (the closing row left out).
    """
    rows = RecordList()
    loop = tracking_loop(parts, seed, [rows], timing=timing)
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


@dataclass(frozen=True)
class TrackRun:
    """What :func:`run_track` produced.

    Parameters
    ----------
    summary : dict
        summary.json's content.
    outdir : pathlib.Path
        The run folder.
    interrupted : bool
        Stopped by a signal.
    stop_reason : str
        Why it stopped.
    steps : list of StepRecord
        The samples (without the closing row).
    """

    summary: dict[str, Any]
    outdir: Path
    interrupted: bool = False
    stop_reason: str = "completed"
    steps: list[StepRecord] = field(default_factory=list, repr=False)


def run_track(loaded: LoadedMission, outdir: str | Path, *, seed: int | None = None,
              duration: float | None = None, timing: bool = True, record: bool = True,
              snapshot_period: float = 0.5, progress: Progress | None = None) -> TrackRun:
    """Simulate the search and track of ``loaded``'s target; write the run folder.

    The UAV flies the planning model (3.40) exactly (no wind or GPS error on this path).

    Parameters
    ----------
    loaded : LoadedMission
        The mission, with a ``target`` section.
    outdir : str or pathlib.Path
        The run folder.
    seed : int, optional
        Overrides ``simulation.seed``.
    duration : float, optional
        Overrides T (s).
    timing : bool
        False: no wall-clock figures (byte-identical reruns).
    record : bool
        Write run.mcap.
    snapshot_period : float
        Simulation time between belief snapshots in the log (s).
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    TrackRun

    Raises
    ------
    InputError
        A bad target section.
    RunError
        The loop failed (the steps flown so far are written first).
    """
    mission = loaded.mission
    target = target_settings(mission, str(loaded.path))
    sim = getattr(mission, "simulation", None)
    seed = int(seed if seed is not None else getattr(sim, "seed", 0) or 0)
    parts = track_parts(mission, target, duration=duration)
    problem = parts.problem
    writer = RunWriter(loaded, outdir, problem=problem, record=record, timing=timing,
                       metadata={"planner": "track_mpc", "mode": "simulate",
                                 "settings": json.dumps({"seed": seed, "target": target.model_dump(
                                     mode="json")})})
    writer.open()
    counts, records = LoopCounts(), RecordList()
    csv = CsvSink(csv_columns(flown=False, target=True))
    loop = tracking_loop(parts, seed, [records, csv], timing=timing, counts=counts,
                         progress=progress)

    def summarise(reason: str) -> tuple[str, dict[str, Any]]:
        summary = base_summary(loaded, mode="simulate", planner="track_mpc", reason=reason,
                               traj=records.trajectory(), duration=problem.duration,
                               counts=counts, planned_steps=problem.steps,
                               wall_s=writer.wall_s(), timing=timing, recorded=writer.record)
        summary.update({
            "plant": "double-integrator", "command": "setpoint", "seed": seed,
            "target": target.model_dump(mode="json"),
            **track_figures(records.records[:-1], problem.radius),
            "solve_time_ms": quantiles(counts.solve_ms),
            # The UAV flies the planning model exactly on this path: no tracking error.
            "tracking_error_m": {"rms": 0.0, "max": 0.0},
            "max_tilt_deg": 0.0, "motor_saturation_fraction": 0.0})
        return csv.text(), clean_json(summary)

    reason, failure = writer.execute(loop, summarise, mcap=lambda rec: McapSink(
        rec, loop.grid, timing=timing, belief_period=snapshot_period))
    steps = records.records[:-1]
    writer.raise_failure("tracking simulation", len(steps), problem.steps, failure)
    return TrackRun(writer.summary, writer.out, writer.summary["status"] == "interrupted",
                    reason, steps)


def run_track_for_simulate(loaded: LoadedMission, outdir: str | Path, options: Any = None, *,
                           progress: Progress | None = None) -> TrackRun:
    """``simulate``'s entry for a mission with a ``target``.

    This path flies the planning model; asking for what it does not model (the quadrotor
    plant, wind, turbulence, GPS error) is a bad input rather than silently ignored.

    Parameters
    ----------
    loaded : LoadedMission
        The mission.
    outdir : str or pathlib.Path
        The run folder.
    options : SimulateOptions, optional
        seed, duration, timing and record are used.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    TrackRun

    Raises
    ------
    InputError
        An option this path does not model.
    """
    problems = [
        Problem("command line", f"not supported with a 'target' mission yet (got {value!r})",
                flag)
        for flag, value, neutral in (
            ("--plant", getattr(options, "plant", None), (None, "double-integrator")),
            ("--wind", getattr(options, "wind_speed", None), (None, 0.0)),
            ("--turbulence", getattr(options, "turbulence", None), (None, "none")),
            ("--gps", getattr(options, "gps", None), (None, "none")))
        if value not in neutral
    ]
    if problems:
        raise InputError(problems)
    return run_track(loaded, outdir, seed=getattr(options, "seed", None),
                     duration=getattr(options, "duration", None),
                     timing=bool(getattr(options, "timing", True)),
                     record=bool(getattr(options, "record", True)), progress=progress)


__all__ = ["TrackParts", "TrackRun", "initial_truth", "run_track",
           "run_track_for_simulate", "target_settings", "track_figures", "track_loop",
           "track_parts", "tracking_loop"]
