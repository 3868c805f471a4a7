"""Contract tests: one test body run over every planner and every vehicle.

In the style of Stone Soup's ``updater/tests/test_kalman.py``: a fixture parametrised over
every implementation a registry holds (:data:`uavmission.planners.PLANNER_KINDS`,
:data:`uavmission.vehicles.VEHICLES`), so a planner or vehicle added to a registry is held
to the same promises without a new test.

Planners (:mod:`uavmission.planners.base`): ``step`` answers with a finite (2,) control and
an (n, 4) prediction starting at the given state; the first control keeps the next state
inside the mission's flight envelope; ``observe`` is accepted; a reset planner given the
same states answers the same.  A whole ``plan`` run with each of them keeps the invariants
every run must have, checked independently of the package: the double integrator's limits,
the area (matplotlib's point-in-polygon), and the coverage H_k (2.20) recomputed by brute
force over a fine grid.

Vehicles (:mod:`uavmission.vehicles.base`): built by their registry factory, each flies a
straight line at constant speed (no wind, no navigation error) and reports sane states,
snapshots and tracking figures; ``simulate`` with each vehicle and each command mode
writes as many CSV rows as ``/metrics`` messages (steps + 1), and a rerun with the same
seed writes the same trajectory.csv byte for byte.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from uavmission.api.mission import open_mission
from uavmission.api.plan import run_plan
from uavmission.api.problem import coverage_problem
from uavmission.api.simulate import SimulateOptions, run_simulate, simulation_settings
from uavmission.config.loader import LoadedMission
from uavmission.controllers.px4 import FeedForward, rotor_drag_per_speed
from uavmission.core.coverage import coverage_metric
from uavmission.disturbances.gps import make_gps_error
from uavmission.disturbances.wind import make_wind
from uavmission.planners import PLANNER_KINDS, make_planner
from uavmission.planners.base import CoveragePlanner, CoverageProblem, StepResult
from uavmission.plants.airframe import load_mission_airframe
from uavmission.recording.reader import read_run
from uavmission.runner.pilots import COMMANDS
from uavmission.vehicles import VEHICLES, Reference

REPO = Path(__file__).resolve().parents[1]
COVERAGE_MISSION = REPO / "missions" / "coverage-example-1.yaml"  # 12 m box, r = 1 m
FLIGHT_MISSION = REPO / "missions" / "gazebo-experiment-1.yaml"  # 8 m box, N = 20
PLAN_DURATION = 3.0  # s: 30 steps, enough for the MPC's horizon (15) twice over
SIM_DURATION = 2.0  # s: the shortest the flight mission allows (its horizon spans 2 s)
SIM_SEED = 5

# States inside example 1's 12 m box from which every planner's first control must keep
# the next state allowed: the start at rest, moving toward the map's peak, moving away
# from it, and near a corner heading into it slowly enough to stop before the edge
# (v² / (2 a_max) = 0.25 m < 0.5 m).
PLANNER_STATES = (
    (1.0, 1.0, 0.0, 0.0),
    (6.0, 6.0, 1.0, 0.5),
    (3.0, 9.0, -2.0, 2.0),
    (10.0, 2.0, 2.5, -1.0),
    (0.5, 0.5, -1.0, -1.0),
)
# What each planner is asked, in order: two solves, a slice flown between solves (thesis
# 2.6.6: positions only observed), then the other solves.
PLANNER_CALLS = (
    ("step", PLANNER_STATES[0]),
    ("step", PLANNER_STATES[1]),
    ("observe", (6.1, 6.05, 1.0, 0.5)),
    ("observe", (6.2, 6.1, 1.0, 0.5)),
    *(("step", s) for s in PLANNER_STATES[2:]),
)

# The figures a vehicle's TrackingStats gives the simulate summary.
FIGURE_KEYS = {"tracking_error_m", "control_error_m", "altitude_error_m", "max_tilt_deg",
               "motor_saturation_fraction"}

# Straight line flown by the vehicles: from the mission's start at constant velocity.
LINE_VELOCITY = (1.0, 0.5)  # m/s, below the mission's v_max = 2 m/s
LINE_DURATION = 4.0  # s
# The quadrotor flies the line through its PX4-like cascade: measured on this line (started
# at the line's velocity, level, in hover), the largest horizontal error at the planner
# samples was 0.026 m and the largest altitude error 0.0034 m; the bounds leave about 2x.
QUAD_LINE_TOL_M = 0.05
QUAD_ALTITUDE_TOL_M = 0.01

# Brute-force coverage: the midpoint rule on cells of this size over the union of discs
# (converged: 0.004 m cells change it by < 2.2e-4).  The run's metric grid has r/10 = 0.1 m
# cells, counted whole when their centre is in a disc; its lattice error on these 3 s runs
# was at most 2.0e-3 (greedy, whose footprints overlap most; shifting that grid by a few
# cm moves its H(T) by as much), so the tolerance leaves about 2.5x.
BRUTE_CELL_M = 0.01
BRUTE_TOL = 5e-3


# ----------------------------------------------------------------------------- helpers
def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    return rows[0], np.array([[float(v) for v in row] for row in rows[1:]])


def _column(header: list[str], data: np.ndarray, name: str) -> np.ndarray:
    return data[:, header.index(name)]


def _inside_convex(vertices: np.ndarray, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Points on the inner side of every edge of a counter-clockwise convex polygon (the
    cross product of edge and point), boundary included within ``tol`` metres."""
    a = np.asarray(vertices, dtype=float)
    b = np.roll(a, -1, axis=0)
    edge = b - a
    length = np.hypot(edge[:, 0], edge[:, 1])
    rel = points[:, None, :] - a[None, :, :]
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    return np.all(cross / length >= -tol, axis=1)


