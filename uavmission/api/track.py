"""Search and track a moving target (thesis chapter 3): the ``simulate`` path of a mission
with a ``target`` section.

Closed loop per sample k (t = k Ts), on the planning model (3.40) for the UAV:

1. the true target (3.39) is seen when it lies in the footprint B_r (3.3); then a
   measurement y = C_e x^e + v, v ~ N(0, R_v) (3.4) is taken;
2. the Gaussian-mixture filter updates the belief (detection (3.17)–(3.18) or the grid
   not-seen update (3.33)) and reduces it (Algorithm 1);
3. the tracking MPC (3.43) plans on the belief, its first control is applied;
4. UAV, belief (3.21) and target (3.39) advance one sample.

:func:`track_loop` is the pure loop (no I/O; used by the bench); :func:`run_track` writes
the run folder like ``simulate``: trajectory.csv (the plan columns, then the target's),
summary.json (with the tracking figures) and run.mcap with ``/target/truth``,
``/target/measurement``, ``/target/belief`` (foxglove.Grid of the position density) and
``/target/components`` (foxglove.SceneUpdate of the components' 95 % ellipses).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2

from uavmission.api.closed_loop import (
    MCAP_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    coverage_figures,
    prepare_outdir,
    quantiles,
)
from uavmission.api.mission import copy_mission
from uavmission.api.problem import coverage_problem
from uavmission.api.versions import package_versions
from uavmission.config.loader import LoadedMission
from uavmission.config.target import Target
from uavmission.core.coverage import CoverageGrid
from uavmission.core.mixture import GaussianMixture
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, Problem, RunError
from uavmission.estimators.gm_filter import (
    GMFilter,
    NotSeenModel,
    ProcessNoise,
    ReductionSettings,
    constant_velocity_matrices,
)
from uavmission.planners.tracking_mpc import TrackingMPC, TrackingProblem
from uavmission.util.atomic import atomic_write_text

TRUTH = "/target/truth"
MEASUREMENT = "/target/measurement"
BELIEF = "/target/belief"
COMPONENTS = "/target/components"
REGION_CONFIDENCE = 0.95
Progress = Callable[[int, int], None]


# ----------------------------------------------------------------------------- settings
def target_settings(mission: Any, file: str = "<mission>") -> Target:
    """The mission's ``target`` section as a :class:`Target` (validating a plain dict)."""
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
class TrackSetup:
    """Everything numeric the closed loop needs, built from a mission."""

    Ts: float
    radius: float
    max_speed: float
    max_accel: float
    horizon: int
    start: np.ndarray  # (4,) UAV
    prior: GaussianMixture
    A: np.ndarray
    noise: ProcessNoise
    R: np.ndarray
    not_seen: NotSeenModel
    reduction: ReductionSettings
    objective: str
    slots: int
    truth: Target
    guidance: tuple[float, float, float] = (0.0, 3.0, 0.0)  # weight, σ_s (m), attractor gain
    effort_weight: float = 1e-3  # ρ of the in-view effort term
    detection_speed_penalty: float = 0.0  # κ_v of the search objective

    @classmethod
    def from_mission(cls, mission: Any, target: Target, *,
                     max_components: int | None = None) -> TrackSetup:
        p = mission.planner
        Ts = float(p.sample_time)
        A, _ = constant_velocity_matrices(Ts)
        r = float(mission.sensor.footprint_radius)
        red = target.reduction
        return cls(
            Ts=Ts, radius=r, max_speed=float(mission.vehicle.max_speed),
            max_accel=float(mission.vehicle.max_accel), horizon=int(p.horizon),
            start=np.array([*mission.start.position, *mission.start.velocity], float),
            prior=GaussianMixture(*target.prior_arrays()), A=A,
            noise=ProcessNoise(*target.noise_arrays(Ts)), R=target.measurement_cov(),
            not_seen=NotSeenModel(radius=r, cell_size=target.not_seen.cell_size,
                                  inscribed_mass=target.not_seen.inscribed_mass,
                                  confidence=target.not_seen.confidence),
            reduction=ReductionSettings(
                max_components=int(max_components or red.max_components),
                min_components=min(red.min_components, int(max_components or 10**9)),
                threshold=float(red.threshold)),
            objective=target.mpc.objective, slots=int(target.mpc.components), truth=target,
            guidance=(float(target.mpc.guidance_weight), float(target.mpc.guidance_sigma),
                      float(target.mpc.attractor_gain)),
            effort_weight=float(target.mpc.effort_weight),
            detection_speed_penalty=float(target.mpc.detection_speed_penalty))

    def filter(self) -> GMFilter:
        return GMFilter(self.A, self.noise, self.R, self.not_seen, self.reduction)

    def mpc(self) -> TrackingMPC:
        return TrackingMPC(TrackingProblem(
            radius=self.radius, max_speed=self.max_speed, max_accel=self.max_accel,
            sample_time=self.Ts, horizon=self.horizon, target_matrix=self.A, noise=self.noise,
            slots=self.slots, objective=self.objective, guidance_weight=self.guidance[0],
            guidance_sigma=self.guidance[1], attractor_gain=self.guidance[2],
            attractor_level=1.0, effort_weight=self.effort_weight,
            detection_speed_penalty=self.detection_speed_penalty))


