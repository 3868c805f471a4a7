"""Outputs of the closed loop: the trajectory table, the MCAP log and the record list.

Each sink consumes the same :class:`~uavmission.runner.record.StepRecord` stream, so a
run's trajectory.csv, its ``/metrics`` messages and its summary always count the same
rows: K committed steps plus the closing row.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.stats import chi2

from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture
from uavmission.core.trajectory import Trajectory
from uavmission.plants.quadrotor import quat_to_euler, tilt_angle
from uavmission.runner.record import StepRecord

BASE_COLUMNS = ("t", "x", "y", "vx", "vy", "ax", "ay", "coverage")
FLOWN_COLUMNS = ("est_x", "est_y", "est_vx", "est_vy", "ref_x", "ref_y", "ref_vx", "ref_vy",
                 "z", "est_z", "ref_z", "roll_deg", "pitch_deg", "yaw_deg", "tilt_deg")
TARGET_COLUMNS = ("target_x", "target_y", "target_vx", "target_vy", "detected", "distance",
                  "components", "in_region")

TRUTH = "/target/truth"
MEASUREMENT = "/target/measurement"
BELIEF = "/target/belief"
COMPONENTS = "/target/components"


def csv_columns(*, flown: bool, n_motors: int = 0, target: bool = False) -> list[str]:
    """The trajectory table's header for the parts a run has.

    Parameters
    ----------
    flown : bool
        A flown run (estimate, reference, attitude, wind columns).
    n_motors : int
        Rotors of the vehicle (one command column each).
    target : bool
        A search-and-track run (target columns).

    Returns
    -------
    list of str
    """
    cols = list(BASE_COLUMNS)
    if flown:
        cols += [*FLOWN_COLUMNS, *[f"motor_{i}_cmd" for i in range(n_motors)],
                 "wind_x", "wind_y", "wind_z"]
    if target:
        cols += TARGET_COLUMNS
    return cols


def distance(record: StepRecord) -> float:
    """Horizontal distance from the UAV to the true target.

    Parameters
    ----------
    record : StepRecord
        A record with a target part.

    Returns
    -------
    float
    """
    return float(np.hypot(*(record.state[:2] - record.target.truth[:2])))


def _euler_deg(q: tuple) -> np.ndarray:
    return np.degrees(quat_to_euler(np.array(q)))


class IgnoringSink:
    """A sink that takes what it is handed and keeps nothing; the others override what
    they keep."""

    def step(self, record: StepRecord) -> None:
        """Take one record (nothing is kept).

        Parameters
        ----------
        record : StepRecord
        """

    def event(self, t: float, level: str, message: str) -> None:
        """Take one event (nothing is kept).

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            Level.
        message : str
            Text.
        """


class RecordList(IgnoringSink):
    """Keeps every record, for the summary's figures and the returned trajectory."""

    def __init__(self) -> None:
        self.records: list[StepRecord] = []

    def step(self, record: StepRecord) -> None:
        """Keep ``record``.

        Parameters
        ----------
        record : StepRecord
        """
        self.records.append(record)

    def trajectory(self) -> Trajectory:
        """The rows as a :class:`Trajectory` (the closing row has zero control).

        Returns
        -------
        Trajectory
        """
        recs = self.records
        return Trajectory(np.array([r.t for r in recs]), np.array([r.state for r in recs]),
                          np.array([r.accel for r in recs]),
                          np.array([r.coverage for r in recs]))


class EventList(IgnoringSink):
    """Keeps the log events (an offline plan replays them into its log)."""

    def __init__(self) -> None:
        self.events: list[tuple[float, str, str]] = []

    def event(self, t: float, level: str, message: str) -> None:
        """Keep one event.

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            Level.
        message : str
            Text.
        """
        self.events.append((t, level, message))


class CsvSink(IgnoringSink):
    """trajectory.csv: one row per record, floats at repr precision.

    Parameters
    ----------
    columns : list of str
        From :func:`csv_columns`.
    """

    def __init__(self, columns: list[str]) -> None:
        self.columns = columns
        self.flown = "est_x" in columns
        self.target = "target_x" in columns
        self.lines = [",".join(columns)]

    def step(self, r: StepRecord) -> None:
        """Add the row of ``r``.

        Parameters
        ----------
        r : StepRecord
        """
        vals: list[Any] = [r.t, *r.state, *r.accel, r.coverage]
        if self.flown:
            (px, py, pz), (vx, vy, _) = r.reference
            snap = r.vehicle
            tilt = math.degrees(float(tilt_angle(np.array(snap.q))))
            est_z = snap.z if r.estimate_z is None else r.estimate_z
            vals += [*r.estimate, px, py, vx, vy, snap.z, est_z, pz, *_euler_deg(snap.q), tilt,
                     *snap.commands, *r.wind]
        if self.target:
            tg = r.target
            vals += [*tg.truth, float(tg.detected), distance(r),
                     float(tg.belief.n_components), float(tg.in_region)]
        self.lines.append(",".join(repr(float(v)) for v in vals))

    def text(self) -> str:
        """The whole table.

        Returns
        -------
        str
        """
        return "\n".join(self.lines) + "\n"


