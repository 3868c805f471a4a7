"""Write a synthetic run through RunRecorder and check the file with independent readers."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pymap3d
import pytest
from mcap.reader import make_reader

from uavmission.core.coverage import CoverageGrid
from uavmission.recording import read_run
from uavmission.recording.messages import decode_grid, grid, time_ns

from .synthetic import MISSION_TEXT, ORIGIN, write_synthetic_run

EXPECTED_SCHEMAS = {
    "/tf": "foxglove.FrameTransform",
    "/uav/pose": "foxglove.PoseInFrame",
    "/plan/horizon": "foxglove.SceneUpdate",
    "/map/uncertainty": "foxglove.Grid",
    "/uav/fix": "foxglove.LocationFix",
    "/plan/geojson": "foxglove.GeoJSON",
    "/metrics": "uavmission.Metrics",
    "/log": "foxglove.Log",
}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory):
    return write_synthetic_run(tmp_path_factory.mktemp("run"))


def test_topics_schemas_and_counts(run) -> None:
    log = read_run(run.path.parent)
    assert log.schemas == EXPECTED_SCHEMAS
    k = len(run.t)
    counts = log.message_counts()
    for topic in ("/tf", "/uav/pose", "/plan/horizon", "/metrics", "/uav/fix"):
        assert counts[topic] == k, topic
    fallbacks = sum(1 for i in range(k) if i % 17 == 5)
    assert counts["/log"] == fallbacks + 1  # + the stop entry
    assert counts["/plan/geojson"] == 2  # zones at start, zones + path at close
    # prior + one snapshot per remaining_period (1 s) + the final held-back one
    expected_grids = 1 + len(np.arange(1.0, run.t[-1] + 1e-9, 1.0)) + 1
    assert counts["/map/uncertainty"] == expected_grids
    assert not run.path.with_name("run.mcap.partial").exists()


def test_trajectory_round_trips_exactly(run) -> None:
    traj = read_run(run.path).trajectory
    np.testing.assert_array_equal(traj.t, run.t)
    np.testing.assert_array_equal(traj.states, run.states)
    np.testing.assert_array_equal(traj.controls, run.controls)
    np.testing.assert_array_equal(traj.coverage, run.coverage)
    log = read_run(run.path)
    np.testing.assert_allclose(log.metric("solve_time_ms"), run.solve_ms, rtol=1e-12)
    # NaN objective is logged as JSON null (JSON has no NaN) and read back as NaN
    assert np.isnan(log.metric("objective")[0])


def test_metadata_attachments_and_problem(run) -> None:
    log = read_run(run.path)
    assert log.mission_text == MISSION_TEXT
    assert log.mission_name == "synthetic"
    assert log.settings == {"planner": "mpc", "horizon": "10", "seed": "0"}
    assert log.versions["numpy"] == np.__version__
    assert log.status == "completed" and log.end["steps"] == str(len(run.t))
    assert log.events[-1].message == "run stopped: completed"
    p, q = run.problem, log.problem
    np.testing.assert_array_equal(q.mixture.covs, p.mixture.covs)
    np.testing.assert_array_equal(q.area, p.area)
    np.testing.assert_array_equal(q.no_fly_polygons[0], p.no_fly_polygons[0])
    assert q.no_fly_circles == p.no_fly_circles and q.bounds == p.bounds
    assert log.origin == ORIGIN


def test_grids_are_the_coverage_grid(run) -> None:
    log = read_run(run.path)
    p = run.problem
    prior = CoverageGrid(p.mixture, p.bounds, p.cell_size, p.radius).mass
    half_level = prior.max() / 65535 / 2  # uint16 quantisation of the largest prior cell
    first = log.grids[0]
    assert first.kind == "prior" and first.t == 0.0
    assert first.origin == (p.bounds[0], p.bounds[1]) and first.cell == p.cell_size
    np.testing.assert_allclose(first.mass, prior, rtol=0, atol=half_level * (1 + 1e-9))
    last = log.remaining[-1]
    t_last, expected = run.remaining[-1]
    assert last.t == pytest.approx(t_last)
    np.testing.assert_allclose(last.mass, expected, rtol=0, atol=half_level * (1 + 1e-9))
    assert np.all(last.mass[expected == 0] == 0)  # covered cells are exactly zero
    assert np.all(last.mass[expected > half_level] > 0)
    # independent decode of the packed cells: uint16 little-endian, y-major rows
    _, payload = log.topic("/map/uncertainty")[-1]
    raw = np.frombuffer(base64.b64decode(payload["data"]), dtype="<u2")
    cells = raw.reshape(expected.shape).astype(float) * payload["mass_per_unit"]
    np.testing.assert_array_equal(cells, last.mass)
    assert payload["row_stride"] == expected.shape[1] * 2 and payload["column_count"] == 40
    assert payload["fields"] == [{"name": "uncertainty", "offset": 0, "type": 3}]


def test_decode_grid_round_trip_non_square() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.random((3, 5)), rng.random((3, 5))
    out = decode_grid(grid(1.5, {"a": a, "b": b}, (2.0, -1.0), 0.5))
    np.testing.assert_allclose(out["a"], a, rtol=1e-6)
    np.testing.assert_allclose(out["b"], b, rtol=1e-6)
    ints = rng.integers(0, 60000, (4, 2))
    out = decode_grid(grid(0.0, {"n": ints, "m": ints + 1}, (0.0, 0.0), 1.0, dtype="uint16"))
    np.testing.assert_array_equal(out["n"], ints)
    np.testing.assert_array_equal(out["m"], ints + 1)


def test_every_message_validates_against_its_schema_with_crc_check(run) -> None:
    """mcap's own seeking reader, CRCs on, reads every message; each JSON payload
    validates against the channel's registered JSON schema (jsonschema library)."""
    counts: dict[str, int] = {}
    with open(run.path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        validators = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert sum(counts.values()) == summary.statistics.message_count
    assert counts == read_run(run.path).message_counts()


def test_foxglove_payloads_are_consistent(run) -> None:
    log = read_run(run.path)
    k = 7
    t, tf = log.topic("/tf")[k]
    assert t == pytest.approx(run.t[k])
    assert tf["timestamp"]["sec"] * 10**9 + tf["timestamp"]["nsec"] == time_ns(run.t[k])
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "uav")
    assert [tf["translation"][c] for c in "xyz"] == [*run.states[k, :2], 10.0]
    q = tf["rotation"]
    assert q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0)
    # heading along the velocity: yaw = atan2(vy, vx)
    yaw = 2 * np.arctan2(q["z"], q["w"])
    assert np.exp(1j * yaw) == pytest.approx(np.exp(1j * np.arctan2(*run.states[k, 3:1:-1])))
    _, scene = log.topic("/plan/horizon")[k]
    ents = {e["id"]: e for e in scene["entities"]}
    pts = [[p["x"], p["y"]] for p in ents["horizon"]["lines"][0]["points"]]
    np.testing.assert_array_equal(pts, run.predicted[k][:, :2])
    assert ents["footprint"]["cylinders"][0]["size"]["x"] == 2 * run.problem.radius
    # LocationFix converts back to the ENU position with pymap3d's inverse
    _, fix = log.topic("/uav/fix")[k]
    e, n, u = pymap3d.geodetic2enu(fix["latitude"], fix["longitude"], fix["altitude"], *ORIGIN)
    np.testing.assert_allclose([e, n, u], [*run.states[k, :2], 10.0], atol=1e-6)
    _, geo = log.topic("/plan/geojson")[-1]
    features = json.loads(geo["geojson"])["features"]
    names = [f["properties"]["name"] for f in features]
    assert names[0] == "area" and "path" in names and "no-fly circle 1" in names
    ring = np.array(features[0]["geometry"]["coordinates"][0])
    assert ring.shape == (5, 2) and np.array_equal(ring[0], ring[-1])  # closed [lon, lat]
    e0, n0, _ = pymap3d.geodetic2enu(ring[2, 1], ring[2, 0], ORIGIN[2], *ORIGIN)
    np.testing.assert_allclose([e0, n0], [10.0, 9.0], atol=1e-6)


