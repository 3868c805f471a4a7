"""`simulate` use case: (2.27) check, outputs, determinism, closed-loop tracking."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from uavmission.api.mission import open_mission
from uavmission.api.simulate import SimulateOptions, run_simulate
from uavmission.config.simulation import FeedForwardSettings, Simulation
from uavmission.core.discretise import double_integrator
from uavmission.errors import InputError
from uavmission.planners.base import StepResult
from uavmission.planners.lawnmower import LawnmowerPlanner
from uavmission.plants.airframe import load_airframe, max_horizontal_accel

MISSION = Path(__file__).resolve().parents[2] / "missions" / "gazebo-experiment-1.yaml"


@pytest.fixture(scope="module")
def loaded():
    return open_mission(MISSION)


def _with_accel(loaded, a_max):
    vehicle = loaded.mission.vehicle.model_copy(update={"max_accel": a_max})
    return dataclasses.replace(loaded, mission=loaded.mission.model_copy(
        update={"vehicle": vehicle}))


def test_planner_accel_above_2_27_is_an_input_error(loaded, tmp_path):
    available = max_horizontal_accel(load_airframe("iris"), 4.0)
    too_much = _with_accel(loaded, round(available + 0.5, 1))
    with pytest.raises(InputError) as exc:
        run_simulate(too_much, tmp_path / "out", SimulateOptions(plant="quadrotor"))
    (problem,) = exc.value.problems
    assert problem.path == "vehicle.max_accel"
    assert f"{available + 0.5:.1f}" in problem.message and f"{available:.3g}" in problem.message
    assert not (tmp_path / "out").exists()
    # the double integrator has no such limit
    run_simulate(too_much, tmp_path / "di", SimulateOptions(plant="double-integrator",
                                                            duration=3.0, record=False),
                 planner=LawnmowerPlanner(20))


def test_bad_option_values_name_the_option(loaded, tmp_path):
    with pytest.raises(InputError) as exc:
        run_simulate(loaded, tmp_path, SimulateOptions(plant="boat", gps="galileo"))
    assert {p.path for p in exc.value.problems} == {"--plant", "--gps"}


def _read(outdir: Path):
    with open(outdir / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return rows, json.loads((outdir / "summary.json").read_text())


def test_same_seed_gives_identical_files_and_the_log_has_the_topics(loaded, tmp_path):
    opts = SimulateOptions(plant="quadrotor", command="setpoint", wind_speed=3.0,
                           wind_direction=200.0, turbulence="light", gps="gps", seed=4,
                           duration=3.0, timing=False)
    files = ("trajectory.csv", "summary.json", "run.mcap", "mission.yaml")
    # the same command twice, into the same folder and into another one elsewhere
    runs = [tmp_path / "a", tmp_path / "a", tmp_path / "deeper" / "b"]
    first = None
    for out in runs:
        run_simulate(loaded, out, opts, planner=LawnmowerPlanner(20))
        now = {f: (out / f).read_bytes() for f in files}
        if first is not None:
            for f in files:
                assert now[f] == first[f], f
        first = now
    run_simulate(loaded, tmp_path / "c", dataclasses.replace(opts, seed=5),
                 planner=LawnmowerPlanner(20))
    assert (tmp_path / "c" / "trajectory.csv").read_bytes() != (
        runs[0] / "trajectory.csv").read_bytes()
    # with timing on only wall-clock figures may differ: the flown path may not
    run_simulate(loaded, tmp_path / "d", dataclasses.replace(opts, timing=True),
                 planner=LawnmowerPlanner(20))
    assert (tmp_path / "d" / "trajectory.csv").read_bytes() == first["trajectory.csv"]

    rows, summary = _read(runs[0])
    assert rows[0][:8] == ["t", "x", "y", "vx", "vy", "ax", "ay", "coverage"]
    assert {"est_x", "ref_x", "roll_deg", "motor_0_cmd", "wind_x"} <= set(rows[0])
    assert len(rows) == 1 + 31
    # the estimate differs from the truth by the GPS error
    est = [float(r[rows[0].index("est_x")]) - float(r[1]) for r in rows[1:]]
    assert max(abs(e) for e in est) > 0.01
    for key in ("coverage_final", "coverage_at", "tracking_error_m", "max_tilt_deg",
                "motor_saturation_fraction", "solve_time_ms", "solver_failures", "wall_s",
                "real_time_factor"):
        assert key in summary
    assert summary["wall_s"] is None  # timing off

    from uavmission.recording.reader import read_run
    counts = read_run(runs[0]).message_counts()
    # 30 steps and the closing row: as many as the CSV's rows
    for topic in ("/uav/attitude", "/uav/reference", "/uav/motors", "/wind", "/metrics"):
        assert counts.get(topic) == 31, topic


def test_double_integrator_flying_the_plan_reproduces_it(loaded, tmp_path):
    run = run_simulate(loaded, tmp_path, SimulateOptions(plant="double-integrator",
                                                         command="trajectory", duration=5.0,
                                                         record=False),
                       planner=LawnmowerPlanner(20))
    s = run.summary
    assert s["coverage_final"] == pytest.approx(s["coverage_planned_final"], abs=1e-12)
    assert s["tracking_error_m"]["max"] < 1e-9


def test_quadrotor_tracks_the_planned_lawnmower(loaded, tmp_path):
    """PX4-like loop on the Iris (rotor drag on) flying a 2 m/s lawnmower plan with its
    corners: RMS position error ≤ 0.15 m and about the planned coverage."""
    sim = Simulation(command="trajectory")
    run = run_simulate(loaded, tmp_path, SimulateOptions(simulation=sim, duration=20.0,
                                                         record=False),
                       planner=LawnmowerPlanner(20))
    s = run.summary
    assert s["tracking_error_m"]["rms"] <= 0.15
    assert s["coverage_final"] == pytest.approx(s["coverage_planned_final"], rel=0.05)
    assert 5.0 < s["max_tilt_deg"] < 30.0
    assert s["solve_time_ms"]["median"] is not None  # the plan's solves are the run's


# ------------------------------------------------------------------ flying an MPC plan
class ReplayPlanner:
    """Replays a plan's controls step by step (an MPC plan computed once per module)."""

    name = "replay"

    def __init__(self, states: np.ndarray, controls: np.ndarray, horizon: int = 20) -> None:
        self.states, self.controls, self.N = states, controls, horizon

    def reset(self, problem):
        self.k = 0
        self.A, self.B = double_integrator(problem.sample_time)

    def observe(self, state):
        self.k += 1

    def step(self, state):
        u = self.controls[min(self.k, len(self.controls) - 1)]
        pred = [np.asarray(state, dtype=float)]
        for j in range(self.N):  # the DI rollout of the remaining planned controls
            uj = self.controls[min(self.k + j, len(self.controls) - 1)]
            pred.append(self.A @ pred[-1] + self.B @ uj)
        self.k += 1
        return StepResult(np.array(u, dtype=float), np.array(pred))