# ----------------------------------------------------------------------------- the loop
@dataclass
class TrackStep:
    """One sample of the closed loop."""

    t: float
    uav: np.ndarray  # (4,) UAV state at t
    control: np.ndarray  # (2,)
    predicted: np.ndarray  # (N+1, 4) the MPC's plan
    truth: np.ndarray  # (4,) target state at t
    measurement: np.ndarray | None  # (2,) when detected
    belief: GaussianMixture  # updated and reduced p(x_k | Y_k)
    filter_ms: float
    solve_ms: float
    success: bool
    status: str
    in_region: bool  # truth inside the belief's 95 % highest-density region

    @property
    def detected(self) -> bool:
        return self.measurement is not None

    @property
    def distance(self) -> float:
        return float(np.hypot(*(self.uav[:2] - self.truth[:2])))


def sample_noise(noise: ProcessNoise, rng: np.random.Generator) -> np.ndarray:
    """One draw of the process-noise mixture (3.25)."""
    beta = noise.weights / noise.weights.sum()
    m = int(rng.choice(len(beta), p=beta))
    return rng.multivariate_normal(noise.means[m], noise.covs[m], method="eigh")


def initial_truth(target: Target, prior: GaussianMixture, rng: np.random.Generator
                  ) -> np.ndarray:
    if target.truth.state is not None:
        return np.asarray(target.truth.state, float)
    m = int(rng.choice(prior.n_components, p=prior.weights / prior.weights.sum()))
    return rng.multivariate_normal(prior.means[m], prior.covs[m])


def in_hpd_region(belief: GaussianMixture, point: np.ndarray, rng: np.random.Generator,
                  confidence: float = REGION_CONFIDENCE, samples: int = 1000) -> bool:
    """Is ``point`` (2,) in the position marginal's highest-density region of ``confidence``?

    The region {p : h(p) ≥ c} with P(h(X) ≥ c) = confidence; c is the (1 − confidence)
    quantile of h at samples X drawn from h (Monte Carlo, seeded).
    """
    pos = belief.marginal([0, 1])
    counts = rng.multinomial(samples, pos.weights / pos.weights.sum())
    L = np.linalg.cholesky(pos.covs)
    idx = np.repeat(np.arange(pos.n_components), counts)
    z = rng.standard_normal((samples, 2))
    x = pos.means[idx] + np.einsum("nij,nj->ni", L[idx], z)
    level = float(np.quantile(pos.log_pdf(x), 1.0 - confidence))
    return bool(pos.log_pdf(np.asarray(point, float)) >= level)


