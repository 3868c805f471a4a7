"""The ``plan`` use case: run a coverage planner in closed loop and write a run folder.

Closed loop on the nominal model (the thesis' simulations, 2.5): for k = 0 .. K−1,
K = T / Ts, the planner returns u_k from x_k and the state advances by the ZOH double
integrator x_{k+1} = A x_k + B u_k (2.29).  Before a control is applied it is checked —
finite, ‖u_k‖ ≤ a_max, ‖v_{k+1}‖ ≤ v_max, the next position inside the area and outside
every no-fly zone; a control that fails is replaced by braking within a_max, counted
(``limit_fallbacks``) and logged, so no violation reaches the output.  The metric H_k
(2.20) is kept incrementally on the mission's grid.

``mode="offline"`` then optimises the whole mission as one trajectory warm-started from
the receding-horizon result and keeps the better of the two.

Outputs (all written atomically): OUTDIR/trajectory.csv, OUTDIR/summary.json,
OUTDIR/mission.yaml (the mission file byte for byte) and OUTDIR/run.mcap (the recorder).
Ctrl-C and SIGTERM stop the loop cleanly: what was planned so far is written, the
summary says ``interrupted: true`` and the log is closed with the reason.  An exception
inside a planner is handled the same way and then raised as ``RunError``.
"""

from __future__ import annotations

import contextlib
import json
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.mission import MISSION_COPY_NAME, copy_mission
from uavmission.api.problem import check_overrides, coverage_problem
from uavmission.api.versions import package_versions
from uavmission.config.loader import LoadedMission
from uavmission.config.planner import PlannerSettings
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import (
    convex_halfplanes,
    is_convex,
    points_in_circle,
    points_in_polygon,
)
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.planners import PLANNER_KINDS, make_planner
from uavmission.planners._tracking import braking_control
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.util.atomic import atomic_write_text

try:  # the recorder is optional at import time (a run without it just has no run.mcap)
    from uavmission.recording import RunRecorder, Terminated, stop_reason
except ImportError:  # pragma: no cover - only while the recorder is not installed
    RunRecorder = None  # type: ignore[assignment,misc]

    class Terminated(Exception):  # type: ignore[no-redef]  # noqa: N818
        """SIGTERM turned into an exception."""

    def stop_reason(exc: BaseException) -> str:  # type: ignore[misc]
        if isinstance(exc, KeyboardInterrupt):
            return "interrupted by SIGINT (Ctrl-C)"
        if isinstance(exc, Terminated):
            return "terminated by SIGTERM"
        return f"failed: {type(exc).__name__}: {exc}"


MODES = ("receding", "offline")
TRAJECTORY_NAME = "trajectory.csv"
SUMMARY_NAME = "summary.json"
MCAP_NAME = "run.mcap"
CSV_HEADER = ("t", "x", "y", "vx", "vy", "ax", "ay", "coverage")
# Relative slack of the limit checks: rounding may not count as a violation.
LIMIT_TOL = 1e-9

Progress = Callable[[int, int], None]


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class PlanPaths:
    """Files of a run folder (``mcap`` is None when recording was off or unavailable)."""

    outdir: Path
    trajectory: Path
    summary: Path
    mission: Path
    mcap: Path | None


@dataclass(frozen=True)
class PlanRun:
    """What ``run_plan`` produced: the flown trajectory, the summary (as written to
    summary.json) and the files."""

    trajectory: Trajectory
    summary: dict[str, Any]
    paths: PlanPaths
    interrupted: bool = False
    stop_reason: str = "completed"


# ----------------------------------------------------------------------------- signals
class _StopRequest:
    """The last stop signal, kept so that a library swallowing the exception cannot hide it.

    CasADi's IPOPT interface catches a KeyboardInterrupt raised during a solve, prints a
    warning and returns; the loop calls :meth:`check` after every step to re-raise it.
    """

    def __init__(self) -> None:
        self.exc: BaseException | None = None

    def check(self) -> None:
        if self.exc is not None:
            exc, self.exc = self.exc, None
            raise exc

    def clear(self) -> None:
        self.exc = None


