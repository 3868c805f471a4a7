"""The plan use case: closed loop on the ZOH model, the run folder, interruptions, limits."""

from __future__ import annotations

import csv
import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from uavmission.api.plan import run_plan
from uavmission.api.problem import coverage_problem
from uavmission.api.run import coverage_figures
from uavmission.config.loader import load_mission, load_mission_text
from uavmission.core.coverage import coverage_metric
from uavmission.core.discretise import double_integrator
from uavmission.core.geometry import points_in_polygon
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError, RunError
from uavmission.planners.base import StepResult

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))

MISSION = """\
name: plan test
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area:
  box: {min: [0.0, 0.0], max: [12.0, 12.0]}
no_fly:
  - {name: mast, center: [8.0, 4.0], radius: 1.0}
map:
  components:
    - {weight: 2.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
    - {weight: 1.0, mean: [9.0, 9.0], sigma: [1.0, 0.5], angle_deg: 30}
planner: {kind: lawnmower, duration: 6.0, horizon: 10}
"""


def _loaded(text: str = MISSION, tmp: Path | None = None):
    if tmp is None:
        return load_mission_text(text, "test.yaml")
    path = tmp / "m.yaml"
    path.write_text(text, encoding="utf-8")
    return load_mission(path)


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def _assert_dynamics(data: np.ndarray, Ts: float) -> None:
    """x_{k+1} = A x_k + B u_k on every row (2.29), to the CSV's repr precision."""
    A, B = double_integrator(Ts)
    X, U = data[:, 1:5], data[:, 5:7]
    resid = X[1:] - (X[:-1] @ A.T + U[:-1] @ B.T)
    assert np.max(np.abs(resid)) < 1e-9
    np.testing.assert_allclose(np.diff(data[:, 0]), Ts, rtol=0, atol=1e-12)


class _Hover:
    """A scripted planner: brakes to a hover; raises ``exc`` (or calls ``hook``) at a step."""

    name = "fake"

    def __init__(self, at: int = -1, exc: BaseException | None = None, hook=None,
                 control=None) -> None:
        self.at, self.exc, self.hook, self.control = at, exc, hook, control
        self.k = 0

    def reset(self, problem) -> None:
        self.problem = problem

    def observe(self, state) -> None:
        self.k += 1

    def step(self, state) -> StepResult:
        if self.k == self.at:
            if self.hook is not None:
                self.hook()
            if self.exc is not None:
                raise self.exc
        self.k += 1
        u = np.zeros(2) if self.control is None else np.asarray(self.control(self.k, state))
        return StepResult(control=u, predicted=np.tile(state, (3, 1)), solve_time_s=1e-4)


