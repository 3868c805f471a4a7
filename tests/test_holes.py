"""Non-convex areas, holes and non-convex no-fly polygons everywhere (issue 16, item 2).

Every check here is against Shapely's own answer on the mission's true shapes (in local
metres, or in lon/lat for the exports), never against the code's own geometry: the
planners' samples and predicted horizons, the lawnmower's cells, the navigation margin's
offsets, the exported waypoints and segments, the GeoJSON round trip and the guard.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from uavmission.cli import app
from uavmission.config.loader import load_mission, load_mission_text
from uavmission.core.discretise import double_integrator
from uavmission.core.trajectory import Trajectory
from uavmission.errors import InputError
from uavmission.exporters.build import build_export
from uavmission.exporters.geojson_exporter import geojson_document
from uavmission.planners import make_planner
from uavmission.planners.problem import coverage_problem, keep_in_problem
from uavmission.planners.shapes import convex_pieces, obstacle_pieces

L_AREA = [[0, 0], [24, 0], [24, 10], [10, 10], [10, 24], [0, 24]]
HOLE = [[3, 4], [7, 4], [7, 8], [3, 8]]
ZONE = [[15, 2], [19, 2], [19, 3], [16, 3], [16, 7], [15, 7]]  # an L: not convex
SMALL = f"""\
name: small L with a hole
vehicle: {{max_speed: 4.0, max_accel: 4.0, altitude: 15.0}}
sensor: {{footprint_radius: 1.0}}
start: {{position: [2.0, 2.0]}}
area:
  polygon: {L_AREA}
  holes: [{HOLE}]
no_fly:
  - name: pylon
    polygon: {ZONE}
map:
  components:
    - {{weight: 0.4, mean: [5, 9], covariance: [[6, 0], [0, 6]]}}
    - {{weight: 0.3, mean: [18, 5], covariance: [[5, 0], [0, 3]]}}
    - {{weight: 0.3, mean: [5, 18], covariance: [[3, 0], [0, 5]]}}
planner: {{kind: mpc, sample_time: 0.1, horizon: 15, duration: 4.0}}
origin: {{lat: 38.6523, lon: -8.2185, alt: 240.0}}
"""
AREA = shapely.Polygon(L_AREA, [HOLE])
BLOCKED = [shapely.Polygon(HOLE), shapely.Polygon(ZONE)]
TOL = 1e-6  # m: the constraints' own margin is 1e-6 m; rounding is no violation


def _outside_true_shapes(pts: np.ndarray) -> np.ndarray:
    """Mask of the points outside the area or inside the hole / zone (Shapely)."""
    x, y = pts[:, 0], pts[:, 1]
    bad = ~shapely.contains_xy(AREA.buffer(TOL), x, y)
    for poly in BLOCKED:
        bad |= shapely.contains_xy(poly.buffer(-TOL), x, y)
    return bad


def _fly(kind: str, steps: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Fly the small mission's planner on the nominal model: samples and horizons."""
    mission = load_mission_text(SMALL, file="small.yaml").mission
    problem = coverage_problem(mission, duration=steps * 0.1)
    planner = make_planner(mission.planner, kind)
    planner.reset(problem)
    A, B = double_integrator(problem.sample_time)
    x = problem.start.copy()
    samples, horizons = [x[:2]], []
    for _ in range(steps):
        res = planner.step(x)
        assert problem.envelope.check(x, res.control) is None
        horizons.append(np.asarray(res.predicted)[:, :2])
        x = A @ x + B @ res.control
        samples.append(x[:2])
    return np.array(samples), horizons


@pytest.mark.parametrize(("kind", "steps"), [("mpc", 40), ("greedy", 150), ("lawnmower", 200)])
def test_every_planner_keeps_samples_and_horizons_in_the_true_shapes(kind: str,
                                                                     steps: int) -> None:
    samples, horizons = _fly(kind, steps)
    assert not np.any(_outside_true_shapes(samples))
    assert not np.any(_outside_true_shapes(np.vstack(horizons)))
    # The straight chords between samples too (what an exported mission flies): none
    # crosses the hole or the zone.
    inner = [poly.buffer(-TOL) for poly in BLOCKED]
    chords = shapely.linestrings(np.stack([samples[:-1], samples[1:]], axis=1))
    assert not any(np.any(shapely.intersects(z, chords)) for z in inner)
    if kind == "mpc":  # ... and those of every predicted horizon
        for h in horizons:
            line = shapely.LineString(h)
            assert not any(z.intersects(line) for z in inner)
    # ... and it went somewhere: at least 2 m from the start.
    assert np.max(np.hypot(*(samples - samples[0]).T)) > 2.0