def _brute_force_coverage(problem: CoverageProblem, positions: np.ndarray) -> float:
    """Mass of the map (2.1) over the union of the footprints (2.3), by the midpoint rule
    on a fine grid over the footprints' bounding box (scipy's normal pdf, no package
    code)."""
    r = problem.radius
    lo = positions.min(axis=0) - r
    hi = positions.max(axis=0) + r
    xs = np.arange(lo[0] + BRUTE_CELL_M / 2, hi[0], BRUTE_CELL_M)
    ys = np.arange(lo[1] + BRUTE_CELL_M / 2, hi[1], BRUTE_CELL_M)
    X, Y = np.meshgrid(xs, ys)
    inside = np.zeros(X.shape, dtype=bool)
    for px, py in positions:
        inside |= (X - px) ** 2 + (Y - py) ** 2 < r * r
    pts = np.column_stack([X[inside], Y[inside]])
    mix = problem.mixture
    density = np.zeros(len(pts))
    for w, mu, cov in zip(mix.weights, mix.means, mix.covs, strict=True):
        density += w * multivariate_normal(mu, cov).pdf(pts)
    return float(density.sum() * BRUTE_CELL_M**2)


def _result_arrays(res: StepResult) -> tuple[np.ndarray, np.ndarray]:
    return (np.asarray(res.control, dtype=float).copy(),
            np.asarray(res.predicted, dtype=float).copy())


# ----------------------------------------------------------------------------- planners
@dataclass
class PlannerCase:
    """One planner kind, built by the registry for a short example-1 mission."""

    kind: str
    loaded: LoadedMission
    problem: CoverageProblem
    planner: CoveragePlanner


@pytest.fixture(scope="module")
def coverage_loaded() -> LoadedMission:
    return open_mission(COVERAGE_MISSION)


@pytest.fixture(scope="module", params=PLANNER_KINDS)
def planner_case(request: pytest.FixtureRequest, coverage_loaded: LoadedMission
                 ) -> PlannerCase:
    kind = request.param
    mission = coverage_loaded.mission
    problem = coverage_problem(mission, duration=PLAN_DURATION)
    settings = mission.planner.model_copy(update={"kind": kind, "duration": PLAN_DURATION})
    return PlannerCase(kind, coverage_loaded, problem, make_planner(settings))


def test_every_planner_kind_is_built_by_the_registry(planner_case: PlannerCase) -> None:
    assert planner_case.planner.name.split()[0] == planner_case.kind


@dataclass
class Answer:
    """One call of the planner sequence: ``step`` (with its result) or ``observe``."""

    call: str
    state: np.ndarray
    result: Any