# ------------------------------------------------------------------------ run folder
def test_run_folder_is_consistent(tmp_path):
    loaded = _loaded(tmp=tmp_path)
    out = tmp_path / "run"
    result = run_plan(loaded, out)
    s = result.summary
    assert (out / "mission.yaml").read_bytes() == (tmp_path / "m.yaml").read_bytes()
    header, data = _read_csv(out / "trajectory.csv")
    assert header == ["t", "x", "y", "vx", "vy", "ax", "ay", "coverage"]
    problem = coverage_problem(loaded.mission)
    assert len(data) == problem.steps + 1 == s["steps"] + 1
    _assert_dynamics(data, problem.sample_time)
    # The summary's figures against the core metric recomputed from the CSV alone.
    H = coverage_metric(problem.mixture, data[:, 1:3], problem.radius, problem.cell_size,
                        problem.bounds)
    assert s["coverage_final"] == pytest.approx(H[-1], abs=1e-12)
    np.testing.assert_allclose(data[:, 7], H, rtol=0, atol=1e-12)
    for key, frac in (("T/4", 0.25), ("T/2", 0.5), ("3T/4", 0.75)):
        k = round(frac * problem.steps)
        assert s["coverage_at_t"][key] == pytest.approx(data[k, 0])
        assert s["coverage_at"][key] == pytest.approx(H[k], abs=1e-12)
    assert s["coverage_mean"] == pytest.approx(np.trapezoid(H, data[:, 0]) / 6.0, rel=1e-12)
    assert s["mode"] == "receding" and s["planner"] == "lawnmower" and s["mission"] == "plan test"
    assert s["status"] == "completed" and s["interrupted"] is False
    assert s["settings"]["limits"] == {"max_speed": 4.0, "max_accel": 4.0}
    assert s["settings"]["radius"] == 1.0 and s["settings"]["planner"]["horizon"] == 10
    assert set(s["solve_time_ms"]) >= {"median", "p95", "max"}
    assert s["solver_failures"] == 0 and s["limit_fallbacks"] == 0
    assert "numpy" in s["versions"]
    assert json.loads((out / "summary.json").read_text()) == s
    # The log holds the same trajectory.
    from uavmission.recording import read_run

    log = read_run(out / "run.mcap")
    traj = log.trajectory
    np.testing.assert_allclose(traj.states, data[:, 1:5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.controls, data[:, 5:7], rtol=0, atol=1e-12)
    assert log.status == "completed" and log.planner == "lawnmower"
    assert len(log.remaining) >= 6  # about one snapshot per second of the 6 s mission


def test_overrides_apply(tmp_path):
    result = run_plan(_loaded(), tmp_path, planner_kind="greedy", duration=2.0, horizon=5,
                      start=(2.0, 3.0), record=False)
    s = result.summary
    assert s["planner"] == "greedy" and s["steps"] == 20
    assert s["settings"]["horizon"] == 5 and s["settings"]["start"] == [2.0, 3.0, 0.0, 0.0]
    np.testing.assert_array_equal(result.trajectory.states[0], [2.0, 3.0, 0.0, 0.0])
    assert not (tmp_path / "run.mcap").exists()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"duration": -1.0}, "duration"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 100}, "horizon"),  # 10 s of horizon in a 6 s mission
        ({"mode": "foo"}, "mode"),
        ({"planner_kind": "astar"}, "planner"),
        ({"start": (20.0, 1.0)}, "start"),  # outside the area
        ({"start": (8.0, 4.0)}, "start"),  # inside the mast
    ],
)
def test_bad_options_are_input_errors(tmp_path, kwargs, field):
    with pytest.raises(InputError) as info:
        run_plan(_loaded(), tmp_path / "x", record=False, **kwargs)
    # named as the option (the option limits) or as the overridden field
    assert any(p.path in (field, f"--{field}") for p in info.value.problems)
    assert not (tmp_path / "x").exists()  # refused before anything was written


def test_coverage_figures_closed_form():
    # H(t) = t / T: mean 1/2, H(T/4) = 1/4, ...
    t = 0.1 * np.arange(101)
    traj = Trajectory(t, np.zeros((101, 4)), np.zeros((101, 2)), t / 10.0)
    fig = coverage_figures(traj, 10.0)
    assert fig["coverage_mean"] == pytest.approx(0.5, rel=1e-12)
    assert fig["coverage_at"]["T/4"] == pytest.approx(0.25)
    assert fig["coverage_at"]["3T/4"] == pytest.approx(0.75)
    assert fig["coverage_at_t"]["T/2"] == pytest.approx(5.0)


# ------------------------------------------------------------------------ robustness
def test_interrupted_run_keeps_a_valid_folder(tmp_path):
    out = tmp_path / "run"
    result = run_plan(_loaded(), out, planner=_Hover(at=5, exc=KeyboardInterrupt()))
    assert result.interrupted
    header, data = _read_csv(out / "trajectory.csv")
    assert len(data) == 6  # the start and the 5 steps planned before Ctrl-C
    _assert_dynamics(data, 0.1)
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["status"] == "interrupted" and s["steps"] == 5
    assert "SIGINT" in s["stop_reason"]
    assert s["coverage_final"] == pytest.approx(data[-1, 7])
    from uavmission.recording import read_run

    log = read_run(out / "run.mcap")
    assert log.status == "interrupted" and "SIGINT" in log.stop_reason
    np.testing.assert_allclose(log.trajectory.states, data[:, 1:5], atol=1e-12)