def test_the_mpc_runs_trajectory_stays_in_the_true_shapes(tmp_path: Path) -> None:
    mission = tmp_path / "small.yaml"
    mission.write_text(SMALL, encoding="utf-8")
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["plan", str(mission), "--duration", "3", "-o", str(out)])
    assert result.exit_code == 0, result.output
    with open(out / "trajectory.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    pts = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    assert len(pts) == 31
    assert not np.any(_outside_true_shapes(pts))
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    # The run's own count (holes judged as no-fly) agrees: nothing outside, nothing in.
    assert summary["violations"]["area"]["samples"] == 0
    assert summary["violations"]["no_fly"]["samples"] == 0


def test_lawnmower_cells_cover_the_free_space() -> None:
    mission = load_mission_text(SMALL, file="small.yaml").mission
    problem = coverage_problem(mission, duration=400.0)
    planner = make_planner(mission.planner, "lawnmower")
    planner.reset(problem)
    free = AREA.difference(BLOCKED[1])
    r = problem.radius
    swept = shapely.LineString(planner.path).buffer(r)
    covered = swept.intersection(free).area / free.area
    # Lanes are 2r' apart over the whole free space: what is left are thin strips where
    # the boundary steps between two lanes (measured 1.0 % here).
    assert covered > 0.98, covered
    # The cells' lanes lie in the free space; several cells (the hole and the zone split
    # the sweep lines).
    assert len(planner.cells) >= 3
    for cell in planner.cells:
        for y, (a, b) in cell:
            lane = shapely.LineString([(y, a), (y, b)] if planner.swapped else [(a, y), (b, y)])
            assert free.buffer(TOL).covers(lane)
    assert not np.any(_outside_true_shapes(planner.path))


def test_convex_pieces_are_convex_and_make_up_the_polygon() -> None:
    for ring in (ZONE, L_AREA, [[0, 0], [10, 0], [10, 10], [5, 3], [0, 10]]):
        poly = shapely.Polygon(ring)
        pieces = [shapely.Polygon(p) for p in convex_pieces(np.array(ring, float))]
        union = shapely.union_all(pieces)
        assert union.symmetric_difference(poly).area < 1e-9 * poly.area
        assert sum(p.area for p in pieces) == pytest.approx(poly.area, rel=1e-9)  # disjoint
        for p in pieces:
            assert p.convex_hull.area == pytest.approx(p.area, rel=1e-9)
    # The MPC's obstacles: the L area's pocket, the hole and the zone, as convex pieces
    # whose union is the convex hull minus the free space.
    pieces = obstacle_pieces(np.array(L_AREA, float), [np.array(HOLE, float)],
                             [np.array(ZONE, float)])
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    expect = AREA.convex_hull.difference(AREA.difference(BLOCKED[1]))
    assert union.symmetric_difference(expect).area < 1e-9


def test_the_navigation_margin_is_a_true_offset_and_a_splitting_margin_is_an_error() -> None:
    mission = load_mission_text(SMALL, file="small.yaml").mission
    problem = coverage_problem(mission)
    m = 0.5
    kept = keep_in_problem(problem, m)
    exact = AREA.buffer(-m, quad_segs=64)
    got = shapely.Polygon(kept.area, list(kept.holes))
    # Conservative (inside the exact offset) and close to it.
    assert exact.buffer(1e-9).covers(got)
    assert exact.area - got.area < 0.01 * exact.area
    zone = shapely.Polygon(kept.no_fly_polygons[0])
    assert zone.covers(BLOCKED[1].buffer(m, quad_segs=64).buffer(-1e-9))
    assert zone.area - BLOCKED[1].buffer(m, quad_segs=64).area < 0.02 * zone.area
    # Every point of the kept shapes is at least m from the mission's own boundaries.
    pts = np.array(got.exterior.coords)
    assert np.all(shapely.distance(AREA.exterior, shapely.points(pts)) >= m * (1 - 1e-9))
    with pytest.raises(InputError, match="splits the area|leaves nothing"):
        keep_in_problem(problem, 6.0)


def test_the_guard_refuses_a_step_into_a_hole() -> None:
    mission = load_mission_text(SMALL, file="small.yaml").mission
    env = coverage_problem(mission).envelope
    x = np.array([2.7, 6.0, 3.0, 0.0])  # 0.3 m west of the hole, flying east at 3 m/s
    # x⁺ = x + Ts v + Ts² u / 2: 0.31 m on with u = +2 (into the hole), 0.28 m with −4
    assert "inside hole 0" in env.check(x, np.array([2.0, 0.0]))
    assert env.check(x, np.array([-4.0, 0.0])) is None  # braking away is fine
    inside = np.array([3.2, 6.0, 0.0, 0.0])  # in the hole already (a gust), at rest
    assert env.check(inside, np.array([-1.0, 0.0])) is None  # the way out is allowed
    assert env.check(inside, np.array([4.0, 0.0])) is not None  # deeper is not
    # The notch of the L is outside the area.
    assert env.position_ok(np.array([15.0, 15.0])) == "outside the area"
    assert env.intrusion(np.array([5.0, 6.0]))[0] == "no_fly"


# ----------------------------------------------------------------------------- geographic
LAT0, LON0 = 38.6523, -8.2185
_A, _E2 = 6378137.0, 6.69437999014e-3
_S = math.sin(math.radians(LAT0))
M_LAT = _A * (1 - _E2) / (1 - _E2 * _S**2) ** 1.5 * math.pi / 180
M_LON = _A / math.sqrt(1 - _E2 * _S**2) * math.cos(math.radians(LAT0)) * math.pi / 180


def _ll(points: list[tuple[float, float]]) -> list[list[float]]:
    return [[LON0 + e / M_LON, LAT0 + n / M_LAT] for e, n in points]


GEO_L = _ll([(0, 0), (240, 0), (240, 100), (100, 100), (100, 240), (0, 240)])
GEO_HOLE = _ll([(30, 40), (70, 40), (70, 80), (30, 80)])
GEO_LINE = _ll([(-20, 150), (60, 150), (60, 160), (-20, 160)])


def _closed(r: list[list[float]]) -> list[list[float]]:
    return [*r, r[0]]


def _geo_mission(tmp_path: Path, duration: float = 60.0) -> Path:
    (tmp_path / "l.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "L"},
         "geometry": {"type": "Polygon",
                      "coordinates": [_closed(GEO_L), _closed(GEO_HOLE[::-1])]}}]}),
        encoding="utf-8")
    (tmp_path / "line.geojson").write_text(json.dumps({"type": "Feature", "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [_closed(GEO_LINE)]}}),
        encoding="utf-8")
    out = tmp_path / "m.yaml"
    result = CliRunner().invoke(app, [
        "mission", "new", "--area", str(tmp_path / "l.geojson"), "--no-fly",
        str(tmp_path / "line.geojson"), "--radius", "10", "--max-speed", "6", "--duration",
        str(duration), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


def _metres(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Flat-earth distance (m) between [lon, lat] rows (independent of pymap3d)."""
    return np.hypot((a[:, 0] - b[:, 0]) * M_LON, (a[:, 1] - b[:, 1]) * M_LAT)


def _same_ring(back: np.ndarray, original: list[list[float]]) -> None:
    orig = np.asarray(original, float)
    assert len(back) == len(orig)
    d = np.array([_metres(back, np.repeat(o[None], len(back), 0)).min() for o in orig])
    assert np.all(d < 0.01), d


def test_mission_new_keeps_the_holes_and_geojson_round_trips_within_a_centimetre(
        tmp_path: Path) -> None:
    path = _geo_mission(tmp_path)
    text = path.read_text(encoding="utf-8")
    assert "holes:" in text and "non-convex, 1 hole(s)" in text
    m = load_mission(path).mission
    assert len(m.area.holes) == 1
    t = np.array([0.0, 1.0])
    start = np.asarray(m.start.position, float)
    still = Trajectory(t=t, states=np.array([[*start, 0, 0], [*start, 0, 0]], float),
                       controls=np.zeros((2, 2)))
    doc = geojson_document(build_export(m, still, file=str(path)))
    [area] = [f for f in doc["features"] if f["properties"].get("kind") == "area"]
    outer, inner = (np.array(r)[:-1] for r in area["geometry"]["coordinates"])
    _same_ring(outer, GEO_L)
    _same_ring(inner, GEO_HOLE)
    # RFC 7946: exterior counter-clockwise, interior rings clockwise.
    assert shapely.LinearRing(outer).is_ccw and not shapely.LinearRing(inner).is_ccw


def test_exported_waypoints_and_segments_respect_the_source_polygons(tmp_path: Path) -> None:
    path = _geo_mission(tmp_path, duration=60.0)
    run = tmp_path / "run"
    result = CliRunner().invoke(app, ["plan", str(path), "--planner", "lawnmower",
                                      "-o", str(run)])
    assert result.exit_code == 0, result.output
    out = tmp_path / "export"
    result = CliRunner().invoke(app, ["export-waypoints", str(run), "-f", "qgc-plan", "-f",
                                      "geojson", "--end", "land", "-o", str(out)])
    assert result.exit_code == 0, result.output
    free = shapely.Polygon(GEO_L, [GEO_HOLE]).difference(shapely.Polygon(GEO_LINE))
    # 1 cm in degrees (the exporters' tolerance): lon/lat scaled to metres first.
    scale = np.array([M_LON, M_LAT])
    free_m = shapely.affinity.scale(free, M_LON, M_LAT, origin=(0, 0)).buffer(0.01)
    plan = json.loads(out.with_suffix(".plan").read_text(encoding="utf-8"))
    items = [it for it in plan["mission"]["items"] if it.get("command") == 16]
    pts = np.array([[it["params"][5], it["params"][4]] for it in items])  # lon, lat
    assert len(pts) > 5
    pts_m = pts * scale
    assert np.all(shapely.contains_xy(free_m, pts_m[:, 0], pts_m[:, 1]))
    for a, b in zip(pts_m[:-1], pts_m[1:], strict=True):
        assert free_m.covers(shapely.LineString([a, b]))
    fence = plan["geoFence"]["polygons"]
    assert [f["inclusion"] for f in fence] == [True, False, False]
    gj = json.loads(out.with_suffix(".geojson").read_text(encoding="utf-8"))
    wps = np.array([f["geometry"]["coordinates"] for f in gj["features"]
                    if f["properties"].get("kind") == "waypoint"]) * scale
    assert np.all(shapely.contains_xy(free_m, wps[:, 0], wps[:, 1]))


@pytest.mark.parametrize(("holes", "where", "needle"), [
    ("[[[30, 30], [40, 30], [40, 40], [30, 40]]]", "area.holes[0]", "not inside the area"),
    ("[[[1, 1], [6, 1], [6, 6], [1, 6]], [[5, 5], [8, 5], [8, 8], [5, 8]]]",
     "area.holes[1]", "overlaps"),
    ("[[[1, 1], [6, 6], [6, 1], [1, 6]]]", "area.holes[0]", "self-intersecting"),
    ("[[[-1, 1], [3, 1], [3, 3], [-1, 3]]]", "area.holes[0]", "not inside the area"),
])
def test_bad_holes_are_one_line_errors(tmp_path: Path, holes: str, where: str,
                                       needle: str) -> None:
    text = SMALL.replace(f"  holes: [{HOLE}]\n", f"  holes: {holes}\n")
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert str(path) in lines[0] and where in lines[0] and needle in lines[0]


WALL = """\
name: a wall between the start and the mass
vehicle: {max_speed: 4.0, max_accel: 4.0, altitude: 10.0}
sensor: {footprint_radius: 1.0}
start: {position: [2.0, 10.0]}
area:
  polygon: [[0, 0], [20, 0], [20, 20], [0, 20]]
  holes: [[[8, 2], [10, 2], [10, 18], [8, 18]]]
map:
  components:
    - {weight: 1.0, mean: [15.0, 10.0], covariance: [[1.0, 0.0], [0.0, 1.0]]}
planner: {kind: mpc, sample_time: 0.1, horizon: 15, duration: 15.0}
origin: {lat: 38.6523, lon: -8.2185, alt: 240.0}
"""


@pytest.mark.parametrize("detour", [True, False])
def test_the_mpc_goes_around_a_wall_to_the_mass_behind_it(tmp_path: Path, monkeypatch,
                                                          detour: bool) -> None:
    # All the mass lies behind a wall (a hole 16 m long). Pulled straight at it, the
    # plan wedges against the wall; aimed at the first corner of the shortest free path
    # (Shapely's geometry, the default), it goes round the wall's end and covers it.
    from uavmission.api.plan import run_plan
    from uavmission.planners import coverage_mpc

    if not detour:
        monkeypatch.setattr(coverage_mpc, "detour_paths", lambda problem: None)
    result = run_plan(load_mission_text(WALL), tmp_path / "run", record=False)
    with open(tmp_path / "run" / "trajectory.csv", encoding="utf-8") as f:
        pts = np.array([[float(r["x"]), float(r["y"])] for r in csv.DictReader(f)])
    wall = shapely.Polygon([[8, 2], [10, 2], [10, 18], [8, 18]])
    assert not any(wall.contains(shapely.Point(p)) for p in pts)
    behind = pts[:, 0] > 10.0
    if detour:
        assert behind.any() and result.summary["coverage_final"] > 0.9
        # It passed the wall's end, not through it: above y = 18 or below y = 2.
        crossing = pts[np.flatnonzero(behind)[0] - 1 : np.flatnonzero(behind)[0] + 1]
        assert np.all((crossing[:, 1] > 18.0) | (crossing[:, 1] < 2.0))
    else:
        assert result.summary["coverage_final"] < 0.1
