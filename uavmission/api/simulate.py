"""The ``simulate`` use case: fly a mission's plan on a vehicle model, in wind, with GPS error.

Closed loop (thesis 2.4, 2.6): every planner step (Ts) the planner sees the *estimated*
state (truth + GPS error); the vehicle — the ideal double integrator (2.26) or the full
quadrotor (2.21)–(2.25) behind the PX4-like cascaded controller — is integrated with a
fixed step (the rate-loop period, ≤ 4 ms) in the wind; the coverage metric H_k (2.20),
the tracking error and the figures use the *true* state.

Ways of commanding the vehicle (``command``):

- ``setpoint``: every Ts the MPC solves from the estimate; the controller gets the planned
  path over the next Ts (position, velocity and acceleration feed-forward, PX4 offboard
  pos+vel+acc), i.e. p̂ + v̂ τ + ½ u τ² from the estimate p̂, v̂ with the first control u
  (the tracking error is then against a path re-anchored every Ts at the estimate; the
  ``trajectory`` command is the one that shows how well a whole plan is followed).
- ``waypoint-slice`` (thesis 2.6.6): solve every m steps (``slice_steps``) from the
  estimate and command the next m predicted positions, one per Ts, with the predicted
  velocity as feed-forward (``waypoint_feed_forward``, default on; off = position-only
  waypoints, which PX4's position P loop alone follows about v / MPC_XY_P behind); in
  between the planner only observes the estimate, so its warm start shifts by m.
- ``trajectory``: first plan the whole mission on the nominal model (the ``plan`` closed
  loop), then track it with position, velocity and acceleration feed-forward.

Between planner samples every command flies the planned double-integrator motion
p + v τ + a τ²/2 (not a 10 Hz staircase under the 50 Hz position loop). The acceleration
sent with it is the offboard feed-forward of ``simulation.feed_forward`` (on by default,
:class:`~uavmission.controllers.px4.FeedForward`): the planned acceleration 0.1 s ahead,
scaled by 1 + MPC_XY_VEL_D_ACC (PX4's D term acts on the measured acceleration), plus the
rotor drag k v_ref the airframe will meet.  With it the Iris behind PX4's default gains
tracks the MPC path of gazebo-experiment-1 at 2 m/s with 0.06 m RMS (0.31 m without).

The planner is handed a start it can plan from (:class:`_PlannerStart`): a measured speed
above v_max, a position outside the area or a velocity too fast to stop inside would make
every MPC solve infeasible; such starts are moved to the nearest feasible one and counted
(``planner_speed_clips``, ``planner_area_clips``).

When a solve fails (or its control breaks a limit) the quadrotor brakes to rest and
holds there, as PX4's Hold failsafe would, until a solve succeeds (``hold_steps``).

Outputs: OUTDIR/trajectory.csv (``t,x,y,vx,vy,ax,ay,coverage`` = the true state, then the
estimate, the reference, altitude, attitude, motor commands, wind), summary.json,
run.mcap (plan's topics + ``/uav/attitude``, ``/uav/reference``, ``/uav/motors``,
``/wind``) and mission.yaml.  With ``timing=False`` every wall-clock figure is left out
(null) so that two runs with the same seed write byte-identical files.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavmission.api.closed_loop import (
    MCAP_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    LoopRows,
    SafetyGuard,
    StepRecorder,
    coverage_figures,
    json_default,
    prepare_outdir,
    quantiles,
    run_closed_loop,
)
from uavmission.api.mission import copy_mission
from uavmission.api.problem import coverage_problem
from uavmission.api.versions import package_versions
from uavmission.config.loader import LoadedMission
from uavmission.config.simulation import Simulation
from uavmission.controllers.px4 import (
    FeedForward,
    Px4Controller,
    Px4Gains,
    Setpoint,
    rotor_drag_per_speed,
)
from uavmission.core.coverage import CoverageGrid
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import convex_halfplanes, is_convex
from uavmission.core.trajectory import Trajectory
from uavmission.disturbances.gps import PROFILES, GpsProfile, make_gps_error
from uavmission.disturbances.wind import Gust, make_wind
from uavmission.errors import InputError, Problem, RunError
from uavmission.planners import make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.planners.limits import braking_control
from uavmission.plants.airframe import Airframe, load_airframe, max_horizontal_accel
from uavmission.plants.quadrotor import Quadrotor, quat_to_euler, tilt_angle
from uavmission.recording import RunRecorder, Terminated, stop_reason
from uavmission.util.atomic import atomic_write_text

PLANTS = ("double-integrator", "quadrotor")
COMMANDS = ("setpoint", "waypoint-slice", "trajectory")
TURBULENCE = ("none", "light", "moderate", "severe")
GPS = ("none", "gps", "rtk")

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SimulateOptions:
    """Command-line overrides of the mission's ``simulation`` section (None = keep)."""

    plant: str | None = None
    command: str | None = None
    wind_speed: float | None = None
    wind_direction: float | None = None
    turbulence: str | None = None
    gps: str | None = None
    seed: int | None = None
    duration: float | None = None
    timing: bool = True  # False: no wall-clock figures (byte-identical reruns)
    record: bool = True
    simulation: Simulation | None = None  # replaces the mission's section (API callers)


