"""Pilots: how a planner's answer becomes what the vehicle is told to do.

A pilot is asked once per sample, with the true state (for the ideal model) and the
estimate (what a real vehicle knows), and returns a :class:`Decision`: the acceleration
an ideal vehicle applies, the planner's answer and the horizon to log; when it flies a
controller it also keeps the :class:`~uavmission.vehicles.reference.Reference` current.
Every control is checked against the :class:`~uavmission.core.envelope.FlightEnvelope`
first; a control that breaks a limit is replaced by braking (counted and logged).

- :class:`DirectPilot` — ``plan``: the planner's control, checked, applied to the
  nominal double integrator (2.29) (the thesis' simulations, 2.5).
- :class:`SetpointPilot`, :class:`SlicePilot`, :class:`TrajectoryPilot` — ``simulate``'s
  three command modes (:data:`COMMANDS`).
- :class:`TrackingPilot` — search and track: the tracking MPC (3.43) on the belief.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from uavmission.core.discretise import path_controls
from uavmission.core.envelope import FlightEnvelope, StartAdjustments
from uavmission.core.trajectory import Trajectory
from uavmission.planners.base import CoveragePlanner, StepResult
from uavmission.runner.record import TargetStep
from uavmission.vehicles.reference import Reference

Emit = Callable[[float, str, str], None]


@dataclass
class Violations:
    """Samples of the true path that broke the mission's shapes or altitude band.

    Parameters
    ----------
    samples : dict
        Count per kind: ``area`` (outside), ``no_fly`` (inside a zone), ``altitude``.
    worst_m : dict
        Largest distance per kind (m): outside the area, into a zone, off the band.
    first_s : dict
        Time of the first sample per kind (s).
    """

    samples: dict[str, int] = field(
        default_factory=lambda: {"area": 0, "no_fly": 0, "altitude": 0})
    worst_m: dict[str, float] = field(
        default_factory=lambda: {"area": 0.0, "no_fly": 0.0, "altitude": 0.0})
    first_s: dict[str, float | None] = field(
        default_factory=lambda: {"area": None, "no_fly": None, "altitude": None})

    def add(self, kind: str, distance: float, t: float) -> bool:
        """Count one violating sample; True when it is the first of its kind.

        Parameters
        ----------
        kind : str
            ``area``, ``no_fly`` or ``altitude``.
        distance : float
            How far past the boundary (m).
        t : float
            When (s).

        Returns
        -------
        bool
        """
        self.samples[kind] += 1
        self.worst_m[kind] = max(self.worst_m[kind], float(distance))
        first = self.first_s[kind] is None
        if first:
            self.first_s[kind] = float(t)
        return first

    @property
    def total(self) -> int:
        """Violating samples of every kind."""
        return sum(self.samples.values())

    def figures(self) -> dict[str, dict[str, Any]]:
        """The summary's ``violations`` block: samples, worst (m), first (s) per kind.

        Returns
        -------
        dict
        """
        return {k: {"samples": self.samples[k], "worst_m": self.worst_m[k],
                    "first_s": self.first_s[k]} for k in self.samples}


@dataclass
class LoopCounts:
    """What went wrong or was changed during a run, for the summary.

    Parameters
    ----------
    solver_failures : int
        Solves that failed (the planner used its own fallback).
    limit_fallbacks : int
        Controls that broke a limit and were replaced by braking.
    unsafe_steps : int
        Steps where even braking left the limits.
    hold_steps : int
        Steps a flown vehicle held position for want of a plan.
    area_violations : int
        Flown (true) positions outside the area or inside a no-fly zone.
    violations : Violations
        The same by kind, with the altitude band and the worst distances.
    start : StartAdjustments
        Starts moved before they were handed to the planner.
    solve_ms : list of float
        Solve time of every solve (ms).
    """

    solver_failures: int = 0
    limit_fallbacks: int = 0
    unsafe_steps: int = 0  # even braking could not keep the next position allowed
    hold_steps: int = 0
    area_violations: int = 0  # true (flown) positions outside the area or in a zone
    violations: Violations = field(default_factory=Violations)
    start: StartAdjustments = field(default_factory=StartAdjustments)
    solve_ms: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class Decision:
    """A pilot's answer for one sample.

    Parameters
    ----------
    control : numpy.ndarray
        (2,) acceleration an ideal vehicle applies over the sample.
    solve : StepResult or None
        The planner's answer when it was asked.
    predicted : numpy.ndarray or None
        The horizon to log.
    fallback : bool
        Whether the planner's control was replaced.
    """

    control: np.ndarray
    solve: StepResult | None = None
    predicted: np.ndarray | None = None
    fallback: bool = False


class Pilot(Protocol):
    """Turns the planner's answers into controls and references, sample by sample."""

    reference: Reference | None

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """The decision for sample ``k``.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state.
        estimate : numpy.ndarray
            (4,) estimated state.
        target : TargetStep or None
            The target part's view at this sample.

        Returns
        -------
        Decision
        """


