"""The closed loop: one short loop over injected parts drives every command.

Per sample k (t = k Ts):

1. the navigation part turns the true state into the estimate the vehicle knows;
2. the target part, when there is one, looks from the true position, measures, and
   updates its belief at the estimate (thesis chapter 3);
3. the pilot asks the planner and checks its answer against the flight envelope;
4. the vehicle flies the sample;
5. the step is committed — the coverage metric H_k (2.20) advanced with the true
   position, one :class:`~uavmission.runner.record.StepRecord` handed to every sink —
   inside the stop mechanism's shield, so an interrupt never leaves the sinks apart.

An interrupt or a failure anywhere else discards the step in progress; the loop then
hands the sinks a closing row (the state reached by the last committed control) and
returns why it stopped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.core.envelope import FlightEnvelope
from uavmission.runner.pilots import LoopCounts, Pilot
from uavmission.runner.record import StepRecord
from uavmission.runner.target import TargetScenario
from uavmission.util.signals import Terminated, active_request, shield, stop_reason
from uavmission.vehicles.base import Disturbance, Vehicle, VehicleSnapshot

Progress = Callable[[int, int], None]


class Sink(Protocol):
    """An output of the loop: consumes every committed record and every log event."""

    def step(self, record: StepRecord) -> None:
        """Take one committed record.

        Parameters
        ----------
        record : StepRecord
        """

    def event(self, t: float, level: str, message: str) -> None:
        """Take one log event.

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            info, warning or error.
        message : str
        """


class Stop(Protocol):
    """The stop mechanism as the loop sees it (:class:`uavmission.util.signals.StopRequest`)."""

    def check(self) -> None:
        """Re-raise a stop request that a library swallowed."""

    def clear(self) -> None:
        """Forget the request once it has been acted on."""


class Navigation:
    """The estimate the vehicle knows: truth plus a navigation error.

    Parameters
    ----------
    error : Disturbance
        [ex, ey, ez, evx, evy, evz] at time t.
    """

    def __init__(self, error: Disturbance) -> None:
        self.error = error
        self.horizontal_errors: list[float] = []

    def estimate(self, t: float, x4: np.ndarray) -> np.ndarray:
        """The estimated state at ``t``.

        Parameters
        ----------
        t : float
            Time (s).
        x4 : numpy.ndarray
            (4,) true state [x, y, vx, vy].

        Returns
        -------
        numpy.ndarray
            (4,) estimate.
        """
        e = self.error.at(t)
        return np.array([x4[0] + e[0], x4[1] + e[1], x4[2] + e[3], x4[3] + e[4]])

    def sample(self, t: float, x4: np.ndarray) -> np.ndarray:
        """The estimate at ``t`` of a sample the planner is asked at; its horizontal error
        is kept (``horizontal_errors``, the summary's navigation error).

        Parameters
        ----------
        t : float
            Time (s).
        x4 : numpy.ndarray
            (4,) true state.

        Returns
        -------
        numpy.ndarray
            (4,) estimate.
        """
        est = self.estimate(t, x4)
        e = self.error.at(t)
        self.horizontal_errors.append(float(np.hypot(e[0], e[1])))
        return est


@dataclass(frozen=True)
class LoopOutcome:
    """How a loop ended.

    Parameters
    ----------
    steps : int
        Committed steps (the closing row is at t = steps · Ts).
    reason : str
        ``completed``, or why it stopped (see :func:`uavmission.util.signals.stop_reason`).
    failure : BaseException or None
        The exception that ended it, when it failed.
    stopped : BaseException or None
        The stop request that ended it (KeyboardInterrupt or Terminated).
    """

    steps: int
    reason: str
    failure: BaseException | None = None
    stopped: BaseException | None = None


def check_truth(envelope: FlightEnvelope, counts: LoopCounts, t: float, x: np.ndarray,
                z: float, emit: Callable[[float, str, str], None]) -> None:
    """Count a true position outside the mission's shapes or altitude band (and log the
    first sample of each kind).

    Parameters
    ----------
    envelope : FlightEnvelope
        The mission's own shapes and altitude band (no navigation margin).
    counts : LoopCounts
        Where the violations are counted (``area_violations``, ``violations``).
    t : float
        Time of the position (s).
    x : numpy.ndarray
        (4,) true state.
    z : float
        True altitude above home (m).
    emit : callable
        ``emit(t, level, message)`` for the log.
    """
    log = counts.violations
    hit = envelope.intrusion(x[:2])
    if hit is not None:
        kind, depth = hit
        counts.area_violations += 1
        if log.add(kind, depth, t):
            where = "outside the area" if kind == "area" else "inside a no-fly zone"
            emit(t, "warning", f"t={t:.2f} s: the true position is {where} by "
                 f"{depth:.2f} m (first such sample; see violations in the summary)")
    if envelope.altitude_band is not None:
        excess = envelope.altitude_excess(z)
        if excess > 0.0 and log.add("altitude", excess, t):
            emit(t, "warning", f"t={t:.2f} s: the true altitude is {excess:.2f} m "
                 "outside the altitude band (first such sample)")


class ClosedLoop:
    """The per-step loop over injected parts.

    Parameters
    ----------
    pilot : Pilot
        Asks the planner, checks its answer, keeps the vehicle's reference.
    vehicle : Vehicle
        What is flown.
    grid : CoverageGrid
        The coverage metric's grid (fresh; the start is added here).
    envelope : FlightEnvelope
        The mission's own shapes and altitude band (no navigation margin): flown, true
        positions are checked against it.
    steps : int
        K, samples to run.
    counts : LoopCounts
        Shared with the pilot: failures, fallbacks, violations.
    sinks : list of Sink
        Outputs; each gets every committed record and event.
    navigation : Navigation, optional
        The estimate's source; present for flown runs (``simulate``).
    wind : Disturbance, optional
        Logged with each flown row.
    target : TargetScenario, optional
        Search and track.
    stop : Stop, optional
        The stop mechanism; default: the one :func:`uavmission.util.signals.stop_on_signals`
        has active, if any.
    progress : callable, optional
        ``progress(done, total)`` after every committed step.
    """

    def __init__(self, *, pilot: Pilot, vehicle: Vehicle, grid: CoverageGrid,
                 envelope: FlightEnvelope, steps: int, counts: LoopCounts,
                 sinks: list[Sink], navigation: Navigation | None = None,
                 wind: Disturbance | None = None, target: TargetScenario | None = None,
                 stop: Stop | None = None, progress: Progress | None = None) -> None:
        self.pilot, self.vehicle, self.grid, self.envelope = pilot, vehicle, grid, envelope
        self.K = int(steps)
        self.Ts = float(envelope.sample_time)
        self.counts = counts
        self.sinks = sinks
        self.navigation, self.wind, self.target = navigation, wind, target
        self.stop = stop
        self.progress = progress
        self.state = vehicle.state4()
        grid.add(self.state[:2])
        self.coverage = float(grid.covered_mass)  # H_0 of the normalised map (2.20)
        self.n = 0
        self.finished = False

    def emit(self, t: float, level: str, message: str) -> None:
        """Send a log event to every sink.

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            info, warning or error.
        message : str
        """
        for sink in self.sinks:
            sink.event(t, level, message)

    def run(self) -> LoopOutcome:
        """Run the K samples (or until a stop or a failure), then the closing row.

        Returns
        -------
        LoopOutcome
        """
        reason, failure, stopped = "completed", None, None
        try:
            for k in range(self.K):
                self._step(k)
        except (KeyboardInterrupt, Terminated) as exc:
            reason, stopped = stop_reason(exc), exc
            req = self._stop()
            if req is not None:
                req.clear()  # acted on: a later check must not raise it again
        except Exception as exc:  # a planner or solver failure: close the run, then report
            reason, failure = stop_reason(exc), exc
        self.finish()
        return LoopOutcome(self.n, reason, failure, stopped)

    def _stop(self) -> Stop | None:
        return self.stop if self.stop is not None else active_request()

    def finish(self) -> None:
        """Hand the sinks the closing row (once): the state reached by the last committed
        control, nothing applied.  Called by :meth:`run`; a caller whose setup was
        interrupted before :meth:`run` calls it so the outputs still hold the start."""
        if self.finished:
            return
        with shield():
            self._commit(self._closing_row())
            self.finished = True

    def _step(self, k: int) -> None:
        t = k * self.Ts
        x = self.state
        nav = self.navigation
        est = x
        if nav is not None:
            est = nav.sample(t, x)
        tgt = self.target.observe(x, est) if self.target is not None else None
        d = self.pilot.decide(k, t, x, est, tgt)
        req = self._stop()
        if req is not None:
            req.check()  # a request a solver swallowed stops the run here
        snap = self.vehicle.snapshot() if nav is not None else None
        self.vehicle.advance(t, self.pilot.reference, d.control)
        x_new = self.vehicle.state4()
        with shield():
            flown = nav is not None
            if flown:
                self._check_truth(t + self.Ts, x_new)
            accel = (x_new[2:] - x[2:]) / self.Ts if flown else d.control
            ref = self.pilot.reference
            record = StepRecord(
                k, t, x, accel, self.coverage, d.solve, d.predicted, d.fallback,
                estimate=est if flown else None,
                reference=ref.at(t)[:2] if (flown and ref is not None) else None,
                estimate_z=self._altitude_estimate(t, snap),
                vehicle=snap, wind=self.wind.at(t) if (flown and self.wind) else None,
                target=tgt)
            self.grid.add(x_new[:2])
            self._commit(record)
            self.state = x_new
            self.coverage = float(self.grid.covered_mass)
            self.n = k + 1
        if self.target is not None:
            self.target.advance()
        if self.progress is not None:
            self.progress(k + 1, self.K)

    def _altitude_estimate(self, t: float, snap: VehicleSnapshot | None) -> float | None:
        """The altitude the vehicle believes it is at (truth + vertical error)."""
        if snap is None or self.navigation is None:
            return None
        return float(snap.z + self.navigation.error.at(t)[2])

    def _check_truth(self, t: float, x: np.ndarray) -> None:
        """Count a true position outside the mission's shapes or altitude band."""
        check_truth(self.envelope, self.counts, t, x, self.vehicle.snapshot().z, self.emit)

    def _closing_row(self) -> StepRecord:
        t = self.n * self.Ts
        x = self.state
        nav = self.navigation
        flown = nav is not None
        ref = self.pilot.reference
        snap = self.vehicle.snapshot() if flown else None
        return StepRecord(
            self.n, t, x, np.zeros(2), self.coverage,
            estimate=nav.estimate(t, x) if flown else None,
            reference=ref.at(t)[:2] if (flown and ref is not None) else None,
            estimate_z=self._altitude_estimate(t, snap),
            vehicle=snap,
            wind=self.wind.at(t) if (flown and self.wind) else None,
            target=self.target.final() if self.target is not None else None,
            final=True)

    def _commit(self, record: StepRecord) -> None:
        for sink in self.sinks:
            sink.step(record)
