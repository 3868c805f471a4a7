"""Search-and-track closed loop and run folder (issue 6 items 1, 4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavmission.api.track import run_track, target_settings, track_loop, track_parts
from uavmission.config.loader import load_mission_text
from uavmission.config.target import Target
from uavmission.errors import InputError

MISSION = """\
name: tiny track
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
map:
  components:
    - {weight: 1.0, mean: [2.0, 1.5], covariance: [[0.3, 0.0], [0.0, 0.3]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 5, duration: 1.5}
target:
  prior:
    components:
      - {weight: 1.0, mean: [2.0, 1.5, 0.2, 0.0], diag: [0.3, 0.3, 0.05, 0.05]}
  motion:
    noise:
      - {diag: [0.001, 0.001, 0.001, 0.001]}
  truth: {state: [TX, 1.2, 0.2, 0.0]}
  reduction: {max_components: 30}
  mpc: {components: 3}
"""


def loaded(tx: float = 1.5):
    return load_mission_text(MISSION.replace("TX", str(tx)), "tiny.yaml")


def test_target_section_validation_names_the_field() -> None:
    bad = {"prior": {"components": [{"mean": [0, 0, 0, 0],
                                     "covariance": [[1, 0, 0, 0], [0, -1, 0, 0],
                                                    [0, 0, 1, 0], [0, 0, 0, 1]]}]},
           "truth": {"sample": True}}

    class M:
        target = bad

    with pytest.raises(InputError) as err:
        target_settings(M(), "m.yaml")
    text = str(err.value)
    assert "target.prior.components.0" in text and "positive definite" in text
    with pytest.raises(Exception, match="exactly one"):
        Target.model_validate({"prior": bad["prior"] | {"components": [
            {"mean": [0, 0, 0, 0], "diag": [1, 1, 1, 1]}]}, "truth": {}})


def test_noise_input_enters_through_b_matrix() -> None:
    t = Target.model_validate({
        "prior": {"components": [{"mean": [0, 0, 0, 0], "diag": [1, 1, 1, 1]}]},
        "truth": {"sample": True},
        "motion": {"noise": [{"diag": [0, 0, 0.01, 0.01], "input": [1.0, -2.0]}]}})
    _, means, covs = t.noise_arrays(0.1)
    np.testing.assert_allclose(means[0], [0.005, -0.01, 0.1, -0.2])
    assert np.linalg.eigvalsh(covs[0])[0] == 0.0  # semi-definite noise is allowed


def test_loop_detects_a_target_in_view_and_converges() -> None:
    mission = loaded(1.5).mission
    parts = track_parts(mission, target_settings(mission))
    steps = track_loop(parts, 10, seed=3)
    assert len(steps) == 10
    assert steps[0].target.detected  # the truth starts 0.58 m from the UAV, inside r = 1
    assert all(s.target.detected for s in steps)
    last = steps[-1].target
    assert np.linalg.norm(last.belief.mean()[:2] - last.truth[:2]) < 0.2
    assert last.belief.n_components <= 30
    # deterministic given the seed
    again = track_loop(parts, 10, seed=3)
    np.testing.assert_array_equal(np.array([s.state for s in steps]),
                                  np.array([s.state for s in again]))


def test_run_folder_has_tracking_figures_and_topics(tmp_path: Path) -> None:
    from uavmission.recording.reader import read_run

    run = run_track(loaded(4.0), tmp_path / "r", seed=1, timing=False)
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    for key in ("first_detection_s", "in_view_fraction", "distance_after_detection_m",
                "components", "filter_time_ms", "solve_time_ms", "truth_in_region_fraction"):
        assert key in s
    assert s["steps"] == 15 and run.summary["steps"] == 15
    assert set(s["components"]) == {"median", "max"}
    header = (tmp_path / "r" / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,x,y,vx,vy,ax,ay,coverage,target_x")
    log = read_run(tmp_path / "r" / "run.mcap")
    assert log.has("/target/truth", "/target/belief", "/metrics")
    # one truth per step and one on the closing row, like /metrics and the CSV rows
    assert len(log.topic("/target/truth")) == 16 == len(log.topic("/metrics"))
    assert len((tmp_path / "r" / "trajectory.csv").read_text().splitlines()) == 1 + 16
    n_meas = len(log.topic("/target/measurement"))
    assert n_meas == sum(st.target.detected for st in run.steps)
    assert (tmp_path / "r" / "mission.yaml").read_bytes() == loaded(4.0).text.encode()


MISSIONS = Path(__file__).resolve().parents[2] / "missions"
TRACK = ["track-example-1.yaml", "track-example-2.yaml", "track-disturbed.yaml",
         "track-three-noise.yaml", "track-turning.yaml"]


def test_bundled_track_missions_are_exactly_these() -> None:
    assert sorted(p.name for p in MISSIONS.glob("track-*.yaml")) == sorted(TRACK)


@pytest.mark.parametrize("name", TRACK)
def test_track_missions_validate_and_keep_the_thesis_setting(name: str) -> None:
    from uavmission.config.loader import load_mission

    m = load_mission(MISSIONS / name).mission
    t = target_settings(m, name)
    assert m.planner.sample_time == 0.1 and m.planner.horizon == 15
    assert m.sensor.footprint_radius == 1.0
    if name == "track-disturbed.yaml":  # starts over the target: the run is about re-finding
        assert np.hypot(*np.subtract(m.start.position, t.truth.state[:2])) < 1.0
    else:
        assert m.start.position == (1.0, 1.0)
    np.testing.assert_allclose(t.measurement_cov(), 0.01 * np.eye(2))
    w, mu, P = t.prior_arrays()
    if name == "track-example-1.yaml":  # (3.5.2)
        np.testing.assert_allclose(mu, [[4, 6, 0.5, 0.5]])
        np.testing.assert_allclose(P[0], np.diag([3, 3, 1, 1]))
        assert t.truth.state == (5.5, 6.9, 0.75, 0.75)
    if name == "track-example-2.yaml":  # (3.5.3)
        np.testing.assert_allclose(w, [1 / 3] * 3)
        np.testing.assert_allclose(mu[:, :2], [[2.5, 5], [2.5, 10], [6, 7.5]])
        assert t.truth.state == tuple(mu[1])
    if name.startswith("track-example"):
        _, wbar, Q = t.noise_arrays(0.1)
        np.testing.assert_allclose(wbar, 0.0)
        np.testing.assert_allclose(Q[0], 0.01 * np.eye(4))
        assert (m.vehicle.max_speed, m.vehicle.max_accel) == (4.0, 4.0)
        assert t.reduction.max_components == 200 and t.reduction.threshold == 0.001
    if name == "track-three-noise.yaml":
        assert len(t.motion.noise) == 3


def test_reruns_without_timing_are_byte_identical(tmp_path: Path) -> None:
    names = ("summary.json", "trajectory.csv", "run.mcap")
    run_track(loaded(4.0), tmp_path / "r", seed=5, timing=False)
    first = {f: (tmp_path / "r" / f).read_bytes() for f in names}
    run_track(loaded(4.0), tmp_path / "r", seed=5, timing=False)
    for f in names:
        assert (tmp_path / "r" / f).read_bytes() == first[f], f


def test_simulate_entry_uses_the_options_and_rejects_unmodelled_ones(tmp_path: Path) -> None:
    # (the quadrotor, wind and GPS error are flown since issue 19: test_track_flown.py)
    from uavmission.api.simulate import SimulateOptions
    from uavmission.api.track import run_track_for_simulate

    run = run_track_for_simulate(loaded(4.0), tmp_path / "s",
                                 SimulateOptions(seed=2, duration=0.5, timing=False))
    assert run.summary["seed"] == 2 and run.summary["steps"] == 5
    with pytest.raises(InputError, match="--command"):
        run_track_for_simulate(loaded(4.0), tmp_path / "q", SimulateOptions(
            plant="quadrotor", command="waypoint-slice"))


def test_target_mission_without_a_map_runs_and_its_map_is_the_prior_marginal(
        tmp_path: Path) -> None:
    # Two prior components, one with a full covariance (position–velocity correlated), and
    # no map section: the map is C_e μ_i, C_e Σ_i C_eᵀ with the prior's weights (3.30).
    text = MISSION.replace("""map:
  components:
    - {weight: 1.0, mean: [2.0, 1.5], covariance: [[0.3, 0.0], [0.0, 0.3]]}
""", "").replace(
        "      - {weight: 1.0, mean: [2.0, 1.5, 0.2, 0.0], diag: [0.3, 0.3, 0.05, 0.05]}",
        "      - {weight: 1.0, mean: [2.0, 1.5, 0.2, 0.0], diag: [0.3, 0.3, 0.05, 0.05]}\n"
        "      - {weight: 3.0, mean: [2.5, 1.0, 0.0, 0.1], covariance: [[0.4, 0.1, 0.05, 0],"
        " [0.1, 0.2, 0, 0], [0.05, 0, 0.1, 0], [0, 0, 0, 0.1]]}")
    assert "map:" not in text
    lm = load_mission_text(text.replace("TX", "1.5"), "nomap.yaml")
    got = lm.mission.mixture()
    w, mu, P = lm.mission.target.prior_arrays()
    np.testing.assert_allclose(got.weights, [0.25, 0.75])
    np.testing.assert_allclose(got.weights, w)
    np.testing.assert_allclose(got.means, mu[:, :2])
    np.testing.assert_allclose(got.covs, P[:, :2, :2])
    np.testing.assert_allclose(got.covs[1], [[0.4, 0.1], [0.1, 0.2]])
    out = run_track(lm, tmp_path / "run", seed=1)
    assert (tmp_path / "run" / "trajectory.csv").exists()
    assert out is not None


def test_a_coverage_mission_without_a_map_is_refused() -> None:
    text = MISSION.split("target:")[0].replace("""map:
  components:
    - {weight: 1.0, mean: [2.0, 1.5], covariance: [[0.3, 0.0], [0.0, 0.3]]}
""", "")
    with pytest.raises(InputError, match="map is required.*'target' section"):
        load_mission_text(text, "nomap.yaml")
