"""``simulate`` of fleet missions: every vehicle flown, checked against the rows written,
the log read back and quantities recomputed independently."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from uavmission.api.export import ExportOptions, export_waypoints
from uavmission.api.fleet import read_fleet_csv, read_fleet_reference
from uavmission.api.fleet_simulate import SEPARATION_WIDENING, vehicle_seeds
from uavmission.api.simulate import SimulateOptions, run_simulate, simulation_settings
from uavmission.config.loader import load_mission_text
from uavmission.config.simulation import keep_in_margin
from uavmission.core.coverage import CoverageGrid
from uavmission.disturbances.gps import make_gps_error
from uavmission.errors import InputError
from uavmission.planners.problem import coverage_problem
from uavmission.runner.fleet import segment_distance
from uavmission.runner.sinks import csv_columns

MISSIONS = Path(__file__).parents[2] / "missions"
EX4 = (MISSIONS / "coverage-example-4.yaml").read_text()
# two vehicles drawn to one peak: they must come close and keep their separation
CONTEST = """\
name: two vehicles, one peak
vehicle: {max_speed: 3.0, max_accel: 3.0, altitude: 10.0}
sensor: {footprint_radius: 1.0}
start: {position: [5.0, 4.0]}
area: {box: {min: [0.0, 0.0], max: [20.0, 16.0]}}
map:
  components:
    - {weight: 1.0, mean: [10.0, 9.0], covariance: [[3.0, 0.0], [0.0, 3.0]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 3.0}
origin: {lat: 38.6523, lon: -8.2185, alt: 240.0}
fleet:
  separation: 2.0
  comms: {period: 0.1, loss: 0.3, seed: 3}
  vehicles:
    - {name: a, start: {position: [5.0, 4.0]}}
    - {name: b, start: {position: [15.0, 4.0]}, footprint_radius: 1.5, altitude: 12.0}
"""
QUAD = SimulateOptions(plant="quadrotor", wind_speed=3.0, gps="gps", seed=1, timing=False)


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _by_vehicle(path: Path) -> dict[str, list[dict[str, float]]]:
    with path.open(newline="") as fh:
        out: dict[str, list[dict[str, float]]] = {}
        for r in csv.DictReader(fh):
            out.setdefault(r.pop("vehicle"), []).append({k: float(v) for k, v in r.items()})
    return out


def test_a_fleet_of_one_simulated_is_the_single_vehicle_simulate(tmp_path: Path) -> None:
    single = EX4.replace("duration: 30.0", "duration: 2.0")
    fleet = single + ("fleet:\n  separation: 2.0\n  vehicles:\n"
                      "    - {name: uav, start: {position: [1.0, 1.0]}}\n")
    opts = SimulateOptions(plant="quadrotor", wind_speed=3.0, turbulence="light", gps="gps",
                           seed=4, timing=False, record=False)
    s = run_simulate(load_mission_text(single, "s.yaml"), tmp_path / "s", opts)
    f = run_simulate(load_mission_text(fleet, "f.yaml"), tmp_path / "f", opts)
    head_s, rows_s = _rows(tmp_path / "s" / "trajectory.csv")
    head_f, rows_f = _rows(tmp_path / "f" / "trajectory.csv")
    assert head_f == ["vehicle", *head_s]
    assert {r[0] for r in rows_f} == {"uav"}
    assert [r[1:] for r in rows_f] == rows_s  # the same flight, to the last digit
    (v,) = f.summary["vehicles"]
    assert v["seed"] == 4
    for key in ("tracking_error_m", "navigation_error_m", "violations", "min_altitude_m",
                "max_tilt_deg", "planner_area_clips"):
        assert v[key] == s.summary[key], key
    assert f.summary["coverage_final"] == s.summary["coverage_final"]
    assert f.summary["navigation_margin_m"] == s.summary["navigation_margin_m"]


@pytest.fixture(scope="module")
def contest(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("fleet-sim") / "run"
    run = run_simulate(load_mission_text(CONTEST, "contest.yaml"), out, QUAD)
    return out, run.summary


def test_csv_and_summary_structure(contest) -> None:
    out, summary = contest
    head, rows = _rows(out / "trajectory.csv")
    assert head == ["vehicle", *csv_columns(flown=True, n_motors=4)]
    steps = summary["steps"]
    assert steps == summary["planned_steps"] == 30
    assert [r[0] for r in rows] == ["a", "b"] * (steps + 1)  # one row per vehicle per sample
    per = _by_vehicle(out / "trajectory.csv")
    # the coverage column is the fleet's: the same on both rows of a sample, and equal to
    # H recomputed from both true paths with each vehicle's own footprint radius
    np.testing.assert_array_equal([r["coverage"] for r in per["a"]],
                                  [r["coverage"] for r in per["b"]])
    problem = coverage_problem(load_mission_text(CONTEST).mission)
    grids = {r: CoverageGrid(problem.mixture, problem.bounds, problem.cell_size, r)
             for r in (1.0, 1.5)}
    grids[1.5].covered = grids[1.0].covered
    h, mass = [], 0.0
    for ra, rb in zip(per["a"], per["b"], strict=True):  # row k: every position up to k
        mass += grids[1.0].add(np.array([ra["x"], ra["y"]]))
        mass += grids[1.5].add(np.array([rb["x"], rb["y"]]))
        h.append(mass)
    np.testing.assert_allclose([r["coverage"] for r in per["a"]], h, rtol=1e-12, atol=1e-15)
    assert summary["plant"] == "quadrotor" and summary["mode"] == "simulate"
    names = [v["name"] for v in summary["vehicles"]]
    assert names == ["a", "b"]
    for v in summary["vehicles"]:
        path = np.array([[r["x"], r["y"]] for r in per[v["name"]]])
        assert v["distance_m"] == pytest.approx(float(np.sum(np.hypot(*np.diff(path, axis=0).T))))
        for key in ("coverage_contribution", "min_separation_m", "solve_time_ms",
                    "tracking_error_m", "navigation_error_m", "violations", "seed"):
            assert key in v
        # the true altitude is the vehicle's own layer (its band judges it)
        z = np.array([r["z"] for r in per[v["name"]]])
        alt = 12.0 if v["name"] == "b" else 10.0
        assert v["altitude_band_m"] == pytest.approx([alt - 1.5, alt + 1.5])
        assert abs(float(np.median(z)) - alt) < 0.5
    assert sum(v["coverage_contribution"] for v in summary["vehicles"]) == pytest.approx(
        summary["coverage_final"])


def test_flown_separation_is_kept_on_every_sample_under_comms_loss(contest) -> None:
    out, summary = contest
    fleet = summary["fleet"]
    assert fleet["comms"]["lost"] > 0.15 * fleet["comms"]["messages"]
    per = _by_vehicle(out / "trajectory.csv")
    a = np.array([[r["x"], r["y"]] for r in per["a"]])
    b = np.array([[r["x"], r["y"]] for r in per["b"]])
    gaps = np.hypot(*(a - b).T)
    assert np.all(gaps >= 2.0)  # every flown (true) sample
    segs = min(segment_distance(a[k], a[k + 1], b[k], b[k + 1]) for k in range(len(a) - 1))
    assert segs >= 2.0
    assert fleet["separation"] == 2.0 and fleet["separation_violations"] == 0
    assert fleet["min_separation_flown"] == pytest.approx(float(gaps.min()), abs=1e-12)
    assert fleet["min_separation_segments"] == pytest.approx(segs, abs=1e-9)
    # the planners kept √2 × the keep-in margin more between their estimates' plans
    sim = simulation_settings(load_mission_text(CONTEST), QUAD)
    margin = keep_in_margin(sim)
    assert summary["navigation_margin_m"] == pytest.approx(margin)
    assert fleet["separation_planned"] == pytest.approx(2.0 + SEPARATION_WIDENING * margin)
    # ... and they did come close: the constraint was active in this run
    assert float(gaps.min()) < 2.0 + 2 * SEPARATION_WIDENING * margin


def test_each_vehicle_has_its_own_reproducible_gps_stream(contest, tmp_path: Path) -> None:
    out, summary = contest
    per = _by_vehicle(out / "trajectory.csv")
    loaded = load_mission_text(CONTEST)
    sim = simulation_settings(loaded, QUAD)
    seeds = vehicle_seeds(1, 2)
    assert [v["seed"] for v in summary["vehicles"]] == seeds and seeds[0] == 1
    assert len(set(seeds)) == 2
    errors = {}
    for name, seed in zip("ab", seeds, strict=True):
        nav = make_gps_error(3.0 + 0.1, None, sim.gps.error_profile(), seed=seed,
                             height=sim.height.profile())
        rows = per[name]
        expected = np.array([nav.at(r["t"])[:2] for r in rows])
        got = np.array([[r["est_x"] - r["x"], r["est_y"] - r["y"]] for r in rows])
        np.testing.assert_allclose(got, expected, atol=1e-9)  # the estimate = truth + its stream
        errors[name] = got
    # the two streams differ (not one error shared by the fleet)
    assert np.max(np.abs(errors["a"] - errors["b"])) > 0.1
    # the same mission and seed fly the same again (here on the double integrator, cheap)
    di = SimulateOptions(plant="double-integrator", gps="rtk", seed=7, timing=False,
                         record=False, duration=2.0)
    for name in ("r1", "r2"):
        run_simulate(load_mission_text(CONTEST), tmp_path / name, di)
    assert ((tmp_path / "r1" / "trajectory.csv").read_bytes()
            == (tmp_path / "r2" / "trajectory.csv").read_bytes())
    other = SimulateOptions(plant="double-integrator", gps="rtk", seed=8, timing=False,
                            record=False, duration=2.0)
    run_simulate(load_mission_text(CONTEST), tmp_path / "r3", other)
    assert ((tmp_path / "r1" / "trajectory.csv").read_bytes()
            != (tmp_path / "r3" / "trajectory.csv").read_bytes())


def test_run_log_read_back_per_vehicle(contest) -> None:
    from uavmission.recording.reader import read_run

    out, summary = contest
    log = read_run(out)
    per = _by_vehicle(out / "trajectory.csv")
    for name in "ab":
        rows = per[name]
        pose = log.topic(f"/uav/{name}/pose")
        est = log.topic(f"/uav/{name}/estimate")
        assert len(pose) == len(est) == len(rows)
        np.testing.assert_allclose([[m["pose"]["position"][c] for c in "xyz"] for _, m in pose],
                                   [[r["x"], r["y"], r["z"]] for r in rows], atol=1e-9)
        np.testing.assert_allclose([[m["pose"]["position"][c] for c in "xyz"] for _, m in est],
                                   [[r["est_x"], r["est_y"], r["est_z"]] for r in rows],
                                   atol=1e-9)
        metrics = log.topic(f"/uav/{name}/metrics")
        assert [m["ref_z"] for _, m in metrics] == pytest.approx([r["ref_z"] for r in rows])
        for topic in ("attitude", "reference", "motors", "wind"):
            assert len(log.topic(f"/uav/{name}/{topic}")) == len(rows)
        assert len(log.topic(f"/plan/{name}/horizon")) == len(rows)
    # the frame tree: world -> every vehicle, every sample
    children = {m["child_frame_id"] for _, m in log.topic("/tf")}
    assert children == {"a", "b"}
    assert {m["parent_frame_id"] for _, m in log.topic("/tf")} == {"world"}
    fm = log.topic("/fleet/metrics")
    assert len(fm) == summary["steps"] + 1
    assert min(m["min_distance"] for _, m in fm) == pytest.approx(
        summary["fleet"]["min_separation_flown"])
    info = json.loads(log.settings["fleet"])
    assert info["radii"] == [1.0, 1.5] and info["separation"] == 2.0


def test_report_of_a_fleet_simulate_run(contest, tmp_path: Path) -> None:
    from uavmission.api.report import build_report
    from uavmission.recording.reader import read_run
    from uavmission.report.fleet import vehicle_radii
    from uavmission.report.map_page import available, map_layers

    out, summary = contest
    result = build_report([out], tmp_path / "report")
    names = {p.stem for p in result.figures}
    assert {"fleet_paths", "fleet_footprints", "fleet_separation", "fleet_errors"} <= names
    (row,) = result.runs
    assert row.coverage_at["T"] == pytest.approx(summary["coverage_final"], abs=1e-9)
    # the summary row counts every vehicle's solves and true positions
    assert row.solver_failures == summary["solver_failures"]
    assert row.violations == summary["area_violations"]
    log = read_run(out)
    assert vehicle_radii(log) == {"a": 1.0, "b": 1.5}
    if not available():
        pytest.skip("folium/shapely not installed: no map page")
    import pymap3d

    layers = map_layers(log)
    per = _by_vehicle(out / "trajectory.csv")
    lat0, lon0, h0 = log.origin
    # each vehicle's footprint union reaches its own radius from its path, no more
    for shape, name, r in zip(layers["footprints"], "ab", (1.0, 1.5), strict=True):
        ll = np.array(shape["latlon"])
        e, n, _ = pymap3d.geodetic2enu(ll[:, 0], ll[:, 1], 0.0, lat0, lon0, h0)
        path = np.array([[q["x"], q["y"]] for q in per[name]])
        d = np.min(np.hypot(e[:, None] - path[None, :, 0], n[:, None] - path[None, :, 1]),
                   axis=1)
        assert d.max() == pytest.approx(r, abs=0.02)


def test_export_writes_one_file_per_vehicle_from_its_reference(contest, tmp_path: Path
                                                                ) -> None:
    out, summary = contest
    base = tmp_path / "m"
    result = export_waypoints(out, ExportOptions(formats=["qgc-plan", "csv"], every=0.5,
                                                 base=str(base)))
    assert [p.name for p in result.files] == ["m-a.plan", "m-a.csv", "m-b.plan", "m-b.csv"]
    refs = read_fleet_reference(out / "trajectory.csv")
    for name, alt in (("a", 10.0), ("b", 12.0)):
        plan = json.loads((tmp_path / f"m-{name}.plan").read_text())
        alts = [it["params"][6] for it in plan["mission"]["items"] if it.get("command") == 16]
        assert alts and all(a == pytest.approx(alt) for a in alts)
        with (tmp_path / f"m-{name}.csv").open() as fh:
            wps = list(csv.DictReader(fh))
        # the waypoints lie on this vehicle's planned reference, not on its flown path
        ref = refs[name].states[:, :2]
        xy = np.array([[float(w["x"]), float(w["y"])] for w in wps])
        d = np.min(np.hypot(xy[:, None, 0] - ref[None, :, 0], xy[:, None, 1] - ref[None, :, 1]),
                   axis=1)
        assert d.max() < 1e-6
    flown = export_waypoints(out, ExportOptions(formats=["csv"], base=str(tmp_path / "f"),
                                                source="flown"))
    assert [p.name for p in flown.files] == ["f-a.csv", "f-b.csv"]
    assert set(read_fleet_csv(out / "trajectory.csv")) == {"a", "b"}


def test_starts_closer_than_the_widened_separation_are_refused(tmp_path: Path) -> None:
    close = CONTEST.replace("position: [15.0, 4.0]", "position: [9.0, 4.0]")
    with pytest.raises(InputError) as err:
        run_simulate(load_mission_text(close, "close.yaml"), tmp_path / "run", QUAD)
    (p,) = err.value.problems
    assert p.file == "close.yaml" and p.path == "fleet.vehicles[1].start.position"
    assert "4 m from 'a'" in p.message
    assert not (tmp_path / "run").exists()
    # without a navigation error the double integrator keeps only the mission's 2 m
    di = SimulateOptions(plant="double-integrator", gps="none", seed=1, timing=False,
                         record=False, duration=2.0)
    run = run_simulate(load_mission_text(close, "close.yaml"), tmp_path / "di", di)
    assert run.summary["fleet"]["separation_planned"] == 2.0


def test_a_flown_pair_below_the_separation_is_shown_not_only_counted() -> None:
    from uavmission.api.fleet import fleet_planner
    from uavmission.cli._common import fleet_rows, strict_failure
    from uavmission.runner.fleet import FleetLoop
    from uavmission.runner.sinks import EventList

    mission = load_mission_text(CONTEST).mission
    problem = coverage_problem(mission)
    fleet = fleet_planner(mission, mission.planner)
    events = EventList()
    loop = FleetLoop(fleet, problem, separation=2.0, sinks=[events])
    far = [np.array([5.0, 4.0, 0.0, 0.0]), np.array([15.0, 4.0, 0.0, 0.0])]
    near = [np.array([5.0, 4.0, 0.0, 0.0]), np.array([6.5, 4.0, 0.0, 0.0])]
    loop._measure_flown(near, far, 1.5)
    loop._measure_flown(near, near, 1.6)
    assert loop.sep.violations == 2 and loop.sep.first_violation_s == 1.5
    (event,) = events.events  # the first sample of the pair is logged, with the distance
    assert event[1] == "warning" and "a and b are 1.50 m apart" in event[2]
    summary = {"fleet": {"vehicles": 2, "separation": 2.0, "coordination": "gauss-seidel",
                         "comms": {"lost": 0, "messages": 10}, "min_separation_flown": 1.5,
                         "separation_violations": 2, "first_separation_violation_s": 1.5},
               "vehicles": [{"name": "a", "coverage_contribution": 0.1, "distance_m": 1.0,
                             "min_separation_m": 1.5}]}
    rows = dict(fleet_rows(summary))
    assert "1.50 m" in rows["separation (true positions)"]
    assert rows["separation (true positions)"].endswith("first at 1.5 s  <- VIOLATION")
    assert strict_failure(summary) == 1  # --strict fails on it, as on the area's


def test_cli_simulate_prints_the_fleet(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from uavmission.cli import app

    mission = tmp_path / "contest.yaml"
    mission.write_text(CONTEST)
    res = CliRunner().invoke(app, ["simulate", str(mission), "-o", str(tmp_path / "run"),
                                   "--plant", "double-integrator", "--gps", "rtk",
                                   "--duration", "2", "--strict", "--no-timing"])
    assert res.exit_code == 0, res.output
    assert "separation (true positions)" in res.output
    assert "vehicle a" in res.output and "vehicle b" in res.output
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["fleet"]["separation_violations"] == 0


def test_a_fleet_stopped_during_setup_still_writes_its_folder(tmp_path: Path,
                                                              monkeypatch) -> None:
    from uavmission.planners.fleet import FleetPlanner

    def interrupted(self, problem):
        raise KeyboardInterrupt

    monkeypatch.setattr(FleetPlanner, "reset", interrupted)
    run = run_simulate(load_mission_text(CONTEST, "c.yaml"), tmp_path / "run", QUAD)
    assert run.interrupted and run.summary["status"] == "interrupted"
    per = _by_vehicle(tmp_path / "run" / "trajectory.csv")
    assert sorted(per) == ["a", "b"]
    for name, start in (("a", (5.0, 4.0)), ("b", (15.0, 4.0))):
        (row,) = per[name]  # the closing row: the start, held
        assert (row["x"], row["y"]) == start and (row["ref_x"], row["ref_y"]) == start


def test_the_capped_separation_is_always_reachable_at_the_first_stage() -> None:
    from uavmission.planners.fleet import reachable_gap

    rng = np.random.default_rng(3)
    a_max, ts = 4.0, 0.1
    for _ in range(200):
        x = np.concatenate([rng.uniform(-5, 5, 2), rng.uniform(-4, 4, 2)])
        q1 = rng.uniform(-5, 5, 2)
        gap = reachable_gap(x, q1, a_max, ts)
        p1 = x[:2] + x[2:] * ts
        away = (p1 - q1) / max(float(np.hypot(*(p1 - q1))), 1e-12)
        # full acceleration away from the other's point keeps at least the capped gap
        reached = float(np.hypot(*(p1 + 0.5 * a_max * ts * ts * away - q1)))
        assert reached >= gap - 1e-12
        # and no control of at most a_max gets closer than it
        u = rng.normal(size=(64, 2))
        u *= a_max * rng.uniform(0, 1, (64, 1)) / np.hypot(*u.T)[:, None]
        nearest = np.min(np.hypot(*(p1 + 0.5 * u * ts * ts - q1).T))
        assert nearest >= gap - 1e-12