def test_sigterm_stops_cleanly_and_the_handler_is_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    planner = _Hover(at=3, hook=lambda: signal.raise_signal(signal.SIGTERM))
    result = run_plan(_loaded(), tmp_path, planner=planner)
    assert result.interrupted and "SIGTERM" in result.stop_reason
    assert result.summary["steps"] == 3
    assert signal.getsignal(signal.SIGTERM) is before
    assert (tmp_path / "summary.json").exists()


def test_planner_exception_saves_then_raises_run_error(tmp_path):
    with pytest.raises(RunError, match="ZeroDivisionError"):
        run_plan(_loaded(), tmp_path, planner=_Hover(at=4, exc=ZeroDivisionError("boom")))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and s["steps"] == 4
    _, data = _read_csv(tmp_path / "trajectory.csv")
    assert len(data) == 5
    from uavmission.recording import read_run

    assert read_run(tmp_path / "run.mcap").status == "failed"


def test_violating_controls_are_replaced_by_braking(tmp_path):
    # Ask for 3 a_max toward +x, forever: the guard must clip every step to braking, and
    # whatever the planner says, the vehicle never leaves the area.
    planner = _Hover(control=lambda k, x: np.array([12.0, 0.0]) if k % 2 else np.array([4.0, 0]))
    result = run_plan(_loaded(), tmp_path, planner=planner)
    s = result.summary
    assert s["limit_fallbacks"] >= result.summary["steps"] // 2
    traj = result.trajectory
    assert np.max(np.hypot(*traj.controls.T)) <= 4.0 * (1 + 1e-9)
    assert np.max(np.hypot(*traj.states[:, 2:].T)) <= 4.0 * (1 + 1e-9)
    box = np.array([[0.0, 0.0], [12.0, 0.0], [12.0, 12.0], [0.0, 12.0]])
    assert np.all(points_in_polygon(traj.positions, box))
    from uavmission.recording import read_run

    events = read_run(tmp_path / "run.mcap").events
    assert sum("control rejected" in e.message for e in events) == s["limit_fallbacks"]


# ------------------------------------------------------------------------ bundled missions
@pytest.mark.skipif(not MISSIONS, reason="no bundled missions yet")
@pytest.mark.parametrize("kind", ["lawnmower", "greedy"])
@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_baselines_respect_every_limit_on_bundled_missions(tmp_path, path, kind):
    loaded = load_mission(path)
    m = loaded.mission
    result = run_plan(loaded, tmp_path, planner_kind=kind, record=False)
    if m.fleet is None:
        tables = [_read_csv(tmp_path / "trajectory.csv")[1]]
    else:  # one table per vehicle (the fleet's CSV has a vehicle column)
        from uavmission.api.fleet import read_fleet_csv

        tables = [np.column_stack([tr.t, tr.states, tr.controls, tr.coverage])
                  for tr in read_fleet_csv(tmp_path / "trajectory.csv").values()]
    for data in tables:
        assert np.all(np.isfinite(data))
        _assert_dynamics(data, m.planner.sample_time)
        assert np.max(np.hypot(data[:, 5], data[:, 6])) <= m.vehicle.max_accel * (1 + 1e-9)
        assert np.max(np.hypot(data[:, 3], data[:, 4])) <= m.vehicle.max_speed * (1 + 1e-9)
        if m.area is not None:
            assert np.all(m.area.contains(data[:, 1:3]))
        for zone in m.no_fly:
            assert not np.any(zone.contains(data[:, 1:3]))
    # The baselines are feasible by construction: the guard never had to step in.
    assert result.summary["limit_fallbacks"] == 0
    assert 0.0 < result.summary["coverage_final"] <= 1.0