MPC_SECONDS = 6.0


@pytest.fixture(scope="module")
def mpc_plan(loaded, tmp_path_factory):
    """The MPC's own closed-loop plan (``plan``) of the first seconds of the mission."""
    from uavmission.api.plan import run_plan

    out = tmp_path_factory.mktemp("mpc")
    run = run_plan(loaded, out, duration=MPC_SECONDS, record=False)
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, usecols=range(8))
    return run.summary, data[:, 1:5], data[:, 5:7], data[:, 7]


def test_double_integrator_flies_the_mpc_plan_and_reports_plans_coverage(loaded, tmp_path,
                                                                         mpc_plan):
    """Coverage is H_k (2.20) on the same map as ``plan``: replaying the MPC's controls
    on the ideal plant gives plan's coverage, step for step."""
    summary, states, controls, coverage = mpc_plan
    run = run_simulate(loaded, tmp_path, SimulateOptions(
        plant="double-integrator", command="setpoint", duration=MPC_SECONDS, record=False),
        planner=ReplayPlanner(states, controls))
    rows, s = _read(tmp_path)
    flown = np.array([[float(v) for v in r[1:5]] for r in rows[1:]])
    assert np.allclose(flown, states, atol=1e-9)
    sim_cov = np.array([float(r[7]) for r in rows[1:]])
    assert np.allclose(sim_cov, coverage, rtol=1e-9, atol=1e-12)
    assert s["coverage_final"] == pytest.approx(summary["coverage_final"], rel=1e-9)
    assert s["coverage_at"] == pytest.approx(summary["coverage_at"], rel=1e-9)
    assert run.summary["tracking_error_m"]["max"] < 1e-9
    # the MPC's own states are always starts it can plan from: none is adjusted
    assert s["planner_speed_clips"] == 0 and s["planner_area_clips"] == 0


