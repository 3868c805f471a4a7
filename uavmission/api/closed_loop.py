"""The closed loop shared by ``plan`` and ``simulate``, and the run-folder helpers.

- :func:`run_closed_loop`: the receding-horizon loop on the nominal double integrator
  (2.29), every control checked by :class:`SafetyGuard` before it is applied (braking
  within a_max when it breaks a limit, counted and logged), rows committed one by one into
  :class:`LoopRows` so an interrupted run keeps everything up to the last full step;
- :func:`signals_raise`: SIGTERM and SIGINT become exceptions inside the loop, and
  :data:`STOP` remembers them when a solver swallows the KeyboardInterrupt;
- :class:`StepRecorder`: the MCAP log of each step (no-op when recording is off);
- :func:`coverage_figures`, :func:`quantiles`, :func:`prepare_outdir`, :func:`json_default`:
  summary figures and run-folder helpers.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import (
    convex_halfplanes,
    is_convex,
    points_in_circle,
    points_in_polygon,
)
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.planners.limits import braking_control
from uavmission.recording import Terminated

TRAJECTORY_NAME = "trajectory.csv"
SUMMARY_NAME = "summary.json"
MCAP_NAME = "run.mcap"
# Relative slack of the limit checks: rounding may not count as a violation.
LIMIT_TOL = 1e-9
Progress = Callable[[int, int], None]


# ----------------------------------------------------------------------------- signals
class StopRequest:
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


STOP = StopRequest()


@contextlib.contextmanager
def signals_raise() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Terminated` and SIGINT KeyboardInterrupt
    (main thread only; a SIGINT the process ignores stays ignored); both are also noted in
    ``STOP``.  The previous handlers are restored on the way out."""

    def on_term(signum: int, frame: Any) -> None:
        STOP.exc = Terminated("SIGTERM")
        raise Terminated("SIGTERM")

    def on_int(signum: int, frame: Any) -> None:
        STOP.exc = KeyboardInterrupt()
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
    STOP.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, prev_term)
        if prev_int is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, prev_int)
        STOP.clear()


# ----------------------------------------------------------------------------- safety
class SafetyGuard:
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
class LoopRows:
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


class StepRecorder:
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
                              step_metrics(None, traj.coverage[k], x, u, False))
        t_end = float(traj.t[-1])
        x_last = traj.states[-1]
        self.rec.log_step(t_end, x_last, np.zeros(2), None,
                          step_metrics(None, traj.coverage[-1], x_last, np.zeros(2), False))
        self.event(t_end, "info", f"coverage H(T) = {traj.coverage[-1]:.4f}")
        with contextlib.suppress(Exception):
            self.rec.log_remaining(t_end, grid.remaining(), force=True)
        self.rec.close(reason=reason)


def step_metrics(res: StepResult | None, coverage: float, x: np.ndarray, u: np.ndarray,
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


def run_closed_loop(
    problem: CoverageProblem,
    planner: CoveragePlanner,
    grid: CoverageGrid,
    rec: StepRecorder,
    progress: Progress | None,
    loop: LoopRows,
) -> None:
    """Run the receding-horizon loop, committing rows into ``loop`` one by one."""
    K = problem.steps
    Ts = problem.sample_time
    guard = SafetyGuard(problem)
    A, B = guard.A, guard.B
    for k in range(K):
        x = loop.states[k]
        t = k * Ts
        res = planner.step(x.copy())
        STOP.check()  # a Ctrl-C the planner's solver swallowed still stops the run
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
        rec.step(t, x, u, pred, step_metrics(res, loop.coverage[k], x, u, fallback), grid)
        loop.logged = k + 1
        if progress is not None:
            progress(k + 1, K)


# ----------------------------------------------------------------------------- figures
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


def quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None, "max": None, "mean": None}
    a = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(np.max(a)),
        "mean": float(np.mean(a)),
    }


# ----------------------------------------------------------------------------- run folder
def prepare_outdir(outdir: Path) -> None:
    if outdir.exists() and not outdir.is_dir():
        raise InputError(Problem(str(outdir), "exists and is not a directory", "output"))
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(Problem(str(outdir), f"cannot create the output folder: "
                                 f"{exc.strerror or exc}", "output")) from None


def json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