def _ask(planner: CoveragePlanner, problem: CoverageProblem) -> list[Answer]:
    """Reset, then the calls of :data:`PLANNER_CALLS` in order."""
    planner.reset(problem)
    out = []
    for call, state in PLANNER_CALLS:
        x = np.array(state, dtype=float)
        if call == "step":
            res = planner.step(x.copy())
            out.append(Answer(call, x, (res, *_result_arrays(res))))
        else:
            out.append(Answer(call, x, planner.observe(x.copy())))
    return out


@pytest.fixture(scope="module")
def answers(planner_case: PlannerCase) -> list[Answer]:
    return _ask(planner_case.planner, planner_case.problem)


def test_step_answers_within_the_envelope(planner_case: PlannerCase, answers: list[Answer]
                                          ) -> None:
    env = planner_case.problem.envelope
    steps = [a for a in answers if a.call == "step"]
    assert len(steps) == len(PLANNER_STATES)
    for a in steps:
        res, u, pred = a.result
        assert isinstance(res, StepResult)
        assert u.shape == (2,) and np.all(np.isfinite(u)), (a.state, u)
        assert pred.ndim == 2 and pred.shape[1] == 4 and pred.shape[0] >= 2, pred.shape
        assert np.all(np.isfinite(pred))
        np.testing.assert_allclose(pred[0], a.state, rtol=0, atol=1e-12)
        assert env.check(a.state, u) is None, (a.state, u, env.check(a.state, u))
        assert isinstance(res.success, bool) and isinstance(res.status, str)
        assert res.solve_time_s >= 0.0


def test_observe_is_accepted_between_steps(answers: list[Answer]) -> None:
    observed = [a for a in answers if a.call == "observe"]
    assert observed and all(a.result is None for a in observed)
    # the steps after them answered (checked above); the sequence went on to the end
    assert answers[-1].call == "step"


def test_a_reset_planner_answers_the_same_calls_the_same(planner_case: PlannerCase,
                                                         answers: list[Answer]) -> None:
    again = _ask(planner_case.planner, planner_case.problem)
    for first, second in zip(answers, again, strict=True):
        if first.call == "step":
            np.testing.assert_array_equal(first.result[1], second.result[1])
            np.testing.assert_array_equal(first.result[2], second.result[2])