def track_loop(setup: TrackSetup, steps: int, seed: int, *,
               on_step: Callable[[int, TrackStep], None] | None = None,
               timing: bool = True) -> list[TrackStep]:
    """Run the search-and-track closed loop for ``steps`` samples (pure, deterministic).

    Random streams (``seed``): the initial truth (if sampled), the target's disturbance and
    the measurement noise share one generator; the region test has its own, so it cannot
    change the run.
    """
    rng = np.random.default_rng(seed)
    region_rng = np.random.default_rng([seed, 1])
    filt = setup.filter()
    mpc = setup.mpc()
    A_uav, B_uav = constant_velocity_matrices(setup.Ts)
    belief = setup.prior
    truth = initial_truth(setup.truth, setup.prior, rng)
    x = setup.start.copy()
    out: list[TrackStep] = []
    for k in range(steps):
        t = k * setup.Ts
        y = None
        if float(np.hypot(*(truth[:2] - x[:2]))) < setup.radius:  # (3.3)
            y = truth[:2] + rng.multivariate_normal(np.zeros(2), setup.R)  # (3.4)
        t0 = time.perf_counter()
        belief = filt.reduce(filt.update(belief, x[:2], y))
        f_ms = 1000.0 * (time.perf_counter() - t0)
        res = mpc.step(x, belief, in_view=y is not None)
        step = TrackStep(t, x.copy(), np.asarray(res.control, float), res.predicted,
                         truth.copy(), y, belief, f_ms if timing else float("nan"),
                         1000.0 * res.solve_time_s if timing else float("nan"),
                         bool(res.success), str(res.status),
                         in_hpd_region(belief, truth[:2], region_rng))
        out.append(step)
        if on_step is not None:
            on_step(k, step)
        x = A_uav @ x + B_uav @ step.control
        belief = filt.predict(belief)
        truth = setup.A @ truth + sample_noise(setup.noise, rng)  # (3.39)
    return out


def track_figures(steps: list[TrackStep], radius: float) -> dict[str, Any]:
    """The summary's tracking figures (issue 6 item 4)."""
    det = [i for i, s in enumerate(steps) if s.detected]
    first = det[0] if det else None
    after = steps[first:] if first is not None else []
    dist = [s.distance for s in after]
    comps = [s.belief.n_components for s in steps]
    f_ms = [s.filter_ms for s in steps if math.isfinite(s.filter_ms)]
    s_ms = [s.solve_ms for s in steps if math.isfinite(s.solve_ms)]
    return {
        "first_detection_s": None if first is None else float(steps[first].t),
        "in_view_fraction": (float(np.mean([s.detected for s in after])) if after else None),
        "distance_after_detection_m": {
            "mean": float(np.mean(dist)) if dist else None,
            "max": float(np.max(dist)) if dist else None},
        "components": {"median": float(np.median(comps)) if comps else None,
                       "max": int(max(comps)) if comps else None},
        "filter_time_ms": {k: v for k, v in quantiles(f_ms).items() if k in ("median", "p95")},
        "solve_time_ms": {k: v for k, v in quantiles(s_ms).items() if k in ("median", "p95")},
        "truth_in_region_fraction": (float(np.mean([s.in_region for s in steps]))
                                     if steps else None),
        "solver_failures": int(sum(not s.success for s in steps)),
        "footprint_radius_m": radius,
    }


# ----------------------------------------------------------------------------- logging
def belief_grid(belief: GaussianMixture, extra_points: np.ndarray, cells: int = 64
                ) -> tuple[np.ndarray, tuple[float, float], float]:
    """Position density on a square-celled grid over the belief's 99 % rectangle and the
    given points: (density (ny, nx), origin (x, y), cell)."""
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


