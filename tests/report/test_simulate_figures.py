"""The simulate figures: drawn from the simulate topics, skipped for runs without them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from recording.synthetic import write_synthetic_run

from uavmission.recording import read_run
from uavmission.report import build_figures

SIM_FIGURES = {"planned_vs_flown", "tracking_error", "attitude", "motors"}


def _offset(k: int) -> np.ndarray:
    return np.array([0.2 * np.sin(0.3 * k), -0.1 * np.cos(0.2 * k)])


def _sim_topics(rec, k: int, t: float, s: np.ndarray, u: np.ndarray) -> None:
    ref = s[:2] + _offset(k)
    ts = {"sec": int(t), "nsec": int(round((t - int(t)) * 1e9))}
    rec.log_message("/uav/reference", t, "uavmission.Reference", {
        "timestamp": ts, "x": ref[0], "y": ref[1], "z": 10.0,
        "error_m": float(np.hypot(*_offset(k)))})  # fmt: skip
    rec.log_message("/uav/attitude", t, "uavmission.Attitude", {
        "timestamp": ts, "roll_deg": 2.0 * u[1], "pitch_deg": -2.0 * u[0], "yaw_deg": 0.0,
        "tilt_deg": 2.0 * float(np.hypot(*u))})  # fmt: skip
    rec.log_message("/uav/motors", t, "uavmission.Motors", {
        "timestamp": ts, "commands": [0.5 + 0.01 * i * k for i in range(4)],
        "saturated": k % 10 == 0})  # fmt: skip
    rec.log_message("/wind", t, "uavmission.Wind", {"timestamp": ts, "x": 3.0, "y": 4.0, "z": 0})


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory):
    run = write_synthetic_run(tmp_path_factory.mktemp("sim"), steps=40, extra=_sim_topics)
    return run, read_run(run.path)


def _by_name(log) -> dict:
    return {b.spec.name: b.figure for b in build_figures([log])}


def test_simulate_figures_only_with_simulate_topics(sim, tmp_path: Path) -> None:
    _, log = sim
    assert set(_by_name(log)) >= SIM_FIGURES
    plain = read_run(write_synthetic_run(tmp_path, steps=10).path)
    assert not SIM_FIGURES & set(_by_name(plain))


def test_planned_vs_flown_draws_reference_and_truth(sim) -> None:
    run, log = sim
    ax = _by_name(log)["planned_vs_flown"].axes[0]
    lines = {ln.get_label(): ln.get_xydata() for ln in ax.get_lines()}
    expected_ref = run.states[:, :2] + np.array([_offset(k) for k in range(40)])
    np.testing.assert_allclose(lines["planned (reference)"], expected_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(lines["flown (true)"], run.states[:, :2])


def test_tracking_error_statistics_and_wind(sim) -> None:
    _, log = sim
    fig = _by_name(log)["tracking_error"]
    err = np.array([np.hypot(*_offset(k)) for k in range(40)])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert f"RMS {np.sqrt(np.mean(err**2)):.3g} m" in labels
    assert f"max {err.max():.3g} m" in labels
    wind_ax = [a for a in fig.axes if a.get_ylabel() == "wind (m/s)"][0]
    np.testing.assert_allclose(wind_ax.get_lines()[0].get_ydata(), 5.0)


def test_motors_lines_and_saturation_share(sim) -> None:
    _, log = sim
    ax = _by_name(log)["motors"].axes[0]
    motor_lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("motor")]
    assert len(motor_lines) == 4
    np.testing.assert_allclose(motor_lines[3].get_ydata(), 0.5 + 0.03 * np.arange(40))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "saturated (10.0% of steps)" in labels