class _Checked:
    """The checks every pilot makes of a planner's answer."""

    def __init__(self, envelope: FlightEnvelope, counts: LoopCounts, emit: Emit) -> None:
        self.envelope = envelope
        self.counts = counts
        self.emit = emit

    def _solved(self, t: float, res: StepResult, note: str = "") -> np.ndarray:
        self.counts.solve_ms.append(1000.0 * float(res.solve_time_s))
        if not res.success:
            self.counts.solver_failures += 1
            self.emit(t, "warning", f"t={t:.2f} s: solver failed ({res.status}){note}")
        return np.asarray(res.control, dtype=float).reshape(-1)


class DirectPilot(_Checked):
    """``plan``: apply the planner's control to the nominal model, after the checks.

    Parameters
    ----------
    planner : CoveragePlanner
        Reset for the mission already.
    envelope : FlightEnvelope
        The limits every control is checked against.
    counts : LoopCounts
        Where failures and fallbacks are counted.
    emit : callable
        ``emit(t, level, message)`` for the log.
    """

    reference = None

    def __init__(self, planner: CoveragePlanner, envelope: FlightEnvelope, counts: LoopCounts,
                 emit: Emit) -> None:
        super().__init__(envelope, counts, emit)
        self.planner = planner

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """Solve from the true state; brake when the control breaks a limit.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state (the planner's own model: no estimate error).
        estimate : numpy.ndarray
            Unused.
        target : TargetStep or None
            Unused.

        Returns
        -------
        Decision
        """
        # a start outside a navigation margin is planned from its nearest feasible point
        res = self.planner.step(self.envelope.feasible_start(state, self.counts.start))
        u = self._solved(t, res, "; planner used its fallback")
        why = self.envelope.check(state, u)
        if why is not None:
            self.counts.limit_fallbacks += 1
            u = self.envelope.braking(state)
            self.emit(t, "warning",
                      f"t={t:.2f} s: control rejected ({why}); braking within a_max instead")
            still = self.envelope.check(state, u)
            if still is not None:
                self.counts.unsafe_steps += 1
                self.emit(t, "error", f"t={t:.2f} s: even braking leaves the limits ({still})")
        pred = None if res.predicted is None else np.asarray(res.predicted, dtype=float)
        return Decision(u, res, pred, why is not None)


class _FlightPilot(_Checked):
    """What the three ``simulate`` command modes share: the start handed to the planner,
    the checks, PX4-Hold-like braking on the real vehicle, and the reference.

    Parameters
    ----------
    planner : CoveragePlanner
        Reset for the mission already.
    envelope : FlightEnvelope
        The limits.
    counts : LoopCounts
        Counters.
    emit : callable
        ``emit(t, level, message)``.
    reference : Reference
        The reference the vehicle's controller follows (kept current here).
    ideal : bool
        The vehicle applies the planned acceleration itself (double integrator).
    a_hard : float
        The strongest braking the vehicle can give (2.27), for the hold path.
    """

    def __init__(self, planner: CoveragePlanner, envelope: FlightEnvelope, counts: LoopCounts,
                 emit: Emit, reference: Reference, *, ideal: bool, a_hard: float) -> None:
        super().__init__(envelope, counts, emit)
        self.planner = planner
        self.reference = reference
        self.ideal = ideal
        self.a_hard = a_hard
        self.Ts = envelope.sample_time
        self.lead_steps = 2 + int(math.ceil(reference.ff.lead / self.Ts))
        self.hold: np.ndarray | None = None  # stopping point held while the planner fails

    def _seen(self, estimate: np.ndarray) -> np.ndarray:
        return self.envelope.feasible_start(estimate, self.counts.start)

    def _solve(self, t: float, estimate: np.ndarray) -> tuple[StepResult, np.ndarray,
                                                                np.ndarray, bool, bool]:
        """Solve from the estimate; returns (result, start used, control, rejected, hold)."""
        seen = self._seen(estimate)
        res = self.planner.step(seen)
        u = self._solved(t, res)
        rejected = self.envelope.check(seen, u) is not None
        if rejected:
            self.counts.limit_fallbacks += 1
            u = self.envelope.braking(seen)
            self.emit(t, "warning", f"t={t:.2f} s: control rejected; braking")
        holding = not self.ideal and (rejected or not res.success)
        if holding:
            # Like PX4's Hold failsafe: without a plan the autopilot brakes to rest and
            # holds there, instead of drifting with the wind.
            if self.hold is None:
                states_b, controls_b = self.envelope.braking_path(estimate, self.a_hard)
                self.hold = states_b[-1, :2]
                self.reference.set_path(t, states_b, controls_b)
                self.emit(t, "warning", f"t={t:.2f} s: no valid plan; braking to hold at "
                          f"({self.hold[0]:.2f}, {self.hold[1]:.2f}) until the planner "
                          "recovers")
            self.counts.hold_steps += 1
        elif rejected:  # the double integrator brakes, as plan does
            self.reference.set(t, seen[:2], seen[2:], u)
        else:
            self.hold = None
        return res, seen, u, rejected, holding