def test_quadrotor_tracks_the_mpc_plan_within_15_cm(loaded, tmp_path, mpc_plan):
    """Issue check: in closed loop with the PX4-like controller (PX4 default gains, Iris
    with rotor drag) and no disturbances, the MPC's setpoints at 2 m/s are tracked with
    RMS position error ≤ 0.15 m, and the flown coverage is within 5% of the planned."""
    summary, states, controls, _ = mpc_plan
    assert np.max(np.hypot(*states[:, 2:].T)) == pytest.approx(2.0, abs=0.01)  # at 2 m/s
    run = run_simulate(loaded, tmp_path / "ff", SimulateOptions(
        plant="quadrotor", command="trajectory", gps="none", duration=MPC_SECONDS,
        record=False), planner=ReplayPlanner(states, controls))
    s = run.summary
    assert s["coverage_planned_final"] == pytest.approx(summary["coverage_final"], rel=1e-9)
    assert s["tracking_error_m"]["rms"] <= 0.15
    assert s["control_error_m"] == s["tracking_error_m"]  # no GPS error: the same thing
    assert s["coverage_final"] == pytest.approx(summary["coverage_final"], rel=0.05)
    # PX4's plain pos+vel+acc setpoint (no feed-forward compensation) does not get there:
    # the D term and the rotor drag eat part of the planned acceleration
    off = Simulation(command="trajectory", feed_forward=FeedForwardSettings(
        rotor_drag=False, d_term=False, lead=0.0))
    plain = run_simulate(loaded, tmp_path / "plain", SimulateOptions(
        simulation=off, duration=MPC_SECONDS, record=False),
        planner=ReplayPlanner(states, controls))
    assert plain.summary["tracking_error_m"]["rms"] > 0.15


def test_planner_never_sees_a_speed_above_v_max(loaded, tmp_path):
    """Strong wind pushes the vehicle above v_max; the planner (whose ‖v_0‖ ≤ v_max would be
    infeasible) is handed the estimate with its speed clipped, and the clips are counted."""
    seen = []

    class Recording(LawnmowerPlanner):
        def step(self, state):
            seen.append(np.array(state))
            return super().step(state)

        def observe(self, state):
            seen.append(np.array(state))
            super().observe(state)

    run = run_simulate(loaded, tmp_path, SimulateOptions(
        plant="quadrotor", command="waypoint-slice", wind_speed=8.0, wind_direction=270.0,
        duration=4.0, record=False), planner=Recording(20))
    rows, s = _read(tmp_path)
    col = rows[0].index
    v_max = loaded.mission.vehicle.max_speed
    est_speed = [np.hypot(float(r[col("est_vx")]), float(r[col("est_vy")])) for r in rows[1:-1]]
    over = sum(v > v_max for v in est_speed)
    assert over >= 3  # the gust really pushed it over the limit
    assert s["planner_speed_clips"] == over == run.summary["planner_speed_clips"]
    assert max(np.hypot(x[2], x[3]) for x in seen) <= v_max
    # positions are handed over unchanged
    assert [tuple(x[:2]) for x in seen] == [(float(r[col("est_x")]), float(r[col("est_y")]))
                                            for r in rows[1:-1]]


# ----------------------------------------------------------------------------- CLI
def _lawnmower_mission(tmp_path: Path) -> Path:
    text = MISSION.read_text().replace("kind: mpc", "kind: lawnmower")
    path = tmp_path / "lawn.yaml"
    path.write_text(text)
    return path