def _log_target(rec: Any, step: TrackStep, snapshot: bool) -> None:
    from uavmission.recording import messages as msg

    t = step.t
    tr = step.truth
    rec.log_message(TRUTH, t, "uavmission.TargetTruth", {
        "timestamp": msg.stamp(t), "x": float(tr[0]), "y": float(tr[1]),
        "vx": float(tr[2]), "vy": float(tr[3])})
    if step.measurement is not None:
        rec.log_message(MEASUREMENT, t, "uavmission.TargetMeasurement", {
            "timestamp": msg.stamp(t), "x": float(step.measurement[0]),
            "y": float(step.measurement[1])})
    if snapshot:
        dens, origin, cell = belief_grid(step.belief, np.stack([step.uav[:2], tr[:2]]))
        rec.log_grid(BELIEF, t, {"density": dens}, origin, cell,
                     extra={"components": step.belief.n_components})
        b = step.belief
        order = np.argsort(-b.weights)[:30]
        lines = [msg.line_strip(msg.covariance_ellipse(b.means[i, :2], b.covs[i, :2, :2]),
                                0.0, msg.color(1.0, 0.2, 0.8, float(min(1.0, 0.3 + b.weights[i]))),
                                thickness=0.04, loop=True) for i in order]
        rec.log_message(COMPONENTS, t, "foxglove.SceneUpdate",
                        msg.scene_update([msg.scene_entity(t, "belief", lines=lines)]))


def _csv(steps: list[TrackStep], coverage: list[float]) -> str:
    header = ["t", "x", "y", "vx", "vy", "ax", "ay", "coverage", "target_x", "target_y",
              "target_vx", "target_vy", "detected", "distance", "components", "in_region"]
    lines = [",".join(header)]
    for s, c in zip(steps, coverage, strict=True):
        vals = [s.t, *s.uav, *s.control, c, *s.truth, float(s.detected), s.distance,
                float(s.belief.n_components), float(s.in_region)]
        lines.append(",".join(repr(float(v)) for v in vals))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class TrackRun:
    summary: dict[str, Any]
    outdir: Path
    interrupted: bool = False
    stop_reason: str = "completed"
    steps: list[TrackStep] = field(default_factory=list, repr=False)


