"""Issue 19 items 3–5 on the search-and-track loop: the control-change penalty, the flown
quadrotor with wind and GPS error, the late arrival (head start) and the turning target."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavmission.api.simulate import SimulateOptions
from uavmission.api.track import (
    run_track_for_simulate,
    target_settings,
    track_loop,
    track_parts,
    tracking_loop,
)
from uavmission.config.loader import load_mission, load_mission_text
from uavmission.estimators.gm_filter import constant_velocity_matrices

HERE = Path(__file__).resolve().parent
MISSIONS = HERE.parents[1] / "missions"
MISSION = (HERE / "test_track.py").read_text().split('MISSION = """\\\n')[1].split('"""')[0]

# The 12 commanded accelerations of the tiny mission (truth x 1.5, seed 3) computed by the
# tracking MPC before the control-change penalty existed (commit 818b941).
TODAY = np.array([
    [3.9953790675905974, -0.19220919993540378], [1.5148122391100785, 0.18361944266276817],
    [0.5332840878110061, 0.233750286367756], [0.672404582614651, 0.5071255671540431],
    [0.3011223350512829, 0.6354973039230204], [0.07051796121549939, 0.5261832665933911],
    [0.03910519651847005, 0.2089324937476956], [-0.02941236135446623, 0.188519305156521],
    [-0.16113197856622796, 0.10631114997131051], [-0.25189690819032423, 0.09411939626721284],
    [-0.2991054106983114, 0.05454250567223302], [-0.13791946222901771, -0.02316971296978693]])


def _mission(extra: str = "", mpc: str = "{components: 3}", tx: float = 1.5):
    text = MISSION.replace("TX", str(tx)).replace("  mpc: {components: 3}\n", f"  mpc: {mpc}\n")
    return load_mission_text(text + extra, "tiny.yaml")


def _controls(mpc: str, steps: int = 12) -> np.ndarray:
    m = _mission(mpc=mpc).mission
    return np.array([s.accel for s in track_loop(track_parts(m, target_settings(m)), steps,
                                                 seed=3)])


def _du_rms(u: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.diff(u, axis=0) ** 2, axis=1))))


def test_control_change_penalty_smooths_and_zero_reproduces_today() -> None:
    off = _controls("{components: 3, control_change_weight: 0.0}")
    np.testing.assert_allclose(off, TODAY, rtol=0, atol=1e-9)
    on = _controls("{components: 3, control_change_weight: 0.3}")
    assert _du_rms(on) < 0.6 * _du_rms(off)
    # the first command changes least: u₋₁ = 0, the UAV starts unaccelerated
    assert np.linalg.norm(on[0]) < np.linalg.norm(off[0])


def test_in_view_smoothing_cuts_control_changes_on_the_thesis_example() -> None:
    # Thesis example 1, seed 2 (found at 2.6 s; r/2 cells, 8 sectors), 7 s: the same
    # search (the options act only in view), then tracking with and without the in-view
    # smoothing, centring and velocity matching; the filter's noisy belief makes the
    # plain in-view plan chatter.
    m = load_mission(MISSIONS / "track-example-1.yaml").mission
    base = target_settings(m)
    smooth = base.model_copy(update={"mpc": base.mpc.model_copy(update={
        "tracking_smoothing": 0.1, "tracking_centring": 4.0, "tracking_velocity": 2.0,
        "smoothing_gate": (0.8, 0.95)})})
    figures = {}
    for label, target in (("off", base), ("on", smooth)):
        steps = track_loop(track_parts(m, target), 70, seed=2)
        det = [i for i, s in enumerate(steps) if s.target.detected]
        u = np.array([s.accel for s in steps[det[0]:]])
        figures[label] = (det[0], _du_rms(u), np.mean([s.target.detected
                                                       for s in steps[det[0]:]]))
    assert figures["on"][0] == figures["off"][0]  # the same search, the same detection
    assert figures["on"][1] < 0.8 * figures["off"][1]
    assert figures["on"][2] >= figures["off"][2]


def test_quadrotor_target_run_records_flown_columns_wind_and_gps(tmp_path: Path) -> None:
    out = tmp_path / "q"
    opts = SimulateOptions(plant="quadrotor", wind_speed=3.0, gps="gps", seed=1,
                           timing=False)
    run = run_track_for_simulate(_mission(), out, opts)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["steps"] == 15 == len(run.steps)
    assert s["plant"] == "quadrotor"
    assert s["simulation"]["wind"]["speed"] == 3.0 and s["simulation"]["gps"]["profile"] == "gps"
    assert s["navigation_error_m"]["rms"] > 0 and s["tracking_error_m"]["rms"] > 0
    assert "first_detection_s" in s and "in_view_fraction" in s
    rows = (out / "trajectory.csv").read_text().splitlines()
    head = rows[0].split(",")
    for col in ("est_x", "ref_x", "tilt_deg", "motor_0_cmd", "wind_x", "target_x", "detected"):
        assert col in head
    assert len(rows) == 1 + 16
    table = np.array([[float(v) if v not in ("", "True", "False") else float(v == "True")
                       for v in r.split(",")] for r in rows[1:-1]])
    wind = table[:, head.index("wind_x")] ** 2 + table[:, head.index("wind_y")] ** 2
    assert np.all(np.sqrt(wind) > 0.5)  # the wind was flown
    est_err = np.hypot(table[:, head.index("est_x")] - table[:, head.index("x")],
                       table[:, head.index("est_y")] - table[:, head.index("y")])
    assert np.all(est_err > 0)  # the planner saw the estimate, not the truth
    # the filter looked from the estimate; the truth decided the detections (3.3)
    dist = table[:, head.index("distance")]
    np.testing.assert_array_equal(table[:, head.index("detected")] == 1.0, dist < 1.0)


def test_target_mission_without_simulation_section_flies_the_planning_model(
        tmp_path: Path) -> None:
    run = run_track_for_simulate(_mission(), tmp_path / "d", SimulateOptions(seed=3,
                                                                            timing=False))
    assert run.summary["plant"] == "double-integrator"
    assert "est_x" not in (tmp_path / "d" / "trajectory.csv").read_text().splitlines()[0]


def test_head_start_is_the_prior_predicted_that_long() -> None:
    # CV target, one Gaussian, one noise component: the reduction leaves one component,
    # so the belief at the UAV's start is A^n μ, A^n P A^nᵀ + Σ_i A^i Q A^iᵀ (3.21).
    loaded = _mission("  head_start_s: 0.5\n")
    m = loaded.mission
    parts = track_parts(m, target_settings(m))
    loop = tracking_loop(parts, 3, [], build_mpc=False)
    A, _ = constant_velocity_matrices(0.1)
    An = np.linalg.matrix_power(A, 5)
    mu0 = np.array([2.0, 1.5, 0.2, 0.0])
    P0 = np.diag([0.3, 0.3, 0.05, 0.05])
    Q = 0.001 * np.eye(4)
    want = An @ P0 @ An.T + sum(np.linalg.matrix_power(A, i) @ Q @ np.linalg.matrix_power(
        A, i).T for i in range(5))
    b = loop.target.belief
    assert b.n_components == 1
    np.testing.assert_allclose(b.means[0], An @ mu0, atol=1e-12)
    np.testing.assert_allclose(b.covs[0], want, atol=1e-12)
    # the truth moved 0.5 s too (noise-free here: A⁵ x₀)
    calm = _mission("  head_start_s: 0.5\n").text.replace(
        "{diag: [0.001, 0.001, 0.001, 0.001]}", "{diag: [0.0, 0.0, 0.0, 0.0]}")
    m2 = load_mission_text(calm, "calm.yaml").mission
    loop2 = tracking_loop(track_parts(m2, target_settings(m2)), 3, [], build_mpc=False)
    np.testing.assert_allclose(loop2.target.truth, An @ [1.5, 1.2, 0.2, 0.0], atol=1e-12)


def test_turning_mission_runs_the_coordinated_turn_filter() -> None:
    m = load_mission(MISSIONS / "track-turning.yaml").mission
    t = target_settings(m)
    assert t.model == "coordinated-turn" and t.head_start_s == 3.0
    parts = track_parts(m, t)
    assert parts.prior.dim == 5 and parts.filter.motion is not None
    steps = track_loop(parts, 3, seed=1)
    assert steps[0].target.truth.shape == (4,) and steps[-1].target.belief.dim == 5
    # the truth circled for the head start: speed kept, heading turned by ≈ 0.4·3 rad
    v = steps[0].target.truth[2:]
    assert np.hypot(*v) == pytest.approx(1.0, abs=0.1)
    assert np.arctan2(v[1], v[0]) == pytest.approx(1.2, abs=0.25)


def test_smoothing_gate_must_rise() -> None:
    from uavmission.config.target import TrackingMPC

    assert TrackingMPC.model_validate({"smoothing_gate": [0.5, 0.9]}).smoothing_gate == (0.5,
                                                                                          0.9)
    with pytest.raises(Exception, match="smoothing_gate"):
        TrackingMPC.model_validate({"smoothing_gate": [0.9, 0.5]})


def _flown_rows(loaded, plant: str, common_paths: bool = True, steps: int | None = None):
    from uavmission.api.track import _flight_parts
    from uavmission.config.simulation import Simulation
    from uavmission.runner.sinks import RecordList

    m = loaded.mission
    parts, flight = _flight_parts(loaded, track_parts(m, target_settings(m)),
                                  Simulation(plant=plant, seed=3))
    rows = RecordList()
    loop = tracking_loop(parts, 3, [rows], flight=flight, common_paths=common_paths)
    if steps is not None:
        loop.K = steps
    out = loop.run()
    assert out.failure is None
    return parts, rows.records[:-1]


def test_inner_loop_lag_is_the_quadrotors_only_and_smooths_its_plan() -> None:
    lagged = _mission(mpc="{components: 3, inner_loop_lag: 0.15}")
    m = lagged.mission
    # the planning model flown exactly ignores it: today's commands
    np.testing.assert_allclose(np.array([s.accel for s in track_loop(
        track_parts(m, target_settings(m)), 12, seed=3)]), TODAY, rtol=0, atol=1e-9)
    parts_q, lag_rows = _flown_rows(lagged, "quadrotor")
    assert parts_q.inner_loop_lag == 0.15 and parts_q.mpc().lag == 0.15
    parts_d, _ = _flown_rows(lagged, "double-integrator", steps=2)
    assert parts_d.inner_loop_lag == 0.0
    parts_p, plain_rows = _flown_rows(_mission(), "quadrotor")
    assert parts_p.inner_loop_lag == 0.0
    # the plan's first acceleration (what the reference feeds forward) is continuous
    # with the lag: from rest it cannot jump to a_max, and it changes less per sample
    def first(rows):
        return np.array([r.solve.control for r in rows])

    lag_u, plain_u = first(lag_rows), first(plain_rows)
    beta, a_max = np.exp(-0.1 / 0.15), parts_q.problem.max_accel
    assert np.linalg.norm(lag_u[0]) <= a_max * (1 - 0.15 * (1 - beta) / 0.1) + 1e-6
    assert _du_rms(lag_u) < 0.8 * _du_rms(plain_u)


def test_common_paths_give_two_runs_of_a_seed_the_same_target() -> None:
    # The measurement noise on its own stream: the truth depends on the seed only, so two
    # UAVs that see the target at different samples (here: two starts) chase the same
    # target; on the one default stream each detection's draw moves the target's path.
    def run(start: str, common: bool):
        m = load_mission_text(MISSION.replace("TX", "1.5").replace(
            "start: {position: [1.0, 1.0]}", f"start: {{position: {start}}}"),
            "tiny.yaml").mission
        steps = track_loop(track_parts(m, target_settings(m)), 15, seed=3,
                           common_paths=common)
        return ([s.target.detected for s in steps], np.array([s.target.truth
                                                               for s in steps]))

    (near, t_near), (far, t_far) = run("[1.0, 1.0]", True), run("[-1.0, -1.0]", True)
    assert near != far
    np.testing.assert_array_equal(t_near, t_far)
    (_, d_near), (_, d_far) = run("[1.0, 1.0]", False), run("[-1.0, -1.0]", False)
    assert not np.array_equal(d_near, d_far)