def test_cli_runs_and_prints_the_figures(tmp_path):
    from typer.testing import CliRunner

    from uavmission.cli import app

    mission = _lawnmower_mission(tmp_path)
    result = CliRunner().invoke(app, ["simulate", str(mission), "-o", str(tmp_path / "q"),
                                      "--plant", "quadrotor", "--command", "waypoint-slice",
                                      "--wind", "3@90", "--gps", "rtk", "--seed", "1",
                                      "--duration", "3"])
    assert result.exit_code == 0, result.output
    assert "horizontal tracking error rms / max" in result.output
    assert "coverage H(T = 3 s)" in result.output
    summary = json.loads((tmp_path / "q" / "summary.json").read_text())
    assert summary["simulation"]["wind"]["speed"] == 3.0
    assert summary["simulation"]["wind"]["direction_deg"] == 90.0
    assert summary["command"] == "waypoint-slice" and summary["steps"] == 30


@pytest.mark.parametrize("args, option", [
    (["--wind", "fast"], "--wind"),
    (["--turbulence", "extreme"], "--turbulence"),
    (["--duration", "-1"], "--duration"),
])
def test_cli_bad_options_exit_2_naming_the_option(tmp_path, args, option):
    from typer.testing import CliRunner

    from uavmission.cli import app

    mission = _lawnmower_mission(tmp_path)
    result = CliRunner().invoke(app, ["simulate", str(mission), "-o", str(tmp_path / "x"),
                                      *args])
    assert result.exit_code == 2, result.output
    assert option in result.output and "Traceback" not in result.output


def test_sigterm_swallowed_by_a_solver_still_stops_and_saves(loaded, tmp_path):
    """CasADi turns an exception raised in a signal handler into a failed solve; the run
    must stop anyway and save what was flown."""
    import contextlib
    import signal

    class SwallowingPlanner(LawnmowerPlanner):
        calls = 0

        def step(self, state):
            SwallowingPlanner.calls += 1
            if SwallowingPlanner.calls == 5:
                with contextlib.suppress(Exception):  # what the solver does
                    signal.raise_signal(signal.SIGTERM)
            return super().step(state)

    run = run_simulate(loaded, tmp_path, SimulateOptions(plant="quadrotor", duration=3.0),
                       planner=SwallowingPlanner(20))
    assert run.interrupted and "SIGTERM" in run.stop_reason
    rows, summary = _read(tmp_path)
    assert summary["interrupted"] and summary["steps"] == 4
    assert (tmp_path / "run.mcap").exists()


def test_simulation_section_defaults_overrides_and_checks(loaded):
    from pydantic import ValidationError

    from uavmission.api.simulate import simulation_settings
    from uavmission.controllers.px4 import Px4Gains

    sim = Simulation.model_validate({"controller": {"mpc_xy_p": 1.2},
                                     "wind": {"speed": 2.0, "direction_deg": 90.0}})
    gains = sim.controller.to_gains()
    assert gains.mpc_xy_p == 1.2 and gains.mc_roll_p == Px4Gains().mc_roll_p == 6.5
    merged = simulation_settings(loaded, SimulateOptions(simulation=sim, wind_speed=5.0,
                                                         gps="rtk", seed=3))
    assert (merged.wind.speed, merged.wind.direction_deg) == (5.0, 90.0)
    assert merged.gps.profile == "rtk" and merged.seed == 3
    assert merged.controller.mpc_xy_p == 1.2
    with pytest.raises(ValidationError, match="position_hz"):
        Simulation.model_validate({"rates": {"position_hz": 60.0}})
    with pytest.raises(ValidationError, match="mpc_xy_pp"):
        Simulation.model_validate({"controller": {"mpc_xy_pp": 1.0}})
    with pytest.raises(ValidationError, match="mpc_veld_lp must be > 0"):  # divided by
        Simulation.model_validate({"controller": {"mpc_veld_lp": 0.0}})
    with pytest.raises(ValidationError, match="lead"):
        Simulation.model_validate({"feed_forward": {"lead": -0.1}})