class SetpointPilot(_FlightPilot):
    """``setpoint``: solve every sample from the estimate; the reference is the planned
    path from the estimate (position, velocity and acceleration feed-forward).

    Parameters
    ----------
    planner : CoveragePlanner
        Reset for the mission already.
    envelope : FlightEnvelope
        The limits.
    counts : LoopCounts
        Counters.
    emit : callable
        ``emit(t, level, message)``.
    reference : Reference
        The reference the vehicle's controller follows.
    ideal : bool
        The vehicle applies the planned acceleration itself.
    a_hard : float
        The strongest braking the vehicle can give (2.27).
    """

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """Solve from the estimate and send the first planned sample.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state (unused: the vehicle only knows its estimate).
        estimate : numpy.ndarray
            (4,) estimated state.
        target : TargetStep or None
            Unused.

        Returns
        -------
        Decision
        """
        res, seen, u, rejected, holding = self._solve(t, estimate)
        pred = np.asarray(res.predicted, dtype=float)
        if not (rejected or holding):
            n = self.lead_steps
            # the control applied now, then the predicted path (for the lead)
            self.reference.set_path(t, [seen, *pred[1:n]],
                                    [u, *path_controls(pred[:n + 1], self.Ts)[1:]])
        return Decision(u, res, pred, rejected or holding)


class SlicePilot(_FlightPilot):
    """``waypoint-slice`` (thesis 2.6.6): solve every m samples from the estimate and fly
    the next m predicted positions, one per Ts (with the predicted velocity as
    feed-forward unless ``waypoint_feed_forward`` is off); in between the planner only
    observes the estimate, so its warm start shifts by m.

    Parameters
    ----------
    *args
        As :class:`_FlightPilot`.
    slice_steps : int
        m, samples per slice.
    feed_forward : bool
        Send each waypoint with its predicted velocity (PX4 position + velocity setpoint).
    **kwargs
        As :class:`_FlightPilot`.
    """

    def __init__(self, *args: Any, slice_steps: int, feed_forward: bool, **kwargs: Any
                 ) -> None:
        super().__init__(*args, **kwargs)
        self.slice_steps = int(slice_steps)
        self.feed_forward = bool(feed_forward)
        self.slice: np.ndarray | None = None
        self.slice_start = 0

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """Solve at the start of a slice, else fly the slice's next waypoint.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state (unused).
        estimate : numpy.ndarray
            (4,) estimated state.
        target : TargetStep or None
            Unused.

        Returns
        -------
        Decision
        """
        u = np.zeros(2)
        res = pred = None
        fallback = False
        if (k - self.slice_start) % self.slice_steps == 0 or self.slice is None:
            res, _, u, rejected, holding = self._solve(t, estimate)
            pred = np.asarray(res.predicted, dtype=float)
            fallback = rejected or holding
            self.slice, self.slice_start = (None, k) if fallback else (pred, k)
            if not fallback and self.feed_forward:
                # The slice as a timed trajectory: the ZOH path through the predicted
                # waypoints (PX4 position + velocity + acceleration).
                self.reference.set_path(t, pred[:-1], path_controls(pred, self.Ts))
        else:
            self.planner.observe(self._seen(estimate))
        if self.slice is not None:
            j = min(k - self.slice_start + 1, len(self.slice) - 1)
            prev, nxt = self.slice[j - 1], self.slice[j]
            if not self.feed_forward:
                # Position-only waypoint j, held for one Ts.
                self.reference.set(t + self.Ts, nxt[:2], (0.0, 0.0), (0.0, 0.0),
                                   feed_forward=False)
            if self.ideal:  # the double integrator flies the predicted controls
                u = (nxt[2:] - prev[2:]) / self.Ts
        return Decision(u, res, pred, fallback)