def test_a_plan_run_keeps_every_invariant(planner_case: PlannerCase, tmp_path: Path) -> None:
    problem = planner_case.problem
    out = tmp_path / "run"
    run = run_plan(planner_case.loaded, out, planner_kind=planner_case.kind,
                   duration=PLAN_DURATION, record=False, planner=planner_case.planner)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "completed" and run.stop_reason == "completed"
    assert summary["steps"] == problem.steps
    header, data = _read_csv(out / "trajectory.csv")
    assert len(data) == summary["steps"] + 1

    t = _column(header, data, "t")
    np.testing.assert_allclose(t, problem.sample_time * np.arange(len(data)), atol=1e-9)
    u = np.column_stack([_column(header, data, "ax"), _column(header, data, "ay")])
    v = np.column_stack([_column(header, data, "vx"), _column(header, data, "vy")])
    p = np.column_stack([_column(header, data, "x"), _column(header, data, "y")])
    assert np.max(np.hypot(*u.T)) <= problem.max_accel * (1 + 1e-9)
    assert np.max(np.hypot(*v.T)) <= problem.max_speed * (1 + 1e-9)
    # the double integrator (2.29), integrated here: each row follows from the previous
    Ts = problem.sample_time
    np.testing.assert_allclose(p[1:], p[:-1] + Ts * v[:-1] + 0.5 * Ts**2 * u[:-1], atol=1e-9)
    np.testing.assert_allclose(v[1:], v[:-1] + Ts * u[:-1], atol=1e-9)
    # every position inside the (convex, counter-clockwise) area, boundary included
    inside = _inside_convex(problem.area, p, tol=1e-9)
    assert np.all(inside), p[~inside]

    H = _column(header, data, "coverage")
    assert np.all(np.diff(H) >= 0.0) and H[0] >= 0.0 and H[-1] <= 1.0
    # the metric's own grid, fresh: the loop's incremental bookkeeping is the same sum
    again = coverage_metric(problem.mixture, p, problem.radius, problem.cell_size,
                            problem.bounds)
    np.testing.assert_allclose(H, again, rtol=0, atol=1e-12)
    assert summary["coverage_final"] == pytest.approx(H[-1], abs=1e-12)
    # independent of the package: the map's mass over the union of discs, by brute force
    for k in (len(p) // 3, len(p) - 1):
        brute = _brute_force_coverage(problem, p[: k + 1])
        assert abs(H[k] - brute) <= BRUTE_TOL, k


# ----------------------------------------------------------------------------- vehicles
@pytest.fixture(scope="module")
def flight_loaded() -> LoadedMission:
    return open_mission(FLIGHT_MISSION)


@pytest.fixture(scope="module", params=list(VEHICLES))
def plant(request: pytest.FixtureRequest) -> str:
    return request.param


def _calm_vehicle(loaded: LoadedMission, plant: str, start: np.ndarray, duration: float
                  ) -> tuple[Any, Any]:
    """The registry's vehicle for ``plant`` in zero wind with no navigation error, built
    as ``simulate`` builds it, and its settings."""
    sim = simulation_settings(loaded, SimulateOptions(plant=plant, gps="none",
                                                      wind_speed=0.0, turbulence="none"))
    mission = loaded.mission
    Ts = float(mission.planner.sample_time)
    nav = make_gps_error(duration + Ts, None, "none", seed=0)
    vehicle = VEHICLES[plant](sim, start, Ts, float(mission.vehicle.altitude),
                              navigation=nav, mission_path=Path(loaded.path),
                              max_accel=float(mission.vehicle.max_accel))
    vehicle.wind = make_wind(duration + Ts, vehicle.dt, speed=0.0, turbulence="none",
                             altitude=float(mission.vehicle.altitude))
    return vehicle, sim


def _mission_feed_forward(sim: Any, loaded: LoadedMission) -> FeedForward:
    """The feed-forward the mission's ``simulation.feed_forward`` asks for, as ``simulate``
    sends it (rotor drag of the mission's airframe)."""
    f = sim.feed_forward
    drag = 0.0
    if f.rotor_drag:
        drag = (f.rotor_drag_per_speed if f.rotor_drag_per_speed is not None
                else rotor_drag_per_speed(load_mission_airframe(sim, Path(loaded.path))))
    return FeedForward(lead=f.lead, drag_per_speed=drag, d_term=f.d_term)


def test_a_vehicle_flies_a_straight_line(plant: str, flight_loaded: LoadedMission) -> None:
    mission = flight_loaded.mission
    Ts = float(mission.planner.sample_time)
    altitude = float(mission.vehicle.altitude)
    line = np.array([*mission.start_state()[:2], *LINE_VELOCITY])
    vehicle, sim = _calm_vehicle(flight_loaded, plant, line, LINE_DURATION)
    assert vehicle.kind == plant
    ref = Reference(altitude, Ts, _mission_feed_forward(sim, flight_loaded),
                    sim.controller.to_gains())
    ref.set_path(0.0, [line], [(0.0, 0.0)])  # one sample, extrapolated: a straight line

    x0 = vehicle.state4()
    assert x0.shape == (4,)
    np.testing.assert_allclose(x0, line, atol=1e-12)
    errors = []
    for k in range(int(round(LINE_DURATION / Ts))):
        t = k * Ts
        _, _, accel = ref.at(t)
        vehicle.advance(t, ref, np.array(accel[:2]))  # the reference's own acceleration
        x = vehicle.state4()
        assert x.shape == (4,) and np.all(np.isfinite(x))
        expect = line[:2] + np.array(LINE_VELOCITY) * (t + Ts)  # independent of Reference
        errors.append(float(np.hypot(*(x[:2] - expect))))
        snap = vehicle.snapshot()
        assert math.isclose(float(np.linalg.norm(snap.q)), 1.0, abs_tol=1e-9), snap.q
        assert len(snap.commands) == len(snap.speeds) == vehicle.n_motors
        assert all(math.isfinite(w) and w > 0 for w in snap.speeds)
        assert isinstance(snap.saturated, bool)
        if vehicle.ideal:
            assert snap.z == altitude
            np.testing.assert_allclose(x[2:], LINE_VELOCITY, rtol=0, atol=1e-12)
        else:
            assert abs(snap.z - altitude) <= QUAD_ALTITUDE_TOL_M, (t, snap.z)

    figures = vehicle.stats.figures()
    assert set(figures) == FIGURE_KEYS
    track = figures["tracking_error_m"]
    assert 0.0 <= track["rms"] <= track["max"] + 1e-15
    assert 0.0 <= figures["motor_saturation_fraction"] <= 1.0
    if vehicle.ideal:
        # the double integrator applies the reference's acceleration exactly
        assert max(errors) <= 1e-9
        assert track["max"] <= 1e-9 and figures["max_tilt_deg"] == 0.0
    else:
        assert max(errors) <= QUAD_LINE_TOL_M, np.round(errors, 4)
        # the stats sample every controller step, these only every planner step
        assert max(errors) - 1e-9 <= track["max"] <= QUAD_LINE_TOL_M
        assert figures["altitude_error_m"]["max"] <= QUAD_ALTITUDE_TOL_M
        assert 0.0 < figures["max_tilt_deg"] < 10.0  # rotor drag needs some tilt


@pytest.fixture(scope="module")
def greedy_flight(tmp_path_factory: pytest.TempPathFactory) -> LoadedMission:
    """The flight mission with the greedy planner: these runs are about the vehicles and
    the command modes (the planners have their contract above), and the greedy planner
    costs no NLP build per run."""
    text = FLIGHT_MISSION.read_text(encoding="utf-8")
    assert text.count("kind: mpc") == 1
    path = tmp_path_factory.mktemp("mission") / FLIGHT_MISSION.name
    path.write_text(text.replace("kind: mpc", "kind: greedy"), encoding="utf-8")
    return open_mission(path)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory, greedy_flight: LoadedMission
              ) -> Callable[[str, str], tuple[Path, dict[str, Any]]]:
    """``simulated(plant, command)``: one recorded run folder per pair, made once."""
    root = tmp_path_factory.mktemp("simulate")
    cache: dict[tuple[str, str], tuple[Path, dict[str, Any]]] = {}

    def get(plant: str, command: str) -> tuple[Path, dict[str, Any]]:
        if (plant, command) not in cache:
            out = root / f"{plant}-{command}"
            run = run_simulate(greedy_flight, out, _sim_options(plant, command, record=True))
            cache[plant, command] = (out, run.summary)
        return cache[plant, command]

    return get