def test_user_airframe_file_next_to_the_mission(tmp_path):
    from importlib import resources

    iris = (resources.files("uavmission") / "data" / "airframes" / "iris.yaml").read_text()
    (tmp_path / "heavy.yaml").write_text(iris.replace("name: iris", "name: heavy"))
    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION.read_text())
    loaded = open_mission(mission)
    sim = Simulation(airframe="heavy.yaml", airframe_overrides={"mass": 1.8})
    # heavier: (2.27) leaves less horizontal acceleration, 2 m/s² still fits
    run = run_simulate(loaded, tmp_path / "out", SimulateOptions(simulation=sim, duration=2.0,
                                                                 record=False),
                       planner=LawnmowerPlanner(20))
    expected = max_horizontal_accel(load_airframe(tmp_path / "heavy.yaml", {"mass": 1.8}), 4.0)
    assert run.summary["max_horizontal_accel_available"] == pytest.approx(expected)
    with pytest.raises(InputError, match="cannot lift"):
        run_simulate(loaded, tmp_path / "out2", SimulateOptions(
            simulation=Simulation(airframe="heavy.yaml", airframe_overrides={"mass": 3.0})))


def test_quadrotor_holds_position_while_the_planner_fails(loaded, tmp_path):

    from uavmission.planners.base import StepResult

    class FailingPlanner:
        name = "failing"

        def reset(self, problem):
            self.Ts = problem.sample_time

        def observe(self, state):
            pass

        def step(self, state):
            return StepResult(np.zeros(2), np.tile(state, (21, 1)), success=False,
                              status="Infeasible_Problem_Detected")

    run = run_simulate(loaded, tmp_path, SimulateOptions(plant="quadrotor", wind_speed=5.0,
                                                         wind_direction=0.0, duration=8.0,
                                                         record=False),
                       planner=FailingPlanner())
    s = run.summary
    assert s["solver_failures"] == 80 and s["hold_steps"] == 80
    rows, _ = _read(tmp_path)
    x, y = float(rows[-1][1]), float(rows[-1][2])
    # 5 m/s from the north would carry a free vehicle ~40 m south; the hold keeps it near
    assert abs(x - 1.0) < 0.5 and abs(y - 1.0) < 0.5


def test_planner_start_is_moved_only_when_certainly_infeasible(loaded):
    """Box [0, 8]²: outside → just inside; too fast toward an edge to stop inside at a_max
    → the normal velocity that stops at the edge; a state that can still stop → as is."""
    from uavmission.api.problem import coverage_problem
    from uavmission.core.envelope import StartAdjustments

    problem = coverage_problem(loaded.mission)
    a = problem.max_accel  # 2 m/s²
    clips = StartAdjustments()

    def view(state: np.ndarray) -> np.ndarray:
        return problem.envelope.feasible_start(state, clips)

    x = view(np.array([8.03, 5.0, 0.0, 0.5]))  # 3 cm outside the east edge
    assert 8.0 - 2e-4 < x[0] < 8.0 - 1e-6 and x[1:].tolist() == [5.0, 0.0, 0.5]
    # 0.1 m from the edge at 1 m/s: braking needs 0.25 m; keeps its tangential velocity
    x = view(np.array([7.9, 5.0, 1.0, -0.5]))
    assert x[:2].tolist() == [7.9, 5.0] and x[3] == -0.5
    assert x[2] ** 2 / (2 * a) == pytest.approx(8.0 - 1e-6 - 7.9, rel=1e-5)
    # 0.3 m from the edge at 1 m/s can stop (0.25 m): unchanged
    state = np.array([7.7, 5.0, 1.0, -0.5])
    assert view(state).tolist() == state.tolist()
    assert (clips.area_clips, clips.speed_clips) == (2, 0)
    # too fast: scaled just under v_max, direction kept
    x = view(np.array([4.0, 4.0, 1.8, -1.2]))
    assert np.hypot(x[2], x[3]) == pytest.approx(2.0 * (1 - 1e-6), rel=1e-12)
    assert x[2] / x[3] == pytest.approx(1.8 / -1.2)
    assert clips.speed_clips == 1
