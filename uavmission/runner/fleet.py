"""The fleet's closed loop: one step per vehicle per sample.

Around the single-vehicle parts — for ``plan`` a :class:`~uavmission.runner.pilots.
DirectPilot` and the nominal :class:`~uavmission.vehicles.DoubleIntegratorVehicle` per
vehicle; for ``simulate`` the parts :class:`~uavmission.runner.loop.ClosedLoop` flies
(:class:`FlownVehicle`: a vehicle of :data:`uavmission.vehicles.VEHICLES`, its own
navigation error and wind, the command mode's pilot) — per sample k:

0. (flown) every vehicle's estimate is its true state plus its own navigation error;
1. the vehicles plan from their estimates — one after another in priority order
   (Gauss–Seidel), each with the plans its inbox holds (those made just before it at
   this sample when the comms delivered them), or all from the previous sample's plans
   (Jacobi), then a vehicle whose new plan comes closer than the separation to an
   earlier vehicle's new plan plans again with it; every control is checked against the
   vehicle's envelope by its pilot;
2. every vehicle flies the sample;
3. the step is committed inside the stop mechanism's shield: one
   :class:`~uavmission.runner.record.StepRecord` per vehicle (its ``coverage`` is the
   fleet's H_k), the fleet's coverage advanced with every new *true* position, the true
   positions (and altitudes) checked against the mission's shapes, the separation
   between every pair of vehicles measured on the true positions, flown and predicted
   (a flown pair closer than the separation is logged as a warning, first per pair).

A closing row per vehicle ends every run, as in :class:`~uavmission.runner.loop.ClosedLoop`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.core.envelope import FlightEnvelope
from uavmission.planners.base import CoverageProblem, StepResult
from uavmission.planners.fleet import FleetPlanner, member_problem, min_pair_distance
from uavmission.runner.loop import LoopOutcome, Navigation, Progress, Sink, Stop, check_truth
from uavmission.runner.pilots import Decision, DirectPilot, LoopCounts, Pilot
from uavmission.runner.record import StepRecord
from uavmission.runner.sinks import IgnoringSink, RecordList, log_flight, step_metrics
from uavmission.util.signals import Terminated, active_request, shield, stop_reason
from uavmission.vehicles import DoubleIntegratorVehicle
from uavmission.vehicles.base import Disturbance, Vehicle

Emit = Callable[[float, str, str], None]
# make_pilot(planner, envelope, counts, emit) -> the vehicle's pilot
PilotFactory = Callable[[Any, FlightEnvelope, LoopCounts, Emit], Pilot]


@dataclass
class FlownVehicle:
    """The parts one vehicle of a flown fleet (``simulate``) is made of.

    Parameters
    ----------
    vehicle : Vehicle
        What is flown (from :data:`uavmission.vehicles.VEHICLES`), at its start.
    navigation : Navigation
        Its own navigation error (its estimate = truth + error).
    wind : Disturbance or None
        The wind it flies in (logged with its rows).
    truth : FlightEnvelope
        The mission's own shapes and this vehicle's altitude band: its true path is
        judged against them.
    make_pilot : callable
        ``make_pilot(planner, envelope, counts, emit)``: the command mode's pilot
        (:data:`uavmission.runner.pilots.COMMANDS`) for the vehicle's planner.
    """

    vehicle: Vehicle
    navigation: Navigation
    wind: Disturbance | None
    truth: FlightEnvelope
    make_pilot: PilotFactory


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
    first_violation_s : float or None
        When the first flown sample closer than the separation was (s).
    """

    flown: float = math.inf
    segments: float = math.inf
    predicted: float = math.inf
    violations: int = 0
    predicted_violations: int = 0
    per_vehicle: list[float] = field(default_factory=list)
    first_violation_s: float | None = None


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
    """run.mcap of a fleet: per sample, every vehicle's frame ``world -> <name>`` on
    ``/tf``, ``/uav/<name>/pose`` and ``/plan/<name>/horizon`` (its footprint and
    predicted horizon) and ``/uav/<name>/metrics`` (its solve, speed, acceleration; flown:
    true, estimated and commanded altitude, estimated position); a flown vehicle's
    ``/uav/<name>/estimate`` (the pose it believes), ``/uav/<name>/attitude``,
    ``/uav/<name>/reference``, ``/uav/<name>/motors`` and ``/uav/<name>/wind``; the
    fleet's ``/fleet/metrics`` (coverage, least distance between true positions) and the
    remaining map at its period.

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
    timing : bool
        Log wall-clock solve times (False: null, for byte-identical reruns).
    """

    def __init__(self, recorder: Any, grid: CoverageGrid, names: list[str],
                 radii: list[float], altitudes: list[float], timing: bool = True) -> None:
        self.rec, self.grid = recorder, grid
        self.names, self.radii, self.altitudes = names, radii, altitudes
        self.timing = timing

    def fleet_step(self, records: list[StepRecord], coverage: float,
                   final: bool = False) -> None:
        """Log one sample of every vehicle.

        Parameters
        ----------
        records : list of StepRecord
            Every vehicle's record of the sample, in priority order.
        coverage : float
            The fleet's H at the sample.
        final : bool
            The closing row.
        """
        from uavmission.recording import messages as msg

        t = records[0].t
        for name, r, rad, alt in zip(self.names, records, self.radii, self.altitudes,
                                     strict=True):
            x = r.state
            if r.vehicle is not None:
                z, rot = float(r.vehicle.z), msg.quat(*r.vehicle.q)
            else:
                yaw = math.atan2(x[3], x[2]) if math.hypot(x[2], x[3]) > 1e-6 else 0.0
                z, rot = alt, msg.yaw_quat(yaw)
            self.rec.log_message("/tf", t, "foxglove.FrameTransform", msg.frame_transform(
                t, msg.WORLD_FRAME, name, msg.vec3(float(x[0]), float(x[1]), z), rot))
            pose = msg.pose(float(x[0]), float(x[1]), z, rot)
            self.rec.log_message(f"/uav/{name}/pose", t, "foxglove.PoseInFrame",
                                 msg.pose_in_frame(t, msg.WORLD_FRAME, pose))
            ents = [msg.scene_entity(t, "footprint", cylinders=[
                msg.disc(float(x[0]), float(x[1]), 0.0, rad, msg.color(0.2, 0.6, 1.0, 0.4))])]
            if r.predicted is not None:
                ents.append(msg.scene_entity(t, "horizon", lines=[
                    msg.line_strip(np.asarray(r.predicted)[:, :2], z,
                                   msg.color(1.0, 0.5, 0.0, 1.0))]))
            self.rec.log_message(f"/plan/{name}/horizon", t, "foxglove.SceneUpdate",
                                 msg.scene_update(ents))
            row = {"timestamp": msg.stamp(t), "t": float(t), "x": float(x[0]),
                   "y": float(x[1]), "vx": float(x[2]), "vy": float(x[3]),
                   "ax": float(r.accel[0]), "ay": float(r.accel[1]),
                   **step_metrics(r, self.timing)}
            if r.flown:
                e = r.estimate
                row.update({"est_x": float(e[0]), "est_y": float(e[1]),
                            "est_vx": float(e[2]), "est_vy": float(e[3]),
                            "navigation_error_m": float(np.hypot(*(e[:2] - x[:2])))})
                est_z = float(row.get("est_z", z))
                self.rec.log_message(f"/uav/{name}/estimate", t, "foxglove.PoseInFrame",
                                     msg.pose_in_frame(t, msg.WORLD_FRAME, msg.pose(
                                         float(e[0]), float(e[1]), est_z, rot)))
                if r.vehicle is not None and r.reference is not None and r.wind is not None:
                    log_flight(self.rec, r, f"/uav/{name}", f"/uav/{name}/wind")
            self.rec.log_message(f"/uav/{name}/metrics", t, "uavmission.VehicleMetrics", row)
        gaps = [float(np.hypot(*(a.state[:2] - b.state[:2]))) for j, a in enumerate(records)
                for b in records[:j]]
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
        The fleet's separation (m): the true positions are judged against it (the plans
        against the planners' own, ``fleet.separation``).
    sinks : list of Sink
        Fleet-wide outputs (log events; records are kept per vehicle).
    progress : callable, optional
        ``progress(done, total)``.
    flown : list of FlownVehicle, optional
        One per vehicle, in the fleet's order: the fleet is flown (``simulate``); without
        them every vehicle is the nominal double integrator flown by a
        :class:`~uavmission.runner.pilots.DirectPilot` (``plan``).
    """

    def __init__(self, fleet: FleetPlanner, problem: CoverageProblem, *, separation: float,
                 sinks: list[Sink] | None = None, progress: Progress | None = None,
                 flown: list[FlownVehicle] | None = None) -> None:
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
        if flown is not None and len(flown) != self.n:
            raise ValueError(f"{len(flown)} flown vehicles for a fleet of {self.n}")
        self.flown = flown
        if flown is None:
            self.vehicles: list[Any] = [
                DoubleIntegratorVehicle(np.asarray(m.start, float), self.Ts, 0.0, None)
                for m in members]
        else:
            self.vehicles = [f.vehicle for f in flown]
        self.states = [v.state4() for v in self.vehicles]
        self.coverage_grid = FleetCoverage(problem, [m.radius for m in members])
        for i, x in enumerate(self.states):
            self.coverage_grid.add(i, x[:2])
        self.coverage = self.coverage_grid.covered_mass
        self.distance = [0.0] * self.n
        self.sep = Separation(per_vehicle=[math.inf] * self.n)
        self._below: set[tuple[int, int]] = set()  # pairs already logged below separation
        self._measure_flown(self.states, None, 0.0)
        self.steps_done = 0
        self.finished = False
        self.pilots: list[Any] = []
        self.resolvers: list[Any] = []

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

    def make_pilots(self) -> list[Any]:
        """Every vehicle's pilot, made once its planner exists (after the fleet's reset).

        Returns
        -------
        list of Pilot
        """
        if self.pilots:
            return self.pilots
        for i, planner in enumerate(self.fleet.planners):
            name = self.names[i]

            def emit(t: float, level: str, message: str, _name: str = name) -> None:
                self.emit(t, level, f"{_name}: {message}")

            env, counts = self.envelopes[i], self.counts[i]
            if self.flown is None:
                self.pilots.append(DirectPilot(planner, env, counts, emit))
                self.resolvers.append(DirectPilot(_Resolver(planner), env, counts, emit))
            else:
                make = self.flown[i].make_pilot
                pilot = make(planner, env, counts, emit)
                resolver = make(_Resolver(planner), env, counts, emit)
                # the re-plan of a conflict round steers the same reference
                resolver.reference = pilot.reference
                self.pilots.append(pilot)
                self.resolvers.append(resolver)
        return self.pilots

    def run(self) -> LoopOutcome:
        """Run the K samples (or until a stop or a failure), then the closing rows.

        Returns
        -------
        LoopOutcome
        """
        reason, failure, stopped = "completed", None, None
        try:
            self.make_pilots()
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
            closing = [self._closing_row(i, t) for i in range(self.n)]
            for i, r in enumerate(closing):
                self.records[i].step(r)
            self._log(closing, final=True)
            self.finished = True

    def _closing_row(self, i: int, t: float) -> StepRecord:
        x = self.states[i]
        if self.flown is None:
            return StepRecord(self.steps_done, t, x, np.zeros(2), self.coverage, final=True)
        f = self.flown[i]
        ref = self.pilots[i].reference if self.pilots else None
        snap = f.vehicle.snapshot()
        # stopped before the pilots were made (during setup): the reference is the start
        held = ((float(x[0]), float(x[1]), float(snap.z)), (0.0, 0.0, 0.0))
        return StepRecord(
            self.steps_done, t, x, np.zeros(2), self.coverage,
            estimate=f.navigation.estimate(t, x),
            reference=ref.at(t)[:2] if ref is not None else held,
            estimate_z=float(snap.z + f.navigation.error.at(t)[2]), vehicle=snap,
            wind=f.wind.at(t) if f.wind else None, final=True)

    # ------------------------------------------------------------------ one sample
    def _decide(self, k: int, estimates: list[np.ndarray]) -> list[Decision]:
        fleet, t = self.fleet, k * self.Ts
        out: list[Decision | None] = [None] * self.n
        if fleet.coordination == "jacobi":
            for i in range(self.n):
                fleet.prepare(k, i)
            for i in range(self.n):
                out[i] = self.pilots[i].decide(k, t, self.states[i], estimates[i], None)
            done: list[Decision] = [d for d in out if d is not None]
            for j in range(1, self.n):
                if any(self._conflict(done[i], done[j]) for i in range(j)):
                    fleet.conflict_resolves += 1
                    fleet.prepare(k, j, fresh={i: done[i].predicted for i in range(j)
                                               if done[i].predicted is not None})
                    done[j] = self.resolvers[j].decide(k, t, self.states[j], estimates[j],
                                                       None)
            for i, d in enumerate(done):
                fleet.publish(k, i, d.predicted)
            return done
        for i in range(self.n):
            fleet.prepare(k, i)
            d = self.pilots[i].decide(k, t, self.states[i], estimates[i], None)
            fleet.publish(k, i, d.predicted)
            out[i] = d
        return [d for d in out if d is not None]

    def _conflict(self, a: Decision, b: Decision) -> bool:
        # plans are compared with the separation the planners keep (flown: widened by
        # the keep-in margins), the true positions with the mission's
        sep = self.fleet.separation
        if a.predicted is None or b.predicted is None or sep <= 0.0:
            return False
        return min_pair_distance(a.predicted[1:], b.predicted[1:]) < sep

    def _step(self, k: int) -> None:
        t = k * self.Ts
        flown = self.flown
        estimates = (list(self.states) if flown is None else
                     [f.navigation.sample(t, x) for f, x in zip(flown, self.states,
                                                                 strict=True)])
        decisions = self._decide(k, estimates)
        req = self.stop if self.stop is not None else active_request()
        if req is not None:
            req.check()
        snaps, new = [], []
        for i, d in enumerate(decisions):
            v = self.vehicles[i]
            snaps.append(v.snapshot() if flown is not None else None)
            v.advance(t, self.pilots[i].reference, d.control)
            new.append(v.state4())
        t1 = t + self.Ts
        with shield():
            records = []
            for i, d in enumerate(decisions):
                x = self.states[i]
                if flown is None:
                    records.append(StepRecord(k, t, x, d.control, self.coverage, d.solve,
                                              d.predicted, d.fallback))
                    continue
                f = flown[i]
                check_truth(f.truth, self.counts[i], t1, new[i], f.vehicle.snapshot().z,
                            self._vehicle_emit(i))
                ref = self.pilots[i].reference
                records.append(StepRecord(
                    k, t, x, (new[i][2:] - x[2:]) / self.Ts, self.coverage, d.solve,
                    d.predicted, d.fallback, estimate=estimates[i],
                    reference=ref.at(t)[:2] if ref is not None else None,
                    estimate_z=float(snaps[i].z + f.navigation.error.at(t)[2]),
                    vehicle=snaps[i], wind=f.wind.at(t) if f.wind else None))
            for i, r in enumerate(records):
                self.records[i].step(r)
            self._measure_predicted(decisions)
            self._log(records)
            self._measure_flown(new, self.states, t1)
            for i, x in enumerate(new):
                self.coverage_grid.add(i, x[:2])
                self.distance[i] += float(np.hypot(*(x[:2] - self.states[i][:2])))
                # the others learn where the vehicle believes it is
                self.fleet.share(k, i, x if flown is None
                                 else flown[i].navigation.estimate(t1, x))
            self.states = new
            self.coverage = self.coverage_grid.covered_mass
            self.steps_done = k + 1
        if self.progress is not None:
            self.progress(k + 1, self.K)

    def _vehicle_emit(self, i: int) -> Emit:
        name = self.names[i]
        return lambda t, level, message: self.emit(t, level, f"{name}: {message}")

    def _log(self, records: list[StepRecord], final: bool = False) -> None:
        for sink in self.sinks:
            if isinstance(sink, FleetMcapSink):
                sink.fleet_step(records, self.coverage, final)

    def _measure_flown(self, new: list[np.ndarray], old: list[np.ndarray] | None,
                       t: float) -> None:
        s, sep = self.sep, self.separation
        for j in range(self.n):
            for i in range(j):
                d = float(np.hypot(*(new[i][:2] - new[j][:2])))
                s.flown = min(s.flown, d)
                s.per_vehicle[i] = min(s.per_vehicle[i], d)
                s.per_vehicle[j] = min(s.per_vehicle[j], d)
                if d < sep * (1.0 - 1e-9):
                    s.violations += 1
                    if s.first_violation_s is None:
                        s.first_violation_s = t
                    if (i, j) not in self._below:
                        self._below.add((i, j))
                        self.emit(t, "warning", f"t={t:.2f} s: {self.names[i]} and "
                                  f"{self.names[j]} are {d:.2f} m apart, closer than the "
                                  f"separation {sep:g} m (first such sample of the pair; "
                                  "see fleet.separation_violations in the summary)")
                if old is not None:
                    s.segments = min(s.segments, segment_distance(old[i], new[i], old[j],
                                                                  new[j]))

    def _measure_predicted(self, decisions: list[Decision]) -> None:
        s, sep = self.sep, self.fleet.separation
        for j in range(self.n):
            for i in range(j):
                a, b = decisions[i].predicted, decisions[j].predicted
                if a is None or b is None:
                    continue
                d = min_pair_distance(a[1:], b[1:])
                s.predicted = min(s.predicted, d)
                if d < sep * (1.0 - 1e-6):
                    s.predicted_violations += 1


__all__ = ["FleetCoverage", "FleetLoop", "FleetMcapSink", "FlownVehicle", "Separation",
           "segment_distance"]