def run_track(loaded: LoadedMission, outdir: str | Path, *, seed: int | None = None,
              duration: float | None = None, timing: bool = True, record: bool = True,
              snapshot_period: float = 0.5, progress: Progress | None = None) -> TrackRun:
    """Simulate the search and track of ``loaded``'s target; write the run folder.

    The UAV flies the planning model (3.40) exactly (no wind or GPS error on this path).
    Raises ``InputError`` for a bad target section, ``RunError`` if the loop fails (the
    steps flown so far are written first).
    """
    from uavmission.recording import RunRecorder, stop_reason

    mission = loaded.mission
    file = str(loaded.path)
    target = target_settings(mission, file)
    sim = getattr(mission, "simulation", None)
    seed = int(seed if seed is not None else getattr(sim, "seed", 0) or 0)
    setup = TrackSetup.from_mission(mission, target)
    problem = coverage_problem(mission, duration=duration)
    n_steps = problem.steps
    out = Path(outdir)
    prepare_outdir(out)
    copy_mission(loaded, out)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    coverage: list[float] = []
    rec = None
    if record:
        rec = RunRecorder(out / MCAP_NAME, mission_text=loaded.text, mission_name=mission.name,
                          metadata={"planner": "track_mpc", "mode": "simulate",
                                    "settings": json.dumps({"seed": seed,
                                                            "target": target.model_dump(
                                                                mode="json")})},
                          problem=problem, origin=None
                          if mission.origin is None else (mission.origin.lat,
                                                          mission.origin.lon,
                                                          mission.origin.alt),
                          altitude=float(mission.vehicle.altitude), record_wall_time=timing)
    last_snap = [-math.inf]
    first_seen = [False]

    collected: list[TrackStep] = []

    def on_step(k: int, s: TrackStep) -> None:
        collected.append(s)
        grid.add(s.uav[:2])
        coverage.append(float(grid.covered_mass))
        if rec is not None:
            snap = (s.t - last_snap[0] >= snapshot_period - 1e-9
                    or (s.detected and not first_seen[0]))
            if snap:
                last_snap[0] = s.t
            first_seen[0] = first_seen[0] or s.detected
            _log_target(rec, s, snap)
            rec.log_step(s.t, s.uav, s.control, s.predicted, {
                "solve_time_ms": s.solve_ms if timing else None,
                "filter_time_ms": s.filter_ms if timing else None,
                "status": s.status, "success": s.success, "coverage": coverage[-1],
                "components": s.belief.n_components, "detected": s.detected,
                "distance_m": s.distance, "truth_in_region": s.in_region})
            if not s.success:
                rec.log_event(s.t, "warning", f"t={s.t:.2f} s: solver failed ({s.status})")
        if progress is not None:
            progress(k + 1, n_steps)

    wall0 = time.perf_counter()
    reason = "completed"
    failure: BaseException | None = None
    try:
        track_loop(setup, n_steps, seed, on_step=on_step, timing=timing)
    except KeyboardInterrupt as exc:
        reason = stop_reason(exc)
    except Exception as exc:  # noqa: BLE001 - reported as RunError after saving
        reason = stop_reason(exc)
        failure = exc
    finally:
        if rec is not None:
            rec.close(reason=reason)
    wall = time.perf_counter() - wall0
    steps = collected
    figures = track_figures(steps, setup.radius)
    n = len(steps)
    states = [st.uav for st in steps]
    controls = [st.control for st in steps]
    cov_rows = list(coverage[:n])
    if n:  # the state reached by the last control closes the trajectory (K + 1 rows)
        A_uav, B_uav = constant_velocity_matrices(setup.Ts)
        states.append(A_uav @ states[-1] + B_uav @ controls[-1])
        controls.append(np.zeros(2))
        grid.add(states[-1][:2])
        cov_rows.append(float(grid.covered_mass))
    traj = Trajectory(setup.Ts * np.arange(len(states)), np.array(states).reshape(-1, 4),
                      np.array(controls).reshape(-1, 2), np.asarray(cov_rows, float))
    s_ms = [st.solve_ms for st in steps if math.isfinite(st.solve_ms)]
    flown = float(n * setup.Ts)
    summary: dict[str, Any] = {
        "mission": mission.name,
        "mission_file": file,
        "mode": "simulate",
        "planner": "track_mpc",
        "plant": "double-integrator",
        "command": "setpoint",
        "seed": seed,
        "interrupted": reason != "completed",
        "stop_reason": reason,
        "target": target.model_dump(mode="json"),
        **figures,
        # solve_time_ms with max and mean too, like every other run's summary
        "solve_time_ms": quantiles(s_ms),
        "coverage_final": float(cov_rows[-1]) if cov_rows else 0.0,
        **(coverage_figures(traj, problem.duration) if n else {}),
        # The UAV flies the planning model exactly on this path: no tracking error or tilt.
        "tracking_error_m": {"rms": 0.0, "max": 0.0},
        "max_tilt_deg": 0.0,
        "motor_saturation_fraction": 0.0,
        "steps": n,
        "planned_steps": n_steps,
        "t_end": flown,
        "wall_s": wall if timing else None,
        "real_time_factor": (flown / wall) if (timing and wall > 0) else None,
        "versions": package_versions(),
        "files": {"trajectory": TRAJECTORY_NAME, "summary": SUMMARY_NAME,
                  "mission": "mission.yaml", "mcap": MCAP_NAME if record else None},
    }
    atomic_write_text(out / TRAJECTORY_NAME, _csv(steps, coverage[: len(steps)]))
    atomic_write_text(out / SUMMARY_NAME, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    if failure is not None:
        raise RunError(f"tracking simulation failed after {len(steps)} of {n_steps} steps: "
                       f"{type(failure).__name__}: {failure} (partial run saved in {out})"
                       ) from failure
    return TrackRun(summary, out, reason != "completed", reason, steps)


def run_track_for_simulate(loaded: LoadedMission, outdir: str | Path, options: Any = None, *,
                           progress: Progress | None = None) -> TrackRun:
    """``simulate``'s entry for a mission with a ``target``: ``options`` is a
    ``uavmission.api.simulate.SimulateOptions`` (seed, duration, timing, record are used).

    This path flies the planning model; asking for what it does not model (the quadrotor
    plant, wind, turbulence, GPS error) is a bad input rather than silently ignored.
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
