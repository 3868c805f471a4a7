"""``plan`` and ``export-waypoints`` of fleet missions, checked against the rows written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from uavmission.api.export import ExportOptions, export_waypoints
from uavmission.api.fleet import polyline_gap, read_fleet_csv
from uavmission.api.plan import run_plan
from uavmission.config.loader import load_mission_text
from uavmission.core.coverage import CoverageGrid
from uavmission.errors import InputError
from uavmission.planners.problem import coverage_problem
from uavmission.runner.fleet import segment_distance

MISSIONS = Path(__file__).parents[2] / "missions"
EX4 = (MISSIONS / "coverage-example-4.yaml").read_text()
SYMMETRIC = """\
name: symmetric two-peak map
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area: {box: {min: [0.0, 0.0], max: [20.0, 10.0]}}
map:
  components:
    - {weight: 0.5, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
    - {weight: 0.5, mean: [15.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 8.0}
fleet:
  separation: 2.0
  coordination: jacobi
  vehicles:
    - {name: west, start: {position: [1.0, 1.0]}}
    - {name: east, start: {position: [19.0, 1.0]}}
"""


def _with_duration(text: str, seconds: float) -> str:
    return text.replace("duration: 30.0", f"duration: {seconds}")


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_a_fleet_of_one_is_the_single_vehicle_run(tmp_path: Path) -> None:
    single_text = _with_duration(EX4, 3.0)
    fleet_text = single_text + ("fleet:\n  separation: 2.0\n  vehicles:\n"
                                "    - {name: uav, start: {position: [1.0, 1.0]}}\n")
    single = run_plan(load_mission_text(single_text, "s.yaml"), tmp_path / "s", record=False)
    fleet = run_plan(load_mission_text(fleet_text, "f.yaml"), tmp_path / "f", record=False)
    head_s, rows_s = _rows(single.paths.trajectory)
    head_f, rows_f = _rows(fleet.paths.trajectory)
    assert head_f == ["vehicle", *head_s]
    assert {r[0] for r in rows_f} == {"uav"}
    assert [r[1:] for r in rows_f] == rows_s  # the same numbers, to the last digit
    assert fleet.summary["coverage_final"] == single.summary["coverage_final"]
    assert fleet.summary["vehicles"][0]["coverage_contribution"] == pytest.approx(
        single.summary["coverage_final"])


def test_mirrored_starts_on_a_symmetric_map_cover_mirrored_halves(tmp_path: Path) -> None:
    run = run_plan(load_mission_text(SYMMETRIC, "sym.yaml"), tmp_path / "run", record=False)
    trajs = read_fleet_csv(run.paths.trajectory)
    west, east = trajs["west"].states[:, :2], trajs["east"].states[:, :2]
    assert np.mean(west[:, 0] < 10.0) > 0.95 and np.mean(east[:, 0] > 10.0) > 0.95
    # the two halves are mirror images: each vehicle covers about half of the mass
    a, b = (v["coverage_contribution"] for v in run.summary["vehicles"])
    assert a == pytest.approx(b, rel=0.1)
    # (the paths are not exact mirror images: the first guess is turned by 7° the same
    # way for both, so their spirals turn the same way)
    # the fleet's coverage column is recomputed from both paths with their footprints
    mission = load_mission_text(SYMMETRIC).mission
    problem = coverage_problem(mission)
    grid = CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, 1.0)
    h = []
    for k in range(len(west)):  # row k: H of every position up to and including k
        grid.add(west[k])
        grid.add(east[k])
        h.append(grid.covered_mass)
    np.testing.assert_allclose(trajs["west"].coverage, np.array(h), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(trajs["west"].coverage, trajs["east"].coverage)


def _pairwise_min(trajs: dict) -> float:
    names = list(trajs)
    best = np.inf
    for j, b in enumerate(names):
        for a in names[:j]:
            pa, pb = trajs[a].states[:, :2], trajs[b].states[:, :2]
            best = min(best, float(np.min(np.hypot(*(pa - pb).T))))
            for k in range(len(pa) - 1):
                best = min(best, segment_distance(pa[k], pa[k + 1], pb[k], pb[k + 1]))
    return best


@pytest.fixture(scope="module")
def lossy_run(tmp_path_factory) -> tuple[Path, dict]:
    text = _with_duration((MISSIONS / "fleet-example-4-3.yaml").read_text(), 10.0)
    text = text.replace("loss: 0.0", "loss: 0.3")
    out = tmp_path_factory.mktemp("fleet") / "run"
    run = run_plan(load_mission_text(text, "f3.yaml"), out)
    return out, run.summary


def test_separation_kept_flown_and_predicted_under_comms_loss(lossy_run) -> None:
    out, summary = lossy_run
    fleet = summary["fleet"]
    assert fleet["comms"]["lost"] > 0.2 * fleet["comms"]["messages"]
    assert fleet["separation_violations"] == 0
    assert fleet["predicted_separation_violations"] == 0
    assert fleet["min_separation_predicted"] >= 2.0
    trajs = read_fleet_csv(out / "trajectory.csv")
    assert set(trajs) == {"a", "b", "c"}
    flown = _pairwise_min(trajs)
    assert flown >= 2.0
    assert fleet["min_separation_segments"] == pytest.approx(flown, abs=1e-9)
    for v in summary["vehicles"]:
        path = trajs[v["name"]].states[:, :2]
        assert v["distance_m"] == pytest.approx(float(np.sum(np.hypot(*np.diff(path, axis=0).T))))
    assert sum(v["coverage_contribution"] for v in summary["vehicles"]) == pytest.approx(
        summary["coverage_final"])


def test_run_log_has_per_vehicle_topics(lossy_run) -> None:
    from mcap.reader import make_reader

    out, _ = lossy_run
    with (out / "run.mcap").open("rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    for name in "abc":
        assert {f"/uav/{name}/pose", f"/plan/{name}/horizon"} <= topics


def test_per_vehicle_exports_load_with_pymavlink(lossy_run) -> None:
    out, summary = lossy_run
    result = export_waypoints(out, ExportOptions(formats=["qgc-wpl", "qgc-plan"], every=0.1))
    names = [p.name for p in result.files]
    assert names == [f"mission-{v}{s}" for v in "abc" for s in (".waypoints", ".plan")]
    trajs = read_fleet_csv(out / "trajectory.csv")
    for v in "abc":
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(out / f"mission-{v}.waypoints"))
        assert n == loader.count() > 10
        plan = json.loads((out / f"mission-{v}.plan").read_text())
        assert plan["mission"]["items"]
        # the waypoints follow this vehicle's own plan
        alt = [loader.wp(i).z for i in range(loader.count()) if loader.wp(i).command == 16]
        expected = next(m["altitude"] for m in summary["vehicles"] if m["name"] == v)
        assert alt and all(a == pytest.approx(expected) for a in alt[1:])
        assert len(trajs[v]) > 2


def test_polyline_gap_matches_dense_sampling() -> None:
    rng = np.random.default_rng(5)
    ta = np.sort(rng.uniform(0, 10, 7))
    tb = np.sort(rng.uniform(1, 9, 5))
    pa, pb = rng.normal(size=(7, 2)) * 4, rng.normal(size=(5, 2)) * 4
    t = np.linspace(0, 10, 200001)
    a = np.stack([np.interp(t, ta, pa[:, 0]), np.interp(t, ta, pa[:, 1])], axis=1)
    b = np.stack([np.interp(t, tb, pb[:, 0]), np.interp(t, tb, pb[:, 1])], axis=1)
    d, _ = polyline_gap(ta, pa, tb, pb)
    assert d == pytest.approx(float(np.min(np.hypot(*(a - b).T))), abs=1e-4)


@pytest.mark.parametrize("kwargs, field", [({"mode": "offline"}, "mode"),
                                           ({"start": (2.0, 2.0)}, "start")])
def test_plan_refuses_what_a_fleet_does_not_support(tmp_path: Path, kwargs: dict,
                                                    field: str) -> None:
    loaded = load_mission_text((MISSIONS / "fleet-example-4-2.yaml").read_text(), "f.yaml")
    with pytest.raises(InputError) as err:
        run_plan(loaded, tmp_path / "run", **kwargs)
    assert [p.path for p in err.value.problems] == [field]
    assert not (tmp_path / "run").exists()


def test_report_draws_every_vehicle_and_the_separation(lossy_run, tmp_path: Path) -> None:
    import csv

    from uavmission.api.report import build_report
    from uavmission.recording.reader import read_run
    from uavmission.report.fleet import vehicle_paths

    out, summary = lossy_run
    result = build_report([out], tmp_path / "report")
    names = {p.stem for p in result.figures}
    assert {"fleet_paths", "fleet_separation"} <= names
    (row,) = result.runs
    assert row.coverage_at["T"] == pytest.approx(summary["coverage_final"], abs=1e-9)
    # the logged paths are trajectory.csv's rows, vehicle by vehicle
    paths = vehicle_paths(read_run(out))
    with (out / "trajectory.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(paths) == sorted({r["vehicle"] for r in rows})
    for name, (_, xy) in paths.items():
        mine = np.array([[float(r["x"]), float(r["y"])] for r in rows if r["vehicle"] == name])
        np.testing.assert_allclose(xy, mine, atol=1e-9)