# ------------------------------------------------------------------------ MPC and offline
def test_short_mpc_run_is_feasible(tmp_path):
    loaded = _loaded(MISSION.replace("kind: lawnmower", "kind: mpc"))
    result = run_plan(loaded, tmp_path, duration=2.0, horizon=8, record=False)
    _, data = _read_csv(tmp_path / "trajectory.csv")
    assert len(data) == 21
    _assert_dynamics(data, 0.1)
    assert np.max(np.hypot(data[:, 5], data[:, 6])) <= 4.0 * (1 + 1e-9)
    assert np.max(np.hypot(data[:, 3], data[:, 4])) <= 4.0 * (1 + 1e-9)
    assert result.summary["coverage_final"] > 0.05


def test_offline_mode_keeps_the_better_trajectory(tmp_path):
    calls: list[tuple[int, int]] = []
    result = run_plan(_loaded(), tmp_path, mode="offline", duration=2.0, horizon=5,
                      progress=lambda done, total: calls.append((done, total)))
    s = result.summary
    # One bar for both phases: 20 loop steps then the optimiser, out of 40.
    assert {t for _, t in calls} == {40} and calls[-1] == (40, 40)
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:], strict=False))
    off = s["offline"]
    assert off["kept"] in ("offline", "receding")
    assert s["coverage_final"] >= off["coverage_warm"] - 1e-12
    assert off["improved"] == (off["kept"] == "offline")
    _, data = _read_csv(tmp_path / "trajectory.csv")
    _assert_dynamics(data, 0.1)
    assert np.max(np.hypot(data[:, 5], data[:, 6])) <= 4.0 * (1 + 1e-9)
    from uavmission.recording import read_run

    log = read_run(tmp_path / "run.mcap")
    np.testing.assert_allclose(log.trajectory.states, data[:, 1:5], atol=1e-12)


def _fake_offline(monkeypatch, make):
    """Install ``uavmission.planners.offline`` whose optimise_offline returns make(warm)."""
    import sys
    import types
    from types import SimpleNamespace

    module = types.ModuleType("uavmission.planners.offline")

    def optimise_offline(problem, warm, settings, progress=None):
        traj = make(warm)
        return SimpleNamespace(trajectory=traj, improved=True, status="fake", solve_time_s=0.01,
                               coverage_warm=float(warm.coverage[-1]),
                               coverage_optimised=float("nan"), kept="offline")

    module.optimise_offline = optimise_offline
    monkeypatch.setitem(sys.modules, "uavmission.planners.offline", module)


def test_offline_keeps_a_better_feasible_trajectory(tmp_path, monkeypatch):
    # The "optimiser" returns the lawnmower's trajectory; the receding run only hovers.
    sweep = run_plan(_loaded(), tmp_path / "sweep", record=False).trajectory
    _fake_offline(monkeypatch, lambda warm: sweep)
    result = run_plan(_loaded(), tmp_path / "run", mode="offline", planner=_Hover())
    s = result.summary
    assert s["offline"]["kept"] == "offline" and s["offline"]["improved"] is True
    assert s["coverage_final"] == pytest.approx(sweep.coverage[-1], abs=1e-12)
    assert s["coverage_final"] > s["offline"]["coverage_warm"]
    _, data = _read_csv(tmp_path / "run" / "trajectory.csv")
    np.testing.assert_allclose(data[:, 1:5], sweep.states, atol=1e-12)
    from uavmission.recording import read_run

    log = read_run(tmp_path / "run" / "run.mcap")
    np.testing.assert_allclose(log.trajectory.states, data[:, 1:5], atol=1e-12)
    assert any("kept the offline trajectory" in e.message for e in log.events)


def test_offline_rejects_an_infeasible_result(tmp_path, monkeypatch):
    def too_fast(warm):
        states = warm.states.copy()
        states[:, 2] = 10.0  # above v_max, and inconsistent with the controls
        return Trajectory(warm.t, states, warm.controls, warm.coverage)

    _fake_offline(monkeypatch, too_fast)
    result = run_plan(_loaded(), tmp_path, mode="offline", record=False)
    off = result.summary["offline"]
    assert off["kept"] == "receding" and off["improved"] is False
    assert "speed above v_max" in off["rejected"] and "dynamics" in off["rejected"]
    assert result.summary["coverage_final"] == pytest.approx(off["coverage_warm"])


