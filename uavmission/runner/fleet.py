"""The fleet's closed loop on the nominal model: one step per vehicle per sample.

Per sample k, around the single-vehicle parts (a :class:`~uavmission.runner.pilots.
DirectPilot` and a :class:`~uavmission.vehicles.DoubleIntegratorVehicle` per vehicle):

1. the vehicles plan — one after another in priority order (Gauss–Seidel), each with the
   plans its inbox holds (those made just before it at this sample when the comms
   delivered them), or all from the previous sample's plans (Jacobi), then a vehicle whose
   new plan comes closer than the separation to an earlier vehicle's new plan plans again
   with it; every control is checked against the vehicle's envelope by its pilot;
2. every vehicle flies the sample;
3. the step is committed inside the stop mechanism's shield: one
   :class:`~uavmission.runner.record.StepRecord` per vehicle (its ``coverage`` is the
   fleet's H_k), the fleet's coverage advanced with every new position, the separation
   between every pair of vehicles measured, flown and predicted.

A closing row per vehicle ends every run, as in :class:`~uavmission.runner.loop.ClosedLoop`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.fleet import FleetPlanner, member_problem, min_pair_distance
from uavmission.runner.loop import LoopOutcome, Progress, Sink, Stop
from uavmission.runner.pilots import Decision, DirectPilot, LoopCounts
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import IgnoringSink, RecordList
from uavmission.util.signals import Terminated, active_request, shield, stop_reason
from uavmission.vehicles import DoubleIntegratorVehicle


class FleetCoverage:
    """The fleet's coverage metric H_k (2.20): footprints of several radii on one grid.

    Parameters
    ----------
    problem : CoverageProblem
        The map, bounds and cell size.
    radii : list of float
        Every vehicle's footprint radius (m).
    """

    def __init__(self, problem: CoverageProblem, radii: list[float]) -> None:
        self.grids: dict[float, CoverageGrid] = {}
        covered = None
        for r in radii:
            if r in self.grids:
                continue
            g = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, r)
            if covered is None:
                covered = g.covered
            g.covered = covered
            self.grids[r] = g
        self.radii = list(radii)
        self.covered_mass = 0.0
        self.contribution = [0.0] * len(radii)

    @property
    def grid(self) -> CoverageGrid:
        """One of the grids (they share the covered cells)."""
        return next(iter(self.grids.values()))

    def add(self, i: int, position: np.ndarray) -> float:
        """Vehicle ``i``'s footprint at ``position``; returns the mass it newly covers.

        Parameters
        ----------
        i : int
            The vehicle.
        position : numpy.ndarray
            (2,) position (m).

        Returns
        -------
        float
        """
        gained = self.grids[self.radii[i]].add(np.asarray(position, float)[:2])
        self.covered_mass += gained
        self.contribution[i] += gained
        return gained


@dataclass
class Separation:
    """The least distances between two vehicles seen during a run (m).

    Parameters
    ----------
    flown : float
        Between flown positions at the same sample.
    segments : float
        Between the straight segments flown over the same sample.
    predicted : float
        Between predicted positions of the same stage, the plans made at one sample.
    violations : int
        Flown samples (per pair) closer than the separation.
    predicted_violations : int
        Plans (per pair and sample) closer than the separation somewhere.
    per_vehicle : list of float
        Each vehicle's least flown distance to any other.
    """

    flown: float = math.inf
    segments: float = math.inf
    predicted: float = math.inf
    violations: int = 0
    predicted_violations: int = 0
    per_vehicle: list[float] = field(default_factory=list)


def segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Least distance between two points moving straight from a0 to a1 and b0 to b1 over
    the same interval.

    Parameters
    ----------
    a0, a1, b0, b1 : numpy.ndarray
        (2,) positions.

    Returns
    -------
    float
    """
    d0 = np.asarray(a0, float)[:2] - np.asarray(b0, float)[:2]
    dd = (np.asarray(a1, float)[:2] - np.asarray(b1, float)[:2]) - d0
    den = float(dd @ dd)
    s = 0.0 if den <= 0.0 else min(max(-float(d0 @ dd) / den, 0.0), 1.0)
    return float(np.hypot(*(d0 + s * dd)))