class TrajectoryPilot(_FlightPilot):
    """``trajectory``: track a plan made beforehand on the nominal model (the field-trial
    method), with position, velocity and acceleration feed-forward.

    Parameters
    ----------
    *args
        As :class:`_FlightPilot`.
    plan : Trajectory or None
        The whole mission, planned beforehand (may be set after construction, before the
        first step).
    horizon : int
        Samples of the plan shown as the horizon in the log.
    **kwargs
        As :class:`_FlightPilot`.
    """

    def __init__(self, *args: Any, plan: Trajectory | None, horizon: int, **kwargs: Any
                 ) -> None:
        super().__init__(*args, **kwargs)
        self.plan = plan
        self.horizon = int(horizon)

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """The plan's sample ``k`` and the path from it.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            Unused.
        estimate : numpy.ndarray
            Unused.
        target : TargetStep or None
            Unused.

        Returns
        -------
        Decision
        """
        plan, n = self.plan, self.lead_steps
        if plan is None:
            raise ValueError("the trajectory pilot has no plan to fly")
        # the planned path from sample k, long enough for the feed-forward lead
        self.reference.set_path(t, plan.states[k: k + n], plan.controls[k: k + n])
        return Decision(plan.controls[k], None, plan.states[k: k + self.horizon + 1])


class TrackingPilot(_Checked):
    """Search and track: the tracking MPC (3.43) plans on the target part's belief.

    On the ideal model the first planned control is applied; on a flown vehicle
    (``reference`` given) the planned path from the estimate is the controller's reference
    (position, velocity and acceleration feed-forward), as the ``setpoint`` command.

    Parameters
    ----------
    mpc : TrackingMPC
        The tracking planner.
    envelope : FlightEnvelope
        The limits.
    counts : LoopCounts
        Counters.
    emit : callable
        ``emit(t, level, message)``.
    timing : bool
        Keep solve times (False: NaN, for byte-identical reruns).
    reference : Reference, optional
        The flown vehicle's reference (kept current here); None: the ideal model.
    """

    def __init__(self, mpc: Any, envelope: FlightEnvelope, counts: LoopCounts, emit: Emit,
                 timing: bool = True, reference: Reference | None = None) -> None:
        super().__init__(envelope, counts, emit)
        self.mpc = mpc
        self.timing = timing
        self.reference = reference
        self.Ts = envelope.sample_time
        self.lead_steps = (2 + int(math.ceil(reference.ff.lead / self.Ts))
                           if reference is not None else 0)

    def decide(self, k: int, t: float, state: np.ndarray, estimate: np.ndarray,
               target: TargetStep | None) -> Decision:
        """Plan on the belief from the estimate.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Time (s).
        state : numpy.ndarray
            (4,) true state.
        estimate : numpy.ndarray
            (4,) estimated state: the MPC plans from it.
        target : TargetStep
            The belief and whether the target is in view.

        Returns
        -------
        Decision
        """
        if target is None:
            raise ValueError("the tracking pilot needs the target part")
        res = self.mpc.step(estimate, target.belief, in_view=target.detected)
        if not self.timing:
            res.solve_time_s = float("nan")
        u = self._solved(t, res)
        why = self.envelope.check(estimate, u)
        if why is not None:
            self.counts.limit_fallbacks += 1
            u = self.envelope.braking(estimate)
            self.emit(t, "warning", f"t={t:.2f} s: control rejected ({why}); braking")
        pred = np.asarray(res.predicted, float)
        if self.reference is not None:
            if why is None:
                n = self.lead_steps
                self.reference.set_path(t, [estimate, *pred[1:n]],
                                        [u, *path_controls(pred[:n + 1], self.Ts)[1:]])
            else:
                self.reference.set(t, estimate[:2], estimate[2:], u)
        return Decision(u, res, pred, why is not None)


COMMANDS: dict[str, type[_FlightPilot]] = {
    "setpoint": SetpointPilot,
    "waypoint-slice": SlicePilot,
    "trajectory": TrajectoryPilot,
}