_STOP = _StopRequest()


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Terminated` and SIGINT KeyboardInterrupt
    (main thread only; a SIGINT the process ignores stays ignored); both are also noted in
    ``_STOP``.  The previous handlers are restored on the way out."""

    def on_term(signum: int, frame: Any) -> None:
        _STOP.exc = Terminated("SIGTERM")
        raise Terminated("SIGTERM")

    def on_int(signum: int, frame: Any) -> None:
        _STOP.exc = KeyboardInterrupt()
        raise KeyboardInterrupt

    try:
        prev_term = signal.getsignal(signal.SIGTERM)
        prev_int = signal.getsignal(signal.SIGINT)
        signal.signal(signal.SIGTERM, on_term)
        if prev_int is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, on_int)
    except ValueError:  # not in the main thread: signals cannot be handled here
        yield
        return
    _STOP.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, prev_term)
        if prev_int is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, prev_int)
        _STOP.clear()


# ----------------------------------------------------------------------------- safety
class _Guard:
    """Checks a control before it is applied; supplies the braking fallback."""

    def __init__(self, problem: CoverageProblem) -> None:
        self.p = problem
        self.A, self.B = double_integrator(problem.sample_time)
        self._halfplanes = None
        if problem.area is not None and is_convex(problem.area):
            # Convex areas (all validated missions): A p ≤ b, the boundary counts as inside.
            normals, offsets = convex_halfplanes(problem.area)
            span = float(np.max(np.ptp(problem.area, axis=0)))
            self._halfplanes = (normals, offsets + 1e-9 * max(span, 1.0))

    def _inside_area(self, pos: np.ndarray) -> bool:
        if self.p.area is None:
            return True
        if self._halfplanes is not None:
            normals, offsets = self._halfplanes
            return bool(np.all(normals @ pos <= offsets))
        return bool(points_in_polygon(pos, self.p.area))

    def position_ok(self, pos: np.ndarray) -> str | None:
        """None when ``pos`` is allowed, else why not."""
        p = self.p
        if not self._inside_area(pos):
            return "outside the area"
        for i, (cx, cy, rad) in enumerate(p.no_fly_circles):
            if bool(points_in_circle(pos, np.array([cx, cy]), rad)):
                return f"inside no-fly circle {i}"
        for i, poly in enumerate(p.no_fly_polygons):
            if bool(points_in_polygon(pos, poly)):
                return f"inside no-fly polygon {i}"
        return None

    def check(self, x: np.ndarray, u: np.ndarray) -> str | None:
        """None when applying ``u`` at ``x`` respects every limit, else the reason."""
        p = self.p
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            return "control is not a finite 2-vector"
        a = float(np.hypot(u[0], u[1]))
        if a > p.max_accel * (1 + LIMIT_TOL):
            return f"|u| = {a:.6g} m/s² exceeds a_max = {p.max_accel:g}"
        nxt = self.A @ x + self.B @ u
        v = float(np.hypot(nxt[2], nxt[3]))
        if v > p.max_speed * (1 + LIMIT_TOL):
            return f"|v| = {v:.6g} m/s would exceed v_max = {p.max_speed:g}"
        return self.position_ok(nxt[:2])

    def fallback(self, x: np.ndarray) -> np.ndarray:
        return braking_control(x[2:], self.p.max_accel, self.p.sample_time)


# ----------------------------------------------------------------------------- the loop
@dataclass
class _Loop:
    """Rows of the closed loop as they are committed (arrays sized for the whole run)."""

    problem: CoverageProblem
    states: np.ndarray
    controls: np.ndarray
    coverage: np.ndarray
    solve_ms: list[float] = field(default_factory=list)
    n: int = 1  # committed rows (row 0 is the start)
    failures: int = 0
    fallbacks: int = 0
    unsafe: int = 0  # steps where even braking could not keep the position allowed
    logged: int = 0  # rows already in the log
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def trajectory(self) -> Trajectory:
        n = self.n
        t = self.problem.sample_time * np.arange(n)
        controls = self.controls[:n].copy()
        controls[n - 1] = 0.0  # no control is applied from the last row
        return Trajectory(t, self.states[:n].copy(), controls, self.coverage[:n].copy())


class _Recorder:
    """Thin wrapper: no-op when recording is off; knows the remaining-map rate."""

    def __init__(self, rec: Any, period: float) -> None:
        self.rec = rec
        self.period = float(period)
        self._last: float | None = None

    def step(self, t: float, x: np.ndarray, u: np.ndarray, pred: np.ndarray | None,
             metrics: dict[str, Any], grid: CoverageGrid) -> None:
        if self.rec is None:
            return
        self.rec.log_step(t, x, u, pred, metrics)
        if self._last is None or t - self._last >= self.period - 1e-9:
            self.rec.log_remaining(t, grid.remaining())
            self._last = t

    def event(self, t: float, level: str, message: str) -> None:
        if self.rec is not None:
            self.rec.log_event(t, level, message)

    def finish(self, traj: Trajectory, start_row: int, grid: CoverageGrid, reason: str) -> None:
        """Log the rows from ``start_row`` not logged yet, the last row (no control, no
        solve), the final remaining map, and close the log with ``reason``."""
        if self.rec is None:
            return
        n = len(traj)
        for k in range(start_row, n - 1):
            x, u = traj.states[k], traj.controls[k]
            self.rec.log_step(float(traj.t[k]), x, u, None,
                              _metrics(None, traj.coverage[k], x, u, False))
        t_end = float(traj.t[-1])
        x_last = traj.states[-1]
        self.rec.log_step(t_end, x_last, np.zeros(2), None,
                          _metrics(None, traj.coverage[-1], x_last, np.zeros(2), False))
        self.event(t_end, "info", f"coverage H(T) = {traj.coverage[-1]:.4f}")
        with contextlib.suppress(Exception):
            self.rec.log_remaining(t_end, grid.remaining(), force=True)
        self.rec.close(reason=reason)


def _metrics(res: StepResult | None, coverage: float, x: np.ndarray, u: np.ndarray,
             fallback: bool) -> dict[str, Any]:
    return {
        "solve_time_ms": None if res is None else 1000.0 * float(res.solve_time_s),
        "status": "final" if res is None else str(res.status),
        "success": True if res is None else bool(res.success),
        "iterations": 0 if res is None else int(res.iterations),
        "objective": None if res is None else float(res.objective),
        "coverage": float(coverage),
        "speed": float(np.hypot(x[2], x[3])),
        "accel": float(np.hypot(u[0], u[1])),
        "fallback": bool(fallback),
    }


def _closed_loop(
    problem: CoverageProblem,
    planner: CoveragePlanner,
    grid: CoverageGrid,
    rec: _Recorder,
    progress: Progress | None,
    loop: _Loop,
) -> None:
    """Run the receding-horizon loop, committing rows into ``loop`` one by one."""
    K = problem.steps
    Ts = problem.sample_time
    guard = _Guard(problem)
    A, B = guard.A, guard.B
    for k in range(K):
        x = loop.states[k]
        t = k * Ts
        res = planner.step(x.copy())
        _STOP.check()  # a Ctrl-C the planner's solver swallowed still stops the run
        u = np.asarray(res.control, dtype=float).reshape(-1)
        if not res.success:
            loop.failures += 1
            msg = f"t={t:.2f} s: solver failed ({res.status}); planner used its fallback"
            loop.events.append((t, "warning", msg))
            rec.event(t, "warning", msg)
        why = guard.check(x, u)
        fallback = why is not None
        if fallback:
            loop.fallbacks += 1
            u = guard.fallback(x)
            msg = f"t={t:.2f} s: control rejected ({why}); braking within a_max instead"
            loop.events.append((t, "warning", msg))
            rec.event(t, "warning", msg)
            still = guard.check(x, u)
            if still is not None:
                loop.unsafe += 1
                msg = f"t={t:.2f} s: even braking leaves the limits ({still})"
                loop.events.append((t, "error", msg))
                rec.event(t, "error", msg)
        pred = None if res.predicted is None else np.asarray(res.predicted, dtype=float)
        nxt = A @ x + B @ u
        grid.add(nxt[:2])
        # Commit row k's control and row k+1 together, then count them.
        loop.controls[k] = u
        loop.states[k + 1] = nxt
        loop.coverage[k + 1] = grid.covered_mass  # H_k (2.20) of the normalised map
        loop.solve_ms.append(1000.0 * float(res.solve_time_s))
        loop.n = k + 2
        rec.step(t, x, u, pred, _metrics(res, loop.coverage[k], x, u, fallback), grid)
        loop.logged = k + 1
        if progress is not None:
            progress(k + 1, K)


# ----------------------------------------------------------------------------- checks
def trajectory_violations(traj: Trajectory, problem: CoverageProblem) -> list[str]:
    """Every way ``traj`` breaks the model (2.29), the limits or the geometry (empty if
    none): the check applied to an offline result before it may replace the receding one.
    """
    out: list[str] = []
    A, B = double_integrator(problem.sample_time)
    X, U = traj.states, traj.controls
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        return ["non-finite values"]
    if len(X) > 1:
        resid = X[1:] - (X[:-1] @ A.T + U[:-1] @ B.T)
        scale = 1.0 + float(np.max(np.abs(X)))
        if float(np.max(np.abs(resid))) > 1e-7 * scale:
            out.append(f"dynamics residual {float(np.max(np.abs(resid))):.3g}")
    if float(np.max(np.hypot(*U.T))) > problem.max_accel * (1 + LIMIT_TOL):
        out.append("acceleration above a_max")
    if float(np.max(np.hypot(*X[:, 2:].T))) > problem.max_speed * (1 + LIMIT_TOL):
        out.append("speed above v_max")
    guard = _Guard(problem)
    bad = [k for k, p in enumerate(X[:, :2]) if guard.position_ok(p) is not None]
    if bad:
        out.append(f"{len(bad)} positions outside the area or inside a no-fly zone")
    return out


def _coverage_of(problem: CoverageProblem, positions: np.ndarray) -> np.ndarray:
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    return grid.add_path(positions)


# ----------------------------------------------------------------------------- outputs
def _fmt(v: float) -> str:
    return repr(float(v))


def trajectory_csv(traj: Trajectory) -> str:
    """The CSV text: header ``t,x,y,vx,vy,ax,ay,coverage``, floats at repr precision."""
    lines = [",".join(CSV_HEADER)]
    data = np.column_stack([traj.t, traj.states, traj.controls, traj.coverage])
    lines += [",".join(_fmt(v) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None, "max": None, "mean": None}
    a = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(np.max(a)),
        "mean": float(np.mean(a)),
    }


def coverage_figures(traj: Trajectory, duration: float) -> dict[str, Any]:
    """H at T/4, T/2, 3T/4 and T (with the times of the rows used) and the mean of H.

    The mean is the area under H(t) over the planned duration, by the trapezoid rule,
    divided by T; an interrupted run's missing tail counts as its last value.
    """
    H, t = traj.coverage, traj.t
    Ts = float(t[1] - t[0]) if len(t) > 1 else 0.0
    at: dict[str, float | None] = {}
    at_t: dict[str, float] = {}
    for label, frac in (("T/4", 0.25), ("T/2", 0.5), ("3T/4", 0.75), ("T", 1.0)):
        k = int(round(frac * duration / Ts)) if Ts > 0 else 0
        at_t[label] = k * Ts
        at[label] = float(H[k]) if k < len(H) else None
    if len(t) > 1:
        area = float(np.trapezoid(H, t)) + float(H[-1]) * max(duration - float(t[-1]), 0.0)
        mean = area / duration
    else:
        mean = float(H[0]) if len(H) else 0.0
    return {"coverage_at": at, "coverage_at_t": at_t, "coverage_mean": mean}


def _settings_dump(settings: PlannerSettings, problem: CoverageProblem) -> dict[str, Any]:
    return {
        "planner": settings.model_dump(mode="json", by_alias=True),
        # λ as the NLP uses it (null "lambda" above means the formulation's default).
        "effective_lambda": float(getattr(settings, "effective_lambda", float("nan"))),
        "limits": {"max_speed": problem.max_speed, "max_accel": problem.max_accel},
        "radius": problem.radius,
        "sample_time": problem.sample_time,
        "duration": problem.duration,
        "horizon": int(settings.horizon),
        "start": [float(v) for v in problem.start],
        "cell_size": problem.cell_size,
        "bounds": list(problem.bounds),
    }


def _validate_choice(value: str, allowed: tuple[str, ...], name: str) -> str:
    if value not in allowed:
        raise InputError(Problem("<options>", f"must be one of {', '.join(allowed)}, got "
                                 f"{value!r}", name))
    return value


def _prepare_outdir(outdir: Path) -> None:
    if outdir.exists() and not outdir.is_dir():
        raise InputError(Problem(str(outdir), "exists and is not a directory", "output"))
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(Problem(str(outdir), f"cannot create the output folder: "
                                 f"{exc.strerror or exc}", "output")) from None


# ----------------------------------------------------------------------------- use case
def run_plan(
    loaded: LoadedMission,
    outdir: str | Path,
    *,
    mode: str = "receding",
    planner_kind: str | None = None,
    duration: float | None = None,
    horizon: int | None = None,
    start: tuple[float, float] | np.ndarray | None = None,
    progress: Progress | None = None,
    record: bool = True,
    remaining_period: float = 1.0,
    planner: CoveragePlanner | None = None,
) -> PlanRun:
    """Plan ``loaded``'s mission in closed loop and write the run folder ``outdir``.

    ``planner_kind``/``duration``/``horizon``/``start`` override the mission's planner
    section; ``planner`` injects a ready planner object (tests, other use cases) in
    place of the one ``make_planner`` would build.  ``progress(done, total)`` is called
    after every step.  ``remaining_period`` is the simulation-time period (s) of the
    remaining-map snapshots in run.mcap.

    Raises ``InputError`` for bad options, ``RunError`` when the planner fails (after
    saving everything up to that point).  Ctrl-C/SIGTERM do not raise: the result says
    ``interrupted=True``.
    """
    mission = loaded.mission
    _validate_choice(mode, MODES, "mode")
    kind = _validate_choice(planner_kind or mission.planner.kind, PLANNER_KINDS, "planner")
    label = kind if planner is None else str(getattr(planner, "name", kind))
    T, N = check_overrides(mission, duration=duration, horizon=horizon)
    if mode == "offline":
        try:
            from uavmission.planners.offline import optimise_offline  # noqa: F401
        except ImportError as exc:
            raise RunError(f"offline mode is not available: {exc}") from None
    settings = mission.planner.model_copy(update={"kind": kind, "duration": T, "horizon": N})
    problem = coverage_problem(mission, duration=T, horizon=N, start=start)
    out = Path(outdir)
    _prepare_outdir(out)
    mission_copy = copy_mission(loaded, out)
    wall0 = time.perf_counter()

    K = problem.steps
    loop = _Loop(problem, np.zeros((K + 1, 4)), np.zeros((K + 1, 2)), np.zeros(K + 1))
    loop.states[0] = problem.start
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(problem.start[:2])
    loop.coverage[0] = grid.covered_mass

    origin = None
    if mission.origin is not None:
        origin = (mission.origin.lat, mission.origin.lon, mission.origin.alt)
    raw_rec = None
    mcap_path = out / MCAP_NAME if record and RunRecorder is not None else None
    # In offline mode the log holds the trajectory that is kept, written at the end.
    live = mode == "receding"
    metadata = {
        "planner": label,
        "mode": mode,
        "settings": json.dumps(_settings_dump(settings, problem)),
    }

    def open_recorder() -> Any:
        if mcap_path is None:
            return None
        return RunRecorder(
            mcap_path,
            mission_text=loaded.text,
            mission_name=mission.name,
            metadata=metadata,
            problem=problem,
            origin=origin,
            altitude=float(mission.vehicle.altitude),
            remaining_period=remaining_period,
        )

    reason = "completed"
    record_error: str | None = None
    failure: BaseException | None = None
    setup_s = 0.0
    offline_info: dict[str, Any] | None = None
    final = None
    with _sigterm_raises():
        try:
            raw_rec = open_recorder() if live else None
            rec = _Recorder(raw_rec, remaining_period)
            try:
                t_setup = time.perf_counter()
                plan_obj = planner if planner is not None else make_planner(settings)
                plan_obj.reset(problem)
                setup_s = time.perf_counter() - t_setup
                loop_progress = progress
                if mode == "offline" and progress is not None:
                    # One bar for both phases: the loop is the first half.
                    def loop_progress(done: int, total: int) -> None:
                        progress(done, 2 * total)

                _closed_loop(problem, plan_obj, grid, rec, loop_progress, loop)
                final = loop.trajectory()
                if mode == "offline":
                    final, offline_info = _offline(problem, settings, final, loop, progress)
            except (KeyboardInterrupt, Terminated) as exc:
                reason = stop_reason(exc)
                _STOP.clear()
            except Exception as exc:  # a planner (or solver) failure: save, then raise
                reason = stop_reason(exc)
                failure = exc
            if final is None:
                final = loop.trajectory()
            try:
                if live:
                    # The recorder's own count: a signal between log_step and the
                    # bookkeeping below it must not log a row twice.
                    logged = getattr(raw_rec, "steps", loop.logged)
                    rec.finish(final, logged, grid, reason)
                else:
                    raw_rec = open_recorder()
                    rec = _Recorder(raw_rec, remaining_period)
                    replay_grid = _replay(rec, final, problem, loop, offline_info,
                                          settings.horizon)
                    rec.finish(final, len(final) - 1, replay_grid, reason)
            except Exception as exc:  # the log failed: still write the CSV and summary
                record_error = f"{type(exc).__name__}: {exc}"
                if raw_rec is not None:
                    with contextlib.suppress(Exception):
                        raw_rec.close(reason=f"failed: {record_error}")
        except (KeyboardInterrupt, Terminated) as exc:
            # A second interrupt while saving: still close the log, then write the files.
            reason = stop_reason(exc)
            if raw_rec is not None:
                with contextlib.suppress(Exception):
                    raw_rec.close(reason=reason)
            if final is None:
                final = loop.trajectory()
        wall_s = time.perf_counter() - wall0

        summary = _summary(
            loaded, mode, label, settings, problem, final, loop, offline_info,
            reason=reason, wall_s=wall_s, setup_s=setup_s,
            mcap=mcap_path, outdir=out,
        )
        if record_error is not None:
            summary["recording_error"] = record_error
        traj_path = out / TRAJECTORY_NAME
        summary_path = out / SUMMARY_NAME
        atomic_write_text(traj_path, trajectory_csv(final))
        atomic_write_text(summary_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")

    paths = PlanPaths(out, traj_path, summary_path, mission_copy, mcap_path)
    if failure is not None:
        raise RunError(
            f"planner {label!r} failed after {loop.n - 1} of {K} steps: "
            f"{type(failure).__name__}: {failure} (partial run saved in {out})"
        ) from failure
    if record_error is not None:
        raise RunError(f"the run was planned and saved in {out}, but its log {mcap_path} "
                       f"could not be written: {record_error}")
    return PlanRun(final, summary, paths, interrupted=reason != "completed", stop_reason=reason)


def _replay(rec: _Recorder, traj: Trajectory, problem: CoverageProblem, loop: _Loop,
            offline: dict[str, Any] | None, horizon: int) -> CoverageGrid:
    """Log the kept trajectory row by row (offline mode), horizons cut from it; returns
    the metric grid after the trajectory."""
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(traj.positions[0])
    if rec.rec is None:
        return grid
    kept_offline = offline is not None and offline.get("kept") == "offline"
    for k in range(len(traj) - 1):
        x, u = traj.states[k], traj.controls[k]
        pred = traj.states[k : k + horizon + 1]
        metrics = _metrics(None, traj.coverage[k], x, u, False)
        metrics["status"] = "offline" if kept_offline else "receding"
        if not kept_offline and k < len(loop.solve_ms):
            metrics["solve_time_ms"] = loop.solve_ms[k]
        rec.step(float(traj.t[k]), x, u, pred, metrics, grid)
        grid.add(traj.positions[k + 1])
    for t, level, message in loop.events:
        rec.event(t, level, message)
    grid.add(traj.positions[-1])
    return grid


def _offline(problem: CoverageProblem, settings: PlannerSettings, warm: Trajectory,
             loop: _Loop, progress: Progress | None = None
             ) -> tuple[Trajectory, dict[str, Any]]:
    """Optimise the whole mission from the receding result; keep the better trajectory.

    ``progress(done, total)`` continues the receding loop's count: K steps done of 2K, the
    optimiser's fraction f of its work then shown as K + f K.
    """
    K = problem.steps

    def report(fraction: float) -> None:
        if progress is not None:
            f = min(max(float(fraction), 0.0), 1.0)
            progress(K + int(round(f * K)), 2 * K)

    from uavmission.planners.offline import optimise_offline

    t0 = time.perf_counter()
    try:
        res = optimise_offline(problem, warm, settings, progress=report)
    except Exception as exc:  # the receding result stands; say why there is no other
        res = None
        error = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    _STOP.check()  # interrupted inside the solver: the receding result stands
    if res is None:
        info = {"status": f"failed: {error}", "solve_time_s": wall, "kept": "receding",
                "improved": False, "coverage_warm": float(warm.coverage[-1])}
        info["message"] = f"offline optimisation failed ({error}); kept the receding trajectory"
        loop.events.append((float(warm.t[-1]), "error", info["message"]))
        return warm, info
    cand = getattr(res, "trajectory", None)
    info: dict[str, Any] = {
        "status": str(getattr(res, "status", "unknown")),
        "solve_time_s": float(getattr(res, "solve_time_s", wall)),
        "coverage_warm": float(warm.coverage[-1]),
        "improved": bool(getattr(res, "improved", False)),
    }
    reported = getattr(res, "coverage_optimised", None)
    if reported is not None and np.isfinite(reported):
        info["coverage_optimised"] = float(reported)
    problems = trajectory_violations(cand, problem) if cand is not None else ["no trajectory"]
    chosen = warm
    if getattr(res, "kept", None) == "warm":
        pass  # the optimiser found nothing better itself
    elif problems:
        info["rejected"] = "; ".join(problems)
    elif len(cand) == len(warm):
        # Score both with the run's own metric so the comparison is like for like.
        H = _coverage_of(problem, cand.positions)
        cand = Trajectory(warm.t.copy(), cand.states.copy(),
                          np.vstack([cand.controls[:-1], np.zeros((1, 2))]), H)
        info["coverage_optimised"] = float(H[-1])
        if H[-1] > warm.coverage[-1]:
            chosen = cand
    else:
        info["rejected"] = f"{len(cand)} rows, expected {len(warm)}"
    info["kept"] = "offline" if chosen is cand else "receding"
    info["improved"] = info["kept"] == "offline"
    info["message"] = (
        f"offline optimisation ({info['status']}, {info['solve_time_s']:.2f} s): "
        f"H(T) {info['coverage_warm']:.4f} -> {info.get('coverage_optimised', float('nan')):.4f}"
        f", kept the {info['kept']} trajectory"
        + (f" (offline result rejected: {info['rejected']})" if "rejected" in info else "")
    )
    loop.events.append((float(warm.t[-1]), "info", info["message"]))
    return chosen, info


def _summary(
    loaded: LoadedMission, mode: str, kind: str, settings: PlannerSettings,
    problem: CoverageProblem, traj: Trajectory, loop: _Loop,
    offline: dict[str, Any] | None, *, reason: str, wall_s: float, setup_s: float,
    mcap: Path | None, outdir: Path,
) -> dict[str, Any]:
    speeds = np.hypot(*traj.states[:, 2:].T)
    accels = np.hypot(*traj.controls.T)
    summary: dict[str, Any] = {
        "mission": loaded.mission.name,
        "mission_file": str(loaded.path),
        "mode": mode,
        "planner": kind,
        "status": _status(reason),
        "interrupted": reason != "completed",
        "stop_reason": reason,
        "settings": _settings_dump(settings, problem),
        "coverage_final": float(traj.coverage[-1]),
        **coverage_figures(traj, problem.duration),
        "solve_time_ms": _quantiles(loop.solve_ms),
        "solver_failures": loop.failures,
        "limit_fallbacks": loop.fallbacks,
        "unsafe_steps": loop.unsafe,
        "max_speed_used": float(np.max(speeds)),
        "max_accel_used": float(np.max(accels)),
        "steps": len(traj) - 1,
        "planned_steps": problem.steps,
        "t_end": float(traj.t[-1]),
        "setup_s": setup_s,
        "wall_s": wall_s,
        "versions": package_versions(),
        "files": {
            "trajectory": str(outdir / TRAJECTORY_NAME),
            "summary": str(outdir / SUMMARY_NAME),
            "mission": str(outdir / MISSION_COPY_NAME),
            "mcap": None if mcap is None else str(mcap),
        },
    }
    if offline is not None:
        summary["offline"] = {k: v for k, v in offline.items() if k != "message"}
    return json.loads(json.dumps(summary, default=_json_default, allow_nan=True),
                      parse_constant=lambda c: None)


def _status(reason: str) -> str:
    """completed, interrupted (Ctrl-C, SIGTERM) or failed (an exception)."""
    if reason == "completed":
        return "completed"
    return "interrupted" if reason.startswith(("interrupted", "terminated")) else "failed"


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


__all__ = [
    "MODES",
    "PlanPaths",
    "PlanRun",
    "coverage_figures",
    "run_plan",
    "trajectory_csv",
    "trajectory_violations",
]