class FleetMcapSink(IgnoringSink):
    """run.mcap of a fleet: per sample, every vehicle's ``/uav/<name>/pose`` and
    ``/plan/<name>/horizon`` (its footprint and predicted horizon), the fleet's
    ``/fleet/metrics`` (coverage, least distance) and the remaining map at its period.

    Parameters
    ----------
    recorder : RunRecorder
        The open log.
    grid : CoverageGrid
        The fleet's coverage grid.
    names : list of str
        Vehicle names.
    radii : list of float
        Their footprint radii (m).
    altitudes : list of float
        Their altitudes (m).
    """

    def __init__(self, recorder: Any, grid: CoverageGrid, names: list[str],
                 radii: list[float], altitudes: list[float]) -> None:
        self.rec, self.grid = recorder, grid
        self.names, self.radii, self.altitudes = names, radii, altitudes

    def fleet_step(self, t: float, states: list[np.ndarray],
                   predicted: list[np.ndarray | None], coverage: float,
                   final: bool = False) -> None:
        """Log one sample of every vehicle.

        Parameters
        ----------
        t : float
            Time (s).
        states : list of numpy.ndarray
            (4,) states.
        predicted : list
            (N + 1, 4) horizons or None.
        coverage : float
            The fleet's H at t.
        final : bool
            The closing row.
        """
        from uavmission.recording import messages as msg

        for name, x, pred, r, z in zip(self.names, states, predicted, self.radii,
                                       self.altitudes, strict=True):
            yaw = math.atan2(x[3], x[2]) if math.hypot(x[2], x[3]) > 1e-6 else 0.0
            pose = msg.pose(float(x[0]), float(x[1]), z, msg.yaw_quat(yaw))
            self.rec.log_message(f"/uav/{name}/pose", t, "foxglove.PoseInFrame",
                                 msg.pose_in_frame(t, msg.WORLD_FRAME, pose))
            ents = [msg.scene_entity(t, "footprint", cylinders=[
                msg.disc(float(x[0]), float(x[1]), 0.0, r, msg.color(0.2, 0.6, 1.0, 0.4))])]
            if pred is not None:
                ents.append(msg.scene_entity(t, "horizon", lines=[
                    msg.line_strip(np.asarray(pred)[:, :2], z, msg.color(1.0, 0.5, 0.0, 1.0))]))
            self.rec.log_message(f"/plan/{name}/horizon", t, "foxglove.SceneUpdate",
                                 msg.scene_update(ents))
        gaps = [float(np.hypot(*(a[:2] - b[:2]))) for j, a in enumerate(states)
                for b in states[:j]]
        self.rec.log_message("/fleet/metrics", t, "uavmission.FleetMetrics", {
            "timestamp": msg.stamp(t), "t": float(t), "coverage": float(coverage),
            "min_distance": min(gaps) if gaps else None, "final": bool(final)})
        self.rec.log_remaining(t, self.grid.remaining(), force=final)

    # step() is IgnoringSink's no-op: the fleet loop calls fleet_step() instead.

    def event(self, t: float, level: str, message: str) -> None:
        """Log one event.

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            info, warning or error.
        message : str
        """
        self.rec.log_event(t, level, message)


class _Resolver:
    """A planner view whose ``step`` plans again at the same sample (Jacobi conflicts)."""

    def __init__(self, planner: Any) -> None:
        self.planner = planner
        self.name = getattr(planner, "name", "mpc")

    def step(self, state: np.ndarray) -> StepResult:
        return self.planner.resolve(state)