def test_offline_failure_keeps_the_receding_result(tmp_path, monkeypatch):
    def boom(warm):
        raise RuntimeError("IPOPT gave up")

    _fake_offline(monkeypatch, boom)
    result = run_plan(_loaded(), tmp_path, mode="offline", record=False)
    off = result.summary["offline"]
    assert result.summary["status"] == "completed"
    assert off["kept"] == "receding" and "IPOPT gave up" in off["status"]


def test_ctrl_c_swallowed_by_the_solver_still_stops_the_run(tmp_path):
    # CasADi's IPOPT interface catches a KeyboardInterrupt raised in a solve and returns;
    # the loop must still stop after that step.
    def swallow():
        try:
            # raise_signal, not os.kill: the kernel may hand a process-directed signal to
            # a solver/BLAS thread, and the main thread then sees it only later (flaky
            # under load); raise() delivers it to this thread at once.
            signal.raise_signal(signal.SIGINT)
            for _ in range(1000):  # give the handler a chance to run, like a C callback
                pass
        except KeyboardInterrupt:
            pass

    before = signal.getsignal(signal.SIGINT)
    result = run_plan(_loaded(), tmp_path, planner=_Hover(at=4, hook=swallow), record=False)
    assert result.interrupted and "SIGINT" in result.stop_reason
    assert result.summary["steps"] == 4
    assert signal.getsignal(signal.SIGINT) is before


class _Failing(_Hover):
    """A planner whose every solve fails (it still brakes, as a fallback would)."""

    def step(self, state) -> StepResult:
        res = super().step(state)
        res.success, res.status = False, "Infeasible_Problem_Detected"
        return res


def test_a_run_whose_every_solve_failed_is_failed_not_completed(tmp_path):
    result = run_plan(_loaded(), tmp_path / "r", planner=_Failing(), record=False)
    s = result.summary
    assert s["status"] == "failed" and not result.interrupted
    assert s["failure"] == f"every solve failed ({s['steps']} of {s['steps']})"
    assert s["solver_failures"] == s["steps"] == s["planned_steps"]


def test_a_run_with_some_failed_solves_still_completes(tmp_path):
    class _SomeFail(_Hover):
        def step(self, state) -> StepResult:
            res = super().step(state)
            res.success = self.k % 2 == 0
            return res

    s = run_plan(_loaded(), tmp_path / "r", planner=_SomeFail(), record=False).summary
    assert s["status"] == "completed" and s["failure"] is None
    assert 0 < s["solver_failures"] < s["steps"]


def test_cli_exits_1_and_says_so_when_every_solve_failed(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import uavmission.api.plan as plan_api
    from uavmission.cli import app

    monkeypatch.setattr(plan_api, "make_planner", lambda settings: _Failing())
    mission = tmp_path / "m.yaml"
    mission.write_text(_loaded().text)
    res = CliRunner().invoke(app, ["plan", str(mission), "-o", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    assert "failed: every solve failed" in res.stdout
    assert res.stderr.strip().splitlines()[-1].startswith("error: the run failed: every solve")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "failed"


class _SlowSetup(_Hover):
    """A planner whose reset is one long call into compiled code (like nlpsol's build)."""

    def reset(self, problem) -> None:
        time.sleep(30.0)  # one C call: a signal handler cannot run inside it
        super().reset(problem)


def test_ctrl_c_during_setup_stops_within_a_second(tmp_path):
    import threading

    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        result = run_plan(_loaded(), tmp_path / "r", planner=_SlowSetup(), record=True)
    finally:
        timer.cancel()
    elapsed = time.monotonic() - t0
    assert result.interrupted and "SIGINT" in result.stop_reason
    assert elapsed < 0.5 + 1.0, elapsed  # the 30 s build did not hold the stop back
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["steps"] == 0
    rows = (tmp_path / "r" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 1  # header and the start (the closing row)