@dataclass(frozen=True)
class SimulateRun:
    summary: dict[str, Any]
    outdir: Path
    interrupted: bool = False
    stop_reason: str = "completed"


# ----------------------------------------------------------------------------- signals
@contextlib.contextmanager
def _stop_requests(flag: dict[str, BaseException | None]) -> Iterator[None]:
    """SIGINT/SIGTERM raise as usual *and* set ``flag``: a solver (CasADi/IPOPT) that
    swallows the exception as a failed solve cannot make the run ignore the request."""
    def handler(signum: int, frame: Any) -> None:
        exc: BaseException = KeyboardInterrupt() if signum == signal.SIGINT else Terminated(
            "SIGTERM")
        flag["stop"] = exc
        raise exc

    try:
        previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# ----------------------------------------------------------------------------- settings
def simulation_settings(loaded: LoadedMission, options: SimulateOptions) -> Simulation:
    """The mission's ``simulation`` section (defaults if absent) with ``options`` applied."""
    base = options.simulation or getattr(loaded.mission, "simulation", None)
    sim = base if isinstance(base, Simulation) else Simulation()
    problems = []
    for name, value, allowed in (("--plant", options.plant, PLANTS),
                                 ("--command", options.command, COMMANDS),
                                 ("--turbulence", options.turbulence, TURBULENCE),
                                 ("--gps", options.gps, GPS)):
        if value is not None and value not in allowed:
            problems.append(Problem("command line", f"must be one of {', '.join(allowed)}, "
                                    f"got {value!r}", name))
    if options.wind_speed is not None and not (math.isfinite(options.wind_speed)
                                               and options.wind_speed >= 0):
        problems.append(Problem("command line", "wind speed must be a finite number ≥ 0 m/s",
                                "--wind"))
    if problems:
        raise InputError(problems)
    wind = sim.wind.model_copy(update={k: v for k, v in (
        ("speed", options.wind_speed), ("direction_deg", options.wind_direction),
        ("turbulence", options.turbulence)) if v is not None})
    gps = sim.gps if options.gps is None else sim.gps.model_copy(update={"profile": options.gps})
    update: dict[str, Any] = {"wind": wind, "gps": gps}
    for key, value in (("plant", options.plant), ("command", options.command),
                       ("seed", options.seed)):
        if value is not None:
            update[key] = value
    return sim.model_copy(update=update)


def check_acceleration_limit(mission_file: str, a_max: float, airframe: Airframe,
                             max_vertical_accel: float) -> float:
    """(2.27): the planner's a_max must not exceed what the airframe can give horizontally."""
    available = max_horizontal_accel(airframe, max_vertical_accel)
    if a_max > available:
        raise InputError(Problem(
            mission_file,
            f"max_accel {a_max:g} m/s² exceeds the {available:.3g} m/s² the airframe "
            f"{airframe.name!r} can give horizontally while keeping {max_vertical_accel:g} "
            f"m/s² for altitude (2.27): F_T^max/m = {airframe.max_thrust / airframe.mass:.3g}"
            " m/s²",
            "vehicle.max_accel",
        ))
    return available


def _airframe_source(name: str, mission_path: Path) -> str | Path:
    """A built-in name as is; a file path relative to the mission file's folder."""
    if name.endswith((".yaml", ".yml")) or "/" in name:
        path = Path(name)
        return path if path.is_absolute() else Path(mission_path).parent / path
    return name


def _gps_profile(sim: Simulation) -> GpsProfile:
    base = PROFILES[sim.gps.profile]
    over = {k: getattr(sim.gps, k) for k in ("bias_sigma", "bias_tau", "noise_sigma",
                                             "velocity_sigma") if getattr(sim.gps, k) is not None}
    return GpsProfile(**{**base.__dict__, **over})


# ----------------------------------------------------------------------------- references
class _Reference:
    """The planned double-integrator motion (2.26) as the controller's setpoints.

    A path is a run of planner samples from ``t0``, Ts apart: sample i holds (p_i, v_i)
    and the acceleration a_i kept over it (ZOH).  Between samples the reference is the
    planned motion p_i + v_i τ + a_i τ²/2, v_i + a_i τ — not a staircase of 10 Hz
    setpoints under the 50 Hz position loop.  Before ``t0`` the first sample and after
    the last one its motion are extrapolated.  The acceleration sent as feed-forward is
    :class:`FeedForward`'s (planned acceleration ``lead`` s ahead, D-term and rotor-drag
    compensation).
    """

    def __init__(self, z: float, Ts: float, feed_forward: FeedForward | None = None,
                 gains: Px4Gains | None = None) -> None:
        self.z = z
        self.Ts = Ts
        self.ff = feed_forward or FeedForward()
        self.gains = gains or Px4Gains()
        self.feed_forward = True
        self.set(0.0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))

    def set(self, t0: float, p0, v0, a, feed_forward: bool = True) -> None:
        """One sample: the motion from (p0, v0) under the constant acceleration a."""
        self.set_path(t0, [(p0[0], p0[1], v0[0], v0[1])], [a], feed_forward)

    def set_path(self, t0: float, states, controls, feed_forward: bool = True) -> None:
        """Samples (n, 4) [x, y, vx, vy] and their accelerations (n, 2) from ``t0``."""
        self.t0 = t0
        self.samples = [(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(a[0]),
                         float(a[1])) for x, a in zip(states, controls, strict=False)]
        self.feed_forward = feed_forward

    def _sample(self, t: float) -> tuple[tuple, float]:
        i = int(math.floor((t - self.t0) / self.Ts + 1e-9))
        i = min(max(i, 0), len(self.samples) - 1)
        return self.samples[i], t - (self.t0 + i * self.Ts)

    def at(self, t: float) -> tuple[tuple, tuple, tuple]:
        (x, y, vx, vy, ax, ay), tau = self._sample(t)
        px = x + vx * tau + 0.5 * ax * tau * tau
        py = y + vy * tau + 0.5 * ay * tau * tau
        return (px, py, self.z), (vx + ax * tau, vy + ay * tau, 0.0), (ax, ay, 0.0)

    def setpoint(self, t: float) -> Setpoint:
        p, v, _ = self.at(t)
        if not self.feed_forward:
            return Setpoint(p)
        (*_, ax, ay), _ = self._sample(t + self.ff.lead)
        return Setpoint(p, v, self.ff.acceleration(self.gains, (ax, ay, 0.0), v))