def _sim_options(plant: str, command: str, *, record: bool) -> SimulateOptions:
    # GPS error and turbulence on, so that the seed matters to what is flown
    return SimulateOptions(plant=plant, command=command, duration=SIM_DURATION,
                           timing=False, record=record, gps="gps", turbulence="light",
                           wind_speed=1.0, seed=SIM_SEED)


@pytest.mark.parametrize("command", COMMANDS)
def test_simulate_rows_steps_and_metrics_agree(plant: str, command: str, simulated) -> None:
    out, summary = simulated(plant, command)
    assert summary["status"] == "completed"
    assert summary["plant"] == plant and summary["command"] == command
    assert summary["planner"] == "greedy"
    steps = summary["steps"]
    assert steps == round(SIM_DURATION / 0.1)
    _, data = _read_csv(out / "trajectory.csv")
    metrics = read_run(out / "run.mcap").message_counts().get("/metrics", 0)
    assert len(data) == steps + 1 == metrics
    assert set(summary) >= FIGURE_KEYS
    on_disk = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert {k: on_disk[k] for k in FIGURE_KEYS} == {k: summary[k] for k in FIGURE_KEYS}


def test_simulate_with_the_same_seed_writes_the_same_trajectory(
        plant: str, simulated, greedy_flight: LoadedMission, tmp_path: Path) -> None:
    first, _ = simulated(plant, "setpoint")
    again = tmp_path / "again"
    run_simulate(greedy_flight, again, _sim_options(plant, "setpoint", record=False))
    assert (again / "trajectory.csv").read_bytes() == (first / "trajectory.csv").read_bytes()