class FleetLoop:
    """The fleet's loop over its vehicles' pilots and vehicles (module docs).

    Parameters
    ----------
    fleet : FleetPlanner
        Its planners reset for ``problem`` already (or by ``setup`` before :meth:`run`).
    problem : CoverageProblem
        The mission's numbers (with the navigation margin, as the planners see them).
    separation : float
        The fleet's separation (m).
    sinks : list of Sink
        Fleet-wide outputs (log events; records are kept per vehicle).
    progress : callable, optional
        ``progress(done, total)``.
    """

    def __init__(self, fleet: FleetPlanner, problem: CoverageProblem, *, separation: float,
                 sinks: list[Sink] | None = None, progress: Progress | None = None) -> None:
        self.fleet = fleet
        self.problem = problem
        self.separation = float(separation)
        self.sinks: list[Sink] = list(sinks or [])
        self.progress = progress
        self.stop: Stop | None = None
        self.K = problem.steps
        self.Ts = float(problem.sample_time)
        members = fleet.members
        self.n = len(members)
        self.names = [m.name for m in members]
        self.counts = [LoopCounts() for _ in members]
        self.records = [RecordList() for _ in members]
        # every vehicle's controls are checked against the mission's shapes with its limits
        self.envelopes = [replace(member_problem(problem, m), area=problem.area).envelope
                          for m in members]
        self.vehicles = [DoubleIntegratorVehicle(np.asarray(m.start, float), self.Ts, 0.0,
                                                 None) for m in members]
        self.states = [v.state4() for v in self.vehicles]
        self.coverage_grid = FleetCoverage(problem, [m.radius for m in members])
        for i, x in enumerate(self.states):
            self.coverage_grid.add(i, x[:2])
        self.coverage = self.coverage_grid.covered_mass
        self.distance = [0.0] * self.n
        self.sep = Separation(per_vehicle=[math.inf] * self.n)
        self._measure_flown(self.states, None)
        self.steps_done = 0
        self.finished = False
        self.pilots: list[DirectPilot] = []
        self.resolvers: list[DirectPilot] = []

    @property
    def grid(self) -> CoverageGrid:
        """The fleet's coverage grid (for a log sink)."""
        return self.coverage_grid.grid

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

    def _make_pilots(self) -> None:
        if self.pilots:
            return
        for i, planner in enumerate(self.fleet.planners):
            name = self.names[i]

            def emit(t: float, level: str, message: str, _name: str = name) -> None:
                self.emit(t, level, f"{_name}: {message}")

            self.pilots.append(DirectPilot(planner, self.envelopes[i], self.counts[i], emit))
            self.resolvers.append(DirectPilot(_Resolver(planner), self.envelopes[i],
                                              self.counts[i], emit))

    def run(self) -> LoopOutcome:
        """Run the K samples (or until a stop or a failure), then the closing rows.

        Returns
        -------
        LoopOutcome
        """
        reason, failure, stopped = "completed", None, None
        try:
            self._make_pilots()
            for k in range(self.K):
                self._step(k)
        except (KeyboardInterrupt, Terminated) as exc:
            reason, stopped = stop_reason(exc), exc
            req = self.stop if self.stop is not None else active_request()
            if req is not None:
                req.clear()
        except Exception as exc:  # a planner or solver failure: close the run, then report
            reason, failure = stop_reason(exc), exc
        self.finish()
        return LoopOutcome(self.steps_done, reason, failure, stopped)

    def finish(self) -> None:
        """Hand every vehicle's records the closing row (once)."""
        if self.finished:
            return
        with shield():
            t = self.steps_done * self.Ts
            for i, x in enumerate(self.states):
                self.records[i].step(StepRecord(self.steps_done, t, x, np.zeros(2),
                                                self.coverage, final=True))
            self._log(t, self.states, [None] * self.n, final=True)
            self.finished = True

    # ------------------------------------------------------------------ one sample
    def _decide(self, k: int) -> list[Decision]:
        fleet, t = self.fleet, k * self.Ts
        out: list[Decision | None] = [None] * self.n
        if fleet.coordination == "jacobi":
            for i in range(self.n):
                fleet.prepare(k, i)
            for i in range(self.n):
                x = self.states[i]
                out[i] = self.pilots[i].decide(k, t, x, x, None)
            done: list[Decision] = [d for d in out if d is not None]
            for j in range(1, self.n):
                if any(self._conflict(done[i], done[j]) for i in range(j)):
                    fleet.conflict_resolves += 1
                    fleet.prepare(k, j, fresh={i: done[i].predicted for i in range(j)
                                               if done[i].predicted is not None})
                    x = self.states[j]
                    done[j] = self.resolvers[j].decide(k, t, x, x, None)
            for i, d in enumerate(done):
                fleet.publish(k, i, d.predicted)
            return done
        for i in range(self.n):
            fleet.prepare(k, i)
            x = self.states[i]
            d = self.pilots[i].decide(k, t, x, x, None)
            fleet.publish(k, i, d.predicted)
            out[i] = d
        return [d for d in out if d is not None]

    def _conflict(self, a: Decision, b: Decision) -> bool:
        if a.predicted is None or b.predicted is None or self.separation <= 0.0:
            return False
        return min_pair_distance(a.predicted[1:], b.predicted[1:]) < self.separation

    def _step(self, k: int) -> None:
        t = k * self.Ts
        decisions = self._decide(k)
        req = self.stop if self.stop is not None else active_request()
        if req is not None:
            req.check()
        new = []
        for i, d in enumerate(decisions):
            self.vehicles[i].advance(t, None, d.control)
            new.append(self.vehicles[i].state4())
        with shield():
            for i, d in enumerate(decisions):
                x = self.states[i]
                self.records[i].step(StepRecord(k, t, x, d.control, self.coverage, d.solve,
                                                d.predicted, d.fallback))
            self._measure_predicted(decisions)
            self._log(t, self.states, [d.predicted for d in decisions])
            self._measure_flown(new, self.states)
            for i, x in enumerate(new):
                self.coverage_grid.add(i, x[:2])
                self.distance[i] += float(np.hypot(*(x[:2] - self.states[i][:2])))
                self.fleet.share(k, i, x)
            self.states = new
            self.coverage = self.coverage_grid.covered_mass
            self.steps_done = k + 1
        if self.progress is not None:
            self.progress(k + 1, self.K)

    def _log(self, t: float, states: list[np.ndarray], predicted: list[Any],
             final: bool = False) -> None:
        for sink in self.sinks:
            if isinstance(sink, FleetMcapSink):
                sink.fleet_step(t, states, predicted, self.coverage, final)

    def _measure_flown(self, new: list[np.ndarray], old: list[np.ndarray] | None) -> None:
        s, sep = self.sep, self.separation
        for j in range(self.n):
            for i in range(j):
                d = float(np.hypot(*(new[i][:2] - new[j][:2])))
                s.flown = min(s.flown, d)
                s.per_vehicle[i] = min(s.per_vehicle[i], d)
                s.per_vehicle[j] = min(s.per_vehicle[j], d)
                if d < sep * (1.0 - 1e-9):
                    s.violations += 1
                if old is not None:
                    s.segments = min(s.segments, segment_distance(old[i], new[i], old[j],
                                                                  new[j]))

    def _measure_predicted(self, decisions: list[Decision]) -> None:
        s, sep = self.sep, self.separation
        for j in range(self.n):
            for i in range(j):
                a, b = decisions[i].predicted, decisions[j].predicted
                if a is None or b is None:
                    continue
                d = min_pair_distance(a[1:], b[1:])
                s.predicted = min(s.predicted, d)
                if d < sep * (1.0 - 1e-6):
                    s.predicted_violations += 1


__all__ = ["FleetCoverage", "FleetLoop", "FleetMcapSink", "Separation", "segment_distance"]