def _path_controls(pred: np.ndarray, Ts: float) -> np.ndarray:
    """The ZOH accelerations between consecutive predicted states (n-1, 2)."""
    return np.diff(pred[:, 2:], axis=0) / Ts


def _feed_forward(sim: Simulation, airframe: Airframe | None) -> FeedForward:
    f = sim.feed_forward
    drag = 0.0
    if f.rotor_drag and airframe is not None:
        drag = (f.rotor_drag_per_speed if f.rotor_drag_per_speed is not None
                else rotor_drag_per_speed(airframe))
    return FeedForward(lead=f.lead, drag_per_speed=drag, d_term=f.d_term)


# ----------------------------------------------------------------------------- the vehicle
@dataclass(frozen=True)
class _Snapshot:
    """What the logs show of the vehicle at one planner sample."""

    z: float
    q: tuple[float, float, float, float]
    commands: list[float]  # rotor-speed commands in force (rad/s)
    speeds: list[float]  # rotor speeds (rad/s)
    saturated: bool

class _Vehicle:
    """The true vehicle: plant (+ controller) integrated over one planner step."""

    def __init__(self, sim: Simulation, problem: CoverageProblem, altitude: float,
                 airframe: Airframe | None) -> None:
        self.kind = sim.plant
        self.Ts = problem.sample_time
        s = problem.start
        if self.kind == "quadrotor":
            assert airframe is not None
            self.plant = Quadrotor(airframe)
            self.ctl = Px4Controller(airframe, sim.controller.to_gains(),
                                     sim.rates.to_loop_rates())
            self.dt = self.ctl.dt
            ratio = self.Ts / self.dt
            if abs(ratio - round(ratio)) > 1e-6:
                raise InputError(Problem("simulation", f"rate_hz ({sim.rates.rate_hz:g}) times "
                                         f"the sample time ({self.Ts:g} s) must be an integer",
                                         "simulation.rates.rate_hz"))
            self.substeps = int(round(ratio))
            x = self.plant.hover_state((float(s[0]), float(s[1]), altitude))
            x[3], x[4] = float(s[2]), float(s[3])
            self.x = x.tolist()
        else:
            self.dt = self.Ts
            self.substeps = 1
            self.A, self.B = double_integrator(self.Ts)
            self.x = [float(s[0]), float(s[1]), altitude, float(s[2]), float(s[3]), 0.0,
                      1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.n_motors = 0 if self.kind != "quadrotor" else self.plant.n
        self.sat_ticks = 0
        self.ticks = 0
        self.max_tilt = 0.0
        self.err_sq = 0.0
        self.err_max = 0.0
        self.err_n = 0
        self.z_err_sq = 0.0
        self.z_err_max = 0.0
        self.est_err_sq = 0.0  # |estimate - reference|: the controller's own view
        self.est_err_max = 0.0
        self.last_cmd = list(self.x[13:])  # at rest in hover: the hover speeds

    def snapshot(self) -> _Snapshot:
        x = self.x
        saturated = self.kind == "quadrotor" and self.ctl.status.saturated
        return _Snapshot(x[2], (x[6], x[7], x[8], x[9]), list(self.last_cmd), list(x[13:]),
                         saturated)

    def state4(self) -> np.ndarray:
        x = self.x
        return np.array([x[0], x[1], x[3], x[4]])

    def advance(self, t0: float, ref: _Reference, wind, nav, u_di: np.ndarray) -> None:
        """Fly from t0 to t0 + Ts."""
        if self.kind != "quadrotor":
            x = self.x
            # exact ZOH of (2.26), the same arithmetic as the plan's closed loop
            nxt = self.A @ np.array([x[0], x[1], x[3], x[4]]) + self.B @ np.asarray(u_di)
            x[0], x[1], x[3], x[4] = (float(v) for v in nxt)
            self._track(ref, t0 + self.Ts, nav)
            return
        dt = self.dt
        x = self.x
        for j in range(self.substeps):
            t = t0 + j * dt
            e = nav.at(t)
            est = list(x)
            for i in range(3):
                est[i] += e[i]
                est[3 + i] += e[3 + i]
            cmd = self.ctl.update(est, ref.setpoint(t))
            w = wind.at(t)
            x = self.plant.step_list(x, cmd, dt, w[0], w[1], w[2])
            self.ticks += 1
            if self.ctl.status.saturated:
                self.sat_ticks += 1
            qx, qy = x[7], x[8]
            tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
            self.max_tilt = max(self.max_tilt, tilt)
            self.x = x
            self._track(ref, t + dt, nav)
        self.last_cmd = cmd

    def _track(self, ref: _Reference, t: float, nav) -> None:
        """Accumulate the horizontal tracking error (true and estimated position against
        the reference) and the altitude error at ``t``."""
        p, _, _ = ref.at(t)
        x = self.x
        e = math.hypot(x[0] - p[0], x[1] - p[1])
        self.err_sq += e * e
        self.err_n += 1
        self.err_max = max(self.err_max, e)
        n = nav.at(t)
        e = math.hypot(x[0] + n[0] - p[0], x[1] + n[1] - p[1])
        self.est_err_sq += e * e
        self.est_err_max = max(self.est_err_max, e)
        dz = abs(x[2] - p[2])
        self.z_err_sq += dz * dz
        self.z_err_max = max(self.z_err_max, dz)


# ----------------------------------------------------------------------------- outputs
EXTRA_COLUMNS = ("est_x", "est_y", "est_vx", "est_vy", "ref_x", "ref_y", "ref_vx", "ref_vy",
                 "z", "roll_deg", "pitch_deg", "yaw_deg", "tilt_deg")


def _csv(rows: list[list[float]], n_motors: int) -> str:
    header = ["t", "x", "y", "vx", "vy", "ax", "ay", "coverage", *EXTRA_COLUMNS,
              *[f"motor_{i}_cmd" for i in range(n_motors)], "wind_x", "wind_y", "wind_z"]
    lines = [",".join(header)]
    lines += [",".join(repr(float(v)) for v in r) for r in rows]
    return "\n".join(lines) + "\n"


def _stamp(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


# ----------------------------------------------------------------------------- use case
def run_simulate(
    loaded: LoadedMission,
    outdir: str | Path,
    options: SimulateOptions | None = None,
    *,
    progress: Progress | None = None,
    planner: CoveragePlanner | None = None,
) -> SimulateRun:
    """Simulate ``loaded``'s mission and write the run folder ``outdir``.

    Raises ``InputError`` for bad options or a planner a_max the airframe cannot give
    (2.27), ``RunError`` when the planner fails (after saving what was flown).
    """
    options = options or SimulateOptions()
    mission = loaded.mission
    if getattr(mission, "target", None) is not None:
        # A mission with a target is a search-and-track run (thesis chapter 3).
        from uavmission.api.track import run_track_for_simulate

        return run_track_for_simulate(loaded, outdir, options, progress=progress)  # type: ignore[return-value]
    sim = simulation_settings(loaded, options)
    file = str(loaded.path)
    airframe = None
    available = None
    if sim.plant == "quadrotor":
        airframe = load_airframe(_airframe_source(sim.airframe, loaded.path),
                                 sim.airframe_overrides or None)
        available = check_acceleration_limit(file, float(mission.vehicle.max_accel), airframe,
                                             sim.max_vertical_accel)
    problem = coverage_problem(mission, duration=options.duration)
    settings = mission.planner.model_copy(update={"duration": problem.duration})
    out = Path(outdir)
    prepare_outdir(out)
    copy_mission(loaded, out)
    wall0 = time.perf_counter()

    K, Ts = problem.steps, problem.sample_time
    altitude = float(mission.vehicle.altitude)
    vehicle = _Vehicle(sim, problem, altitude, airframe)
    wind = make_wind(problem.duration + Ts, vehicle.dt, speed=sim.wind.speed,
                     direction_deg=sim.wind.direction_deg, turbulence=sim.wind.turbulence,
                     altitude=altitude, airspeed=problem.max_speed, w20=sim.wind.w20,
                     gusts=tuple(Gust(**g.model_dump()) for g in sim.wind.gusts),
                     seed=sim.seed)
    nav = make_gps_error(problem.duration + Ts, None, _gps_profile(sim), seed=sim.seed)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    guard = SafetyGuard(problem)
    ref = _Reference(altitude, Ts, _feed_forward(sim, airframe), sim.controller.to_gains())
    lead_steps = 2 + int(math.ceil(ref.ff.lead / Ts))  # samples the lead can reach
    start_view = _PlannerStart(problem)

    mcap_path = out / MCAP_NAME if options.record and RunRecorder is not None else None
    origin = None if mission.origin is None else (mission.origin.lat, mission.origin.lon,
                                                  mission.origin.alt)
    sim_dump = sim.model_dump(mode="json")
    rec = None
    solve_ms: list[float] = []
    failures = fallbacks = area_violations = 0
    nav_err: list[float] = []
    hold: np.ndarray | None = None  # stopping point held while the planner has failed
    hold_steps = 0
    rows: list[list[float]] = []
    states = np.zeros((K + 1, 4))
    coverage = np.zeros(K + 1)
    reason = "completed"
    failure: BaseException | None = None
    plan_traj = None
    k_done = 0
    stop: dict[str, BaseException | None] = {"stop": None}
    with _stop_requests(stop):
        try:
            if mcap_path is not None:
                rec = RunRecorder(mcap_path, mission_text=loaded.text, mission_name=mission.name,
                                  metadata={"planner": settings.kind, "mode": "simulate",
                                            "settings": json.dumps(sim_dump)},
                                  problem=problem, origin=origin, altitude=altitude,
                                  record_wall_time=options.timing)
            plan_obj = planner if planner is not None else make_planner(settings)
            plan_obj.reset(problem)
            if sim.command == "trajectory":
                plan_traj, nominal = _nominal_plan(problem, plan_obj, stop)
                # the solves that made the flown plan: its timing and failures are the run's
                solve_ms.extend(nominal.solve_ms)
                failures += nominal.failures
                fallbacks += nominal.fallbacks
            x4 = vehicle.state4()
            states[0] = x4
            grid.add(x4[:2])
            coverage[0] = grid.covered_mass  # H (2.20) of the normalised map, as plan
            res: StepResult | None = None
            slice_pred: np.ndarray | None = None
            slice_start = 0
            for k in range(K):
                t = k * Ts
                e = nav.at(t)
                est = np.array([x4[0] + e[0], x4[1] + e[1], x4[2] + e[3], x4[3] + e[4]])
                nav_err.append(math.hypot(e[0], e[1]))
                u_di = np.zeros(2)
                pred = None
                solved = False
                if sim.command == "trajectory":
                    assert plan_traj is not None
                    u_di = plan_traj.controls[k]
                    # the planned path from sample k, long enough for the feed-forward lead
                    ref.set_path(t, plan_traj.states[k: k + lead_steps],
                                 plan_traj.controls[k: k + lead_steps])
                    pred = plan_traj.states[k: k + settings.horizon + 1]
                elif sim.command == "setpoint" or (k - slice_start) % sim.slice_steps == 0 \
                        or slice_pred is None:
                    seen = start_view(est)
                    res = plan_obj.step(seen)
                    solved = True
                    u_di = np.asarray(res.control, dtype=float).reshape(-1)
                    if not res.success:
                        failures += 1
                        _event(rec, t, "warning", f"t={t:.2f} s: solver failed ({res.status})")
                    rejected = guard.check(seen, u_di) is not None
                    if rejected:
                        fallbacks += 1
                        u_di = guard.fallback(seen)
                        _event(rec, t, "warning", f"t={t:.2f} s: control rejected; braking")
                    solve_ms.append(1000.0 * float(res.solve_time_s))
                    pred = np.asarray(res.predicted, dtype=float)
                    slice_pred, slice_start = pred, k
                    if vehicle.kind == "quadrotor" and (rejected or not res.success):
                        # Like PX4's Hold failsafe: without a plan the autopilot brakes to
                        # rest and holds there, instead of drifting with the wind.
                        if hold is None:
                            states_b, controls_b = _braking_path(
                                est, Ts, problem.max_accel, available or problem.max_accel,
                                guard)
                            hold = states_b[-1, :2]
                            ref.set_path(t, states_b, controls_b)
                            _event(rec, t, "warning", f"t={t:.2f} s: no valid plan; braking to "
                                   f"hold at ({hold[0]:.2f}, {hold[1]:.2f}) until the planner "
                                   "recovers")
                        slice_pred = None  # waypoint-slice: solve again at the next step
                        hold_steps += 1
                    elif rejected:  # the double integrator brakes, as plan does
                        ref.set(t, seen[:2], seen[2:], u_di)
                        slice_pred = None
                    else:
                        hold = None
                        if sim.command == "setpoint":
                            # the control applied now, then the predicted path (for the lead)
                            ref.set_path(t, [seen, *pred[1:lead_steps]],
                                         [u_di, *_path_controls(pred[:lead_steps + 1], Ts)[1:]])
                        elif sim.waypoint_feed_forward:
                            # The slice as a timed trajectory: the ZOH path through the
                            # predicted waypoints (PX4 position + velocity + acceleration).
                            ref.set_path(t, pred[:-1], _path_controls(pred, Ts))
                else:
                    seen = start_view(est)
                    plan_obj.observe(seen)
                if sim.command == "waypoint-slice" and slice_pred is not None:
                    j = min(k - slice_start + 1, len(slice_pred) - 1)
                    prev, nxt = slice_pred[j - 1], slice_pred[j]
                    if not sim.waypoint_feed_forward:
                        # Position-only waypoint j, held for one Ts.
                        ref.set(t + Ts, nxt[:2], (0.0, 0.0), (0.0, 0.0), feed_forward=False)
                    if vehicle.kind != "quadrotor":  # the DI flies the predicted controls
                        u_di = (nxt[2:] - prev[2:]) / Ts
                if stop["stop"] is not None:  # a solver swallowed the interrupt
                    raise stop["stop"]
                snap = vehicle.snapshot()  # attitude, altitude, motors at t (for the logs)
                vehicle.advance(t, ref, wind, nav, u_di)
                x_new = vehicle.state4()
                why = guard.position_ok(x_new[:2])
                if why is not None:
                    if area_violations == 0:
                        _event(rec, t + Ts, "warning", f"t={t + Ts:.2f} s: the vehicle is "
                               f"{why} (first of the steps counted in area_violations)")
                    area_violations += 1
                grid.add(x_new[:2])
                states[k + 1] = x_new
                coverage[k + 1] = grid.covered_mass
                acc = (x_new[2:] - x4[2:]) / Ts
                rows.append(_row(t, x4, acc, coverage[k], est, ref, snap, wind))
                if rec is not None:
                    _log(rec, t, x4, acc, pred, snap, ref, wind, coverage[k],
                         res if solved else None, options.timing, grid)
                x4 = x_new
                k_done = k + 1
                if progress is not None:
                    progress(k + 1, K)
        except (KeyboardInterrupt, Terminated) as exc:
            reason = stop_reason(exc)
        except InputError:
            if rec is not None:
                rec.close(reason="bad input")
            raise
        except Exception as exc:
            reason = stop_reason(exc)
            failure = exc
        t_end = k_done * Ts
        e = nav.at(t_end)
        x4 = states[k_done]
        est = np.array([x4[0] + e[0], x4[1] + e[1], x4[2] + e[3], x4[3] + e[4]])
        rows.append(_row(t_end, x4, np.zeros(2), coverage[k_done], est, ref,
                         vehicle.snapshot(), wind))
        if rec is not None:
            with contextlib.suppress(Exception):
                rec.log_event(t_end, "info", f"coverage H(T) = {coverage[k_done]:.4f}")
                rec.log_remaining(t_end, grid.remaining(), force=True)
            rec.close(reason=reason)
        wall_s = time.perf_counter() - wall0

        n = k_done + 1
        traj = Trajectory(Ts * np.arange(n), states[:n], np.array([r[5:7] for r in rows]),
                          coverage[:n])
        summary = _summary(loaded, sim, problem, traj, vehicle, solve_ms, failures, fallbacks,
                           available, plan_traj, reason, wall_s, options.timing, out,
                           mcap_path)
        summary["area_violations"] = area_violations
        summary["hold_steps"] = hold_steps
        summary["planner_speed_clips"] = start_view.speed_clips
        summary["planner_area_clips"] = start_view.area_clips
        # The reference lives in the estimate's frame: tracking error includes this.
        summary["navigation_error_m"] = {
            "rms": math.sqrt(float(np.mean(np.square(nav_err)))) if nav_err else 0.0,
            "max": max(nav_err, default=0.0)}
        atomic_write_text(out / TRAJECTORY_NAME, _csv(rows, vehicle.n_motors))
        atomic_write_text(out / SUMMARY_NAME,
                          json.dumps(summary, indent=2, allow_nan=False) + "\n")
    if failure is not None:
        raise RunError(f"simulation failed after {k_done} of {K} steps: "
                       f"{type(failure).__name__}: {failure} (partial run saved in {out})"
                       ) from failure
    return SimulateRun(summary, out, interrupted=reason != "completed", stop_reason=reason)


class _PlannerStart:
    """Turns the estimate into a start the coverage MPC can plan from.

    The MPC's constraints (hard, thesis 2.5) assume its start is one of its own
    predictions; a real vehicle's estimate is not. Each case below makes every solve
    infeasible — the planner fails, the vehicle holds, and each failed solve costs a
    full IPOPT run — so the planner is handed the nearest start that is feasible, and
    each change is counted in the summary.  The controller still flies from the true
    estimate; only the plan starts from the adjusted state.

    - speed (``planner_speed_clips``): in strong wind or gusts the measured speed can
      exceed v_max, and ‖v_0‖ ≤ v_max is infeasible: above v_max the velocity is scaled
      to v_max (1 − 1e-6) (the margin keeps it feasible after rounding; speeds up to
      v_max are left alone — the MPC's own plans run at v_max (1 − 1e-9)).
    - area (``planner_area_clips``): a tracking lag of millimetres after a plan that
      brakes right at the edge, or the GPS error, can put the estimate outside the
      (convex) area or make it too fast toward an edge to stop inside: then the position
      is moved just inside the edge (0.1 mm), and a normal velocity v_n toward an edge
      at distance d is reduced to sqrt(2 a_max d) — but only when it is certainly
      infeasible, v_n²/(2 a_max) > d + a_max Ts²/8 (braking peaks between samples by at
      most a_max Ts²/8), so a state of the MPC's own plan is never changed.  A position
      inside a no-fly circle is pushed out radially.
    """

    MPC_MARGIN = 1e-6  # m: the MPC imposes its area this far inside (_mpc_nlp.AREA_MARGIN)
    AREA_MARGIN = 1e-4  # m: a moved start lands this far inside the MPC's bound

    def __init__(self, problem: CoverageProblem) -> None:
        self.v_max = float(problem.max_speed)
        self.a_max = float(problem.max_accel)
        self.Ts = float(problem.sample_time)
        self.halfplanes = None
        if problem.area is not None and is_convex(problem.area):
            normals, offsets = convex_halfplanes(problem.area)
            self.halfplanes = (normals, offsets - self.MPC_MARGIN)  # the MPC's bound
        self.circles = [tuple(map(float, c)) for c in problem.no_fly_circles]
        self.speed_clips = 0
        self.area_clips = 0

    def __call__(self, est: np.ndarray) -> np.ndarray:
        seen = np.array(est, dtype=float)
        speed = float(np.hypot(seen[2], seen[3]))
        if speed > self.v_max:
            seen[2:] *= self.v_max * (1.0 - 1e-6) / speed
            self.speed_clips += 1
        if self._into_area(seen):
            self.area_clips += 1
        return seen

    def _into_area(self, x: np.ndarray) -> bool:
        moved = False
        if self.halfplanes is not None:
            normals, bound = self.halfplanes
            if np.any(normals @ x[:2] > bound):  # outside what the MPC allows
                target = bound - self.AREA_MARGIN
                for _ in range(8):  # alternating projections onto the violated edges
                    excess = normals @ x[:2] - target
                    if np.all(excess <= 0.0):
                        break
                    k = int(np.argmax(excess))
                    x[:2] -= excess[k] * normals[k]
                moved = True
            a, tol = self.a_max, self.a_max * self.Ts**2 / 8.0
            for n, b in zip(normals, bound, strict=True):
                vn = float(n @ x[2:])
                d = max(float(b - n @ x[:2]), 0.0)
                if vn > 0.0 and vn * vn / (2.0 * a) > d + tol:
                    x[2:] -= (vn - math.sqrt(2.0 * a * (1.0 - 1e-6) * d)) * n
                    moved = True
        for cx, cy, r in self.circles:
            dx, dy = x[0] - cx, x[1] - cy
            dist = math.hypot(dx, dy)
            if dist < r + self.AREA_MARGIN and dist > 0.0:
                x[0] = cx + dx * (r + self.AREA_MARGIN) / dist
                x[1] = cy + dy * (r + self.AREA_MARGIN) / dist
                moved = True
        return moved


def _braking_path(state: np.ndarray, Ts: float, a_max: float, a_hard: float,
                  guard: SafetyGuard) -> tuple[np.ndarray, np.ndarray]:
    """PX4 Hold-like braking: the ZOH double-integrator path (2.29) from ``state`` to rest.

    Brakes along the velocity at the planner's a_max or, when that would stop outside
    the area or in a no-fly zone, at the gentlest of a few stronger decelerations up to
    ``a_hard`` (what the airframe can give, (2.27)) that stops inside; if none does (the
    vehicle is already out), at ``a_hard``.  A timed path rather than a bare hold point:
    the controller flies it with feed-forward instead of overshooting a position step.
    (Stronger braking than needed is worse, not safer: the harder the stop, the more
    the attitude loop's lag carries the vehicle past it.)
    Returns (states (n, 4), controls (n, 2)); the last row is at rest with zero control.
    """
    A, B = double_integrator(Ts)
    path: tuple[np.ndarray, np.ndarray] | None = None
    for a in np.linspace(a_max, max(a_hard, a_max), 9):
        x = np.asarray(state, dtype=float)
        states, controls = [x], []
        while float(np.hypot(x[2], x[3])) > 1e-9 and len(states) < 10_000:
            u = braking_control(x[2:], float(a), Ts)
            x = A @ x + B @ u
            states.append(x)
            controls.append(u)
        controls.append(np.zeros(2))
        path = (np.array(states), np.array(controls))
        if all(guard.position_ok(p[:2]) is None for p in states[1:]):
            break
    assert path is not None
    return path


def _event(rec: Any, t: float, level: str, message: str) -> None:
    if rec is not None:
        rec.log_event(t, level, message)


def _nominal_plan(problem: CoverageProblem, planner: CoveragePlanner,
                  stop: dict[str, BaseException | None]) -> tuple[Trajectory, LoopRows]:
    """The whole mission planned beforehand on the nominal model (plan's closed loop);
    also returns the loop's record (solve times, failures, fallbacks)."""
    K = problem.steps
    loop = LoopRows(problem, np.zeros((K + 1, 4)), np.zeros((K + 1, 2)), np.zeros(K + 1))
    loop.states[0] = problem.start
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, problem.radius)
    grid.add(problem.start[:2])
    loop.coverage[0] = grid.covered_mass
    def check(_done: int, _total: int) -> None:
        if stop["stop"] is not None:
            raise stop["stop"]

    run_closed_loop(problem, planner, grid, StepRecorder(None, 1.0), check, loop)
    traj = loop.trajectory()
    if len(traj) < K + 1:
        raise RunError("the nominal plan stopped early")
    return traj, loop


def _euler_deg(q: tuple) -> np.ndarray:
    return np.degrees(quat_to_euler(np.array(q)))


def _row(t, x4, acc, cov, est, ref: _Reference, snap: _Snapshot, wind) -> list[float]:
    p, v, _ = ref.at(t)
    tilt = math.degrees(float(tilt_angle(np.array(snap.q))))
    w = wind.at(t)
    return [t, *x4, *acc, cov, *est, p[0], p[1], v[0], v[1], snap.z, *_euler_deg(snap.q),
            tilt, *snap.commands, *w]


def _log(rec, t, x4, acc, pred, snap: _Snapshot, ref: _Reference, wind, cov,
         res: StepResult | None, timing: bool, grid: CoverageGrid) -> None:
    q, eul = snap.q, _euler_deg(snap.q)
    metrics = {
        "solve_time_ms": (1000.0 * float(res.solve_time_s)) if (res and timing) else None,
        "status": "observe" if res is None else str(res.status),
        "success": True if res is None else bool(res.success),
        "coverage": float(cov),
    }
    rec.log_step(t, x4, acc, pred, metrics, orientation=tuple(q),
                 altitude=snap.z if snap.commands else None)
    p, v, _ = ref.at(t)
    err = math.dist((x4[0], x4[1]), (p[0], p[1]))
    ts = _stamp(t)
    rec.log_message("/uav/attitude", t, "uavmission.Attitude", {
        "timestamp": ts, "q": list(q), "roll_deg": float(eul[0]), "pitch_deg": float(eul[1]),
        "yaw_deg": float(eul[2]), "tilt_deg": math.degrees(float(tilt_angle(np.array(q))))})
    rec.log_message("/uav/reference", t, "uavmission.Reference", {
        "timestamp": ts, "x": p[0], "y": p[1], "z": p[2], "vx": v[0], "vy": v[1],
        "error_m": err})
    rec.log_message("/uav/motors", t, "uavmission.Motors", {
        "timestamp": ts, "commands": [float(c) for c in snap.commands],
        "speeds": [float(c) for c in snap.speeds], "saturated": bool(snap.saturated)})
    w = wind.at(t)
    rec.log_message("/wind", t, "uavmission.Wind", {"timestamp": ts, "x": w[0], "y": w[1],
                                                    "z": w[2]})
    # Snapshots of the remaining map at most once per recorder period (computing one costs).
    last = getattr(rec, "_uav_last_remaining", None)
    if last is None or t - last >= rec.remaining_period - 1e-9:
        rec.log_remaining(t, grid.remaining())
        rec._uav_last_remaining = t


def _summary(loaded, sim: Simulation, problem: CoverageProblem, traj, vehicle: _Vehicle,
             solve_ms, failures, fallbacks, available, plan_traj, reason, wall_s, timing,
             out: Path, mcap_path) -> dict[str, Any]:
    rms = math.sqrt(vehicle.err_sq / vehicle.err_n) if vehicle.err_n else 0.0
    flown = float(traj.t[-1])
    summary: dict[str, Any] = {
        "mission": loaded.mission.name,
        "mission_file": str(loaded.path),
        "mode": "simulate",
        "planner": loaded.mission.planner.kind,
        "plant": sim.plant,
        "command": sim.command,
        "interrupted": reason != "completed",
        "stop_reason": reason,
        "simulation": sim.model_dump(mode="json"),
        "coverage_final": float(traj.coverage[-1]),
        **coverage_figures(traj, problem.duration),
        "tracking_error_m": {"rms": rms, "max": vehicle.err_max},  # horizontal
        # the same against the estimate: what the controller achieved in its own frame
        "control_error_m": {
            "rms": math.sqrt(vehicle.est_err_sq / vehicle.err_n) if vehicle.err_n else 0.0,
            "max": vehicle.est_err_max},
        "altitude_error_m": {
            "rms": math.sqrt(vehicle.z_err_sq / vehicle.err_n) if vehicle.err_n else 0.0,
            "max": vehicle.z_err_max},
        "max_tilt_deg": math.degrees(vehicle.max_tilt),
        "motor_saturation_fraction": (vehicle.sat_ticks / vehicle.ticks) if vehicle.ticks
        else 0.0,
        "solve_time_ms": quantiles(solve_ms) if timing else quantiles([]),
        "solver_failures": failures,
        "limit_fallbacks": fallbacks,
        "max_horizontal_accel_available": available,
        "inner_step_s": vehicle.dt,
        "steps": len(traj) - 1,
        "planned_steps": problem.steps,
        "t_end": flown,
        "wall_s": wall_s if timing else None,
        "real_time_factor": (flown / wall_s) if (timing and wall_s > 0) else None,
        "versions": package_versions(),
        # Names inside the run folder: where the folder is must not change its files.
        "files": {"trajectory": TRAJECTORY_NAME, "summary": SUMMARY_NAME,
                  "mission": "mission.yaml",
                  "mcap": None if mcap_path is None else Path(mcap_path).name},
    }
    if plan_traj is not None:
        summary["coverage_planned_final"] = float(plan_traj.coverage[-1])
    if sim.plant == "double-integrator" and (sim.wind.speed > 0 or sim.wind.turbulence != "none"
                                             or sim.wind.gusts):
        summary["notes"] = ["wind does not act on the double integrator (2.26); only the "
                            "navigation error does"]
    return json.loads(json.dumps(summary, default=json_default, allow_nan=True),
                      parse_constant=lambda c: None)


__all__ = ["COMMANDS", "PLANTS", "SimulateOptions", "SimulateRun", "check_acceleration_limit",
           "run_simulate", "simulation_settings"]