def _stamp(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def belief_grid(belief: GaussianMixture, extra_points: np.ndarray, cells: int = 64
                ) -> tuple[np.ndarray, tuple[float, float], float]:
    """Position density on a square-celled grid over the belief's 99 % rectangle.

    Parameters
    ----------
    belief : GaussianMixture
        Belief over [x, y, vx, vy].
    extra_points : numpy.ndarray
        (n, 2) points the grid must also cover (UAV, target).
    cells : int
        Cells along the longer side.

    Returns
    -------
    tuple
        density (ny, nx), origin (x, y), cell size (m).
    """
    pos = belief.marginal([0, 1])
    k = math.sqrt(float(chi2.ppf(0.99, df=2)))
    half = k * np.sqrt(np.diagonal(pos.covs, axis1=1, axis2=2))
    lo = np.minimum(np.min(pos.means - half, axis=0), np.min(extra_points, axis=0)) - 1.0
    hi = np.maximum(np.max(pos.means + half, axis=0), np.max(extra_points, axis=0)) + 1.0
    cell = float(np.max(hi - lo)) / cells
    nx = int(np.ceil((hi[0] - lo[0]) / cell))
    ny = int(np.ceil((hi[1] - lo[1]) / cell))
    gx = lo[0] + (np.arange(nx) + 0.5) * cell
    gy = lo[1] + (np.arange(ny) + 0.5) * cell
    X, Y = np.meshgrid(gx, gy)  # row j = y
    return pos.pdf(np.stack([X, Y], -1)), (float(lo[0]), float(lo[1])), cell


def step_metrics(r: StepRecord, timing: bool) -> dict[str, Any]:
    """The ``/metrics`` fields of ``r`` beyond the state and control: the solve, the
    coverage, speed and acceleration, and on a flown row the true, estimated and commanded
    altitude.

    Parameters
    ----------
    r : StepRecord
        The record.
    timing : bool
        Log the wall-clock solve time (False: null, for byte-identical reruns).

    Returns
    -------
    dict
    """
    s = r.solve
    solve_ms = None
    if s is not None and timing and math.isfinite(float(s.solve_time_s)):
        solve_ms = 1000.0 * float(s.solve_time_s)
    status = "final" if r.final else ("observe" if s is None else str(s.status))
    m: dict[str, Any] = {
        "solve_time_ms": solve_ms,
        "status": status,
        "success": True if s is None else bool(s.success),
        "iterations": 0 if s is None else int(s.iterations),
        "objective": None if s is None else float(s.objective),
        "coverage": float(r.coverage),
        "speed": float(np.hypot(r.state[2], r.state[3])),
        "accel": float(np.hypot(r.accel[0], r.accel[1])),
        "fallback": bool(r.fallback),
    }
    if r.flown and r.vehicle is not None and r.reference is not None:
        # true, estimated and commanded altitude (the report's altitude figure)
        m.update({"z": float(r.vehicle.z),
                  "est_z": float(r.vehicle.z if r.estimate_z is None else r.estimate_z),
                  "ref_z": float(r.reference[0][2])})
    if r.target is not None:
        tg = r.target
        m.update({
            "filter_time_ms": tg.filter_ms if (timing and math.isfinite(tg.filter_ms))
            else None,
            "components": tg.belief.n_components, "detected": tg.detected,
            "distance_m": distance(r), "truth_in_region": tg.in_region})
    return m


def log_flight(rec: Any, r: StepRecord, uav: str = "/uav", wind: str = "/wind") -> None:
    """Log a flown row's attitude, reference, motors and wind.

    Parameters
    ----------
    rec : RunRecorder
        The open log.
    r : StepRecord
        A flown record.
    uav : str
        Topic prefix of the vehicle (``/uav``; a fleet's ``/uav/<name>``).
    wind : str
        The wind's topic.
    """
    t, snap = r.t, r.vehicle
    q, eul = snap.q, _euler_deg(snap.q)
    (px, py, pz), (vx, vy, _) = r.reference
    ts = _stamp(t)
    rec.log_message(f"{uav}/attitude", t, "uavmission.Attitude", {
        "timestamp": ts, "q": list(q), "roll_deg": float(eul[0]),
        "pitch_deg": float(eul[1]), "yaw_deg": float(eul[2]),
        "tilt_deg": math.degrees(float(tilt_angle(np.array(q))))})
    rec.log_message(f"{uav}/reference", t, "uavmission.Reference", {
        "timestamp": ts, "x": px, "y": py, "z": pz, "vx": vx, "vy": vy,
        "error_m": math.dist((r.state[0], r.state[1]), (px, py))})
    rec.log_message(f"{uav}/motors", t, "uavmission.Motors", {
        "timestamp": ts, "commands": [float(c) for c in snap.commands],
        "speeds": [float(c) for c in snap.speeds], "saturated": bool(snap.saturated)})
    w = r.wind
    rec.log_message(wind, t, "uavmission.Wind", {"timestamp": ts, "x": w[0], "y": w[1],
                                                 "z": w[2]})


class McapSink:
    """run.mcap: the pose, horizon and metrics of every record, the remaining map at its
    period, the flown vehicle's attitude, reference, motors and wind, and the target's
    truth, measurements and belief snapshots.

    Parameters
    ----------
    recorder : RunRecorder
        The open log.
    grid : CoverageGrid
        The metric's grid (for the remaining-map snapshots).
    timing : bool
        Log wall-clock solve times (False: null, for byte-identical reruns).
    belief_period : float
        Simulation time between belief snapshots (s).
    """

    def __init__(self, recorder: Any, grid: CoverageGrid, *, timing: bool = True,
                 belief_period: float = 0.5) -> None:
        self.rec = recorder
        self.grid = grid
        self.timing = timing
        self.belief_period = float(belief_period)
        self._last_remaining: float | None = None
        self._last_belief = -math.inf
        self._seen = False
        self.last_t = 0.0
        self.last_coverage = 0.0

    def metrics(self, r: StepRecord) -> dict[str, Any]:
        """The ``/metrics`` fields of ``r`` beyond the state and control.

        Parameters
        ----------
        r : StepRecord

        Returns
        -------
        dict
        """
        return step_metrics(r, self.timing)

    def step(self, r: StepRecord) -> None:
        """Log ``r``.

        Parameters
        ----------
        r : StepRecord
        """
        rec, t = self.rec, r.t
        if r.target is not None:
            self._log_target(r)
        orientation = altitude = None
        if r.vehicle is not None:
            orientation = tuple(r.vehicle.q)
            altitude = r.vehicle.z if r.vehicle.commands else None
        rec.log_step(t, r.state, r.accel, r.predicted, self.metrics(r),
                     orientation=orientation, altitude=altitude)
        if r.flown:
            self._log_flight(r)
        if r.final:
            rec.log_event(t, "info", f"coverage H(T) = {r.coverage:.4f}")
            rec.log_remaining(t, self.grid.remaining(), force=True)
        elif self._last_remaining is None or t - self._last_remaining >= (
                rec.remaining_period - 1e-9):
            # computing a snapshot costs: at most one per recorder period
            rec.log_remaining(t, self.grid.remaining())
            self._last_remaining = t
        self.last_t, self.last_coverage = t, r.coverage

    def event(self, t: float, level: str, message: str) -> None:
        """Log one ``/log`` entry.

        Parameters
        ----------
        t : float
            Time (s).
        level : str
            Level.
        message : str
            Text.
        """
        self.rec.log_event(t, level, message)

    def _log_flight(self, r: StepRecord) -> None:
        log_flight(self.rec, r)

    def _log_target(self, r: StepRecord) -> None:
        from uavmission.recording import messages as msg

        rec, t, tg = self.rec, r.t, r.target
        tr = tg.truth
        rec.log_message(TRUTH, t, "uavmission.TargetTruth", {
            "timestamp": msg.stamp(t), "x": float(tr[0]), "y": float(tr[1]),
            "vx": float(tr[2]), "vy": float(tr[3])})
        if tg.measurement is not None:
            rec.log_message(MEASUREMENT, t, "uavmission.TargetMeasurement", {
                "timestamp": msg.stamp(t), "x": float(tg.measurement[0]),
                "y": float(tg.measurement[1])})
        snapshot = (t - self._last_belief >= self.belief_period - 1e-9
                    or (tg.detected and not self._seen) or r.final)
        self._seen = self._seen or tg.detected
        if not snapshot:
            return
        self._last_belief = t
        b = tg.belief
        dens, origin, cell = belief_grid(b, np.stack([r.state[:2], tr[:2]]))
        rec.log_grid(BELIEF, t, {"density": dens}, origin, cell,
                     extra={"components": b.n_components})
        order = np.argsort(-b.weights)[:30]
        lines = [msg.line_strip(msg.covariance_ellipse(b.means[i, :2], b.covs[i, :2, :2]),
                                0.0, msg.color(1.0, 0.2, 0.8, float(min(1.0, 0.3 + b.weights[i]))),
                                thickness=0.04, loop=True) for i in order]
        rec.log_message(COMPONENTS, t, "foxglove.SceneUpdate",
                        msg.scene_update([msg.scene_entity(t, "belief", lines=lines)]))