# The console script of pymcap-cli (a test extra) sits beside the interpreter running the
# tests, whether or not that virtualenv is activated.
PYMCAP_CLI = Path(sys.executable).parent / "pymcap-cli"


def test_pymcap_cli_doctor_passes(run, tmp_path: Path) -> None:
    proc = subprocess.run([PYMCAP_CLI, "doctor", str(run.path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # and it does look: the same log followed by stray bytes is an error to it
    bad = tmp_path / "stray.mcap"
    bad.write_bytes(run.path.read_bytes() + b"stray")
    proc = subprocess.run([PYMCAP_CLI, "doctor", str(bad)], capture_output=True, text=True)
    assert proc.returncode != 0, proc.stdout + proc.stderr


def test_identical_runs_write_identical_files(tmp_path: Path) -> None:
    a = write_synthetic_run(tmp_path / "a", record_wall_time=False, steps=30)
    b = write_synthetic_run(tmp_path / "b", record_wall_time=False, steps=30)
    assert a.path.read_bytes() == b.path.read_bytes()
    c = write_synthetic_run(tmp_path / "c", record_wall_time=False, steps=30, seed=1)
    assert c.path.read_bytes() != a.path.read_bytes()


def test_without_origin_no_geodetic_topics(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path, origin=None, steps=12)
    log = read_run(run.path)
    assert "/uav/fix" not in log.messages and "/plan/geojson" not in log.messages
    assert log.origin is None and len(log.trajectory) == 12


def test_chunks_are_written_as_the_run_goes(tmp_path: Path) -> None:
    """Every second of simulation time is flushed as a chunk: at least T / flush_period."""
    run = write_synthetic_run(tmp_path, steps=40)
    with open(run.path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 4


def test_covariance_ellipse_lies_on_the_confidence_contour() -> None:
    from scipy.stats import chi2

    from uavmission.recording.messages import covariance_ellipse

    mean, cov = np.array([2.0, -1.0]), np.array([[2.0, 0.7], [0.7, 0.5]])
    pts = covariance_ellipse(mean, cov, 0.95, n=30)
    d = pts - mean
    maha = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)
    np.testing.assert_allclose(maha, chi2.ppf(0.95, 2), rtol=1e-12)
    # the polygon's area approaches the ellipse's pi q sqrt(det Sigma)
    fine = covariance_ellipse(mean, cov, 0.95, n=2000) - mean
    area = 0.5 * abs(
        np.sum(fine[:, 0] * np.roll(fine[:, 1], -1) - np.roll(fine[:, 0], -1) * fine[:, 1])
    )
    assert area == pytest.approx(np.pi * chi2.ppf(0.95, 2) * np.sqrt(np.linalg.det(cov)), rel=1e-5)


def test_large_maps_are_logged_as_block_sums(tmp_path: Path) -> None:
    from uavmission.recording import RunRecorder
    from uavmission.recording.recorder import block_sum

    from .synthetic import small_problem

    p = small_problem()
    full = CoverageGrid(p.mixture, p.bounds, p.cell_size, p.radius).mass  # (36, 40)
    coarse, f = block_sum(full, 16)
    assert f == 3 and coarse.shape == (12, 14)
    brute = np.zeros((12, 14))
    for j in range(36):
        for i in range(40):
            brute[j // 3, i // 3] += full[j, i]
    np.testing.assert_allclose(coarse, brute, rtol=1e-12)
    assert block_sum(full, 40) == (full, 1)

    with RunRecorder(
        tmp_path / "run.mcap", mission_text="m", mission_name="x", metadata={},
        problem=p, origin=None, map_max_side=16,
    ):  # fmt: skip
        pass
    prior = read_run(tmp_path).grids[0]
    assert prior.mass.shape == (12, 14) and prior.cell == pytest.approx(0.75)
    np.testing.assert_allclose(prior.mass, brute, rtol=0, atol=brute.max() / 65535)
