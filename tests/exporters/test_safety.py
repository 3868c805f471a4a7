"""Safety checks before writing: area, no-fly zones (waypoints and straight segments),
speed between waypoints, altitude. Brute-force references use matplotlib's independent
point-in-polygon and dense sampling."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from exporters.fixtures import (
    ellipse_trajectory,
    export_run,
    mission,
    mission_yaml,
    polyline_trajectory,
)
from uavmission.api.export import build_export
from uavmission.errors import InputError
from uavmission.exporters.safety import (
    MAX_PROBLEMS,
    TOLERANCE_M,
    Zone,
    check_waypoints,
    segment_depth,
)

U_SHAPE = np.array([[0, 0], [10, 0], [10, 10], [7, 10], [7, 3], [3, 3], [3, 10], [0, 10]], float)


def check(xy, *, t=None, alt=None, area=None, no_fly=(), max_speed=100.0, **kw):
    xy = np.asarray(xy, dtype=float)
    t = np.arange(len(xy), dtype=float) if t is None else np.asarray(t, float)
    alt = np.full(len(xy), 10.0) if alt is None else np.asarray(alt, float)
    return check_waypoints(xy, t, alt, area=area, no_fly=list(no_fly), max_speed=max_speed,
                           file="m.yaml", **kw)


def test_no_fly_zone_across_the_path_is_refused_naming_each_waypoint() -> None:
    m = mission(no_fly=["{name: tower, center: [50.0, 60.0], radius: 3.0}"])
    traj = ellipse_trajectory()
    with pytest.raises(InputError) as exc:
        build_export(m, traj, file="m.yaml")
    pos = traj.positions[::5]
    inside = np.flatnonzero(np.hypot(pos[:, 0] - 50, pos[:, 1] - 60) < 3.0 - TOLERANCE_M)
    assert len(inside) > 0
    problems = exc.value.problems
    assert all(p.file == "m.yaml" and p.path == "no_fly[0]" for p in problems)
    named = [p for p in problems if p.message.startswith("waypoint")]
    assert [int(p.message.split()[1]) for p in named] == inside.tolist()
    i = inside[0]
    assert f"({pos[i, 0]:.2f}, {pos[i, 1]:.2f}) m" in named[0].message
    assert "inside no-fly zone 'tower'" in named[0].message


def test_a_segment_through_a_circle_is_refused_even_with_both_ends_outside() -> None:
    tower = Zone("tower", "no_fly[0]", center=np.array([5.0, 0.5]), radius=1.0)
    (problem,) = check([[0, 0], [10, 0]], no_fly=[tower])
    assert "straight segment from waypoint 0 at (0.00, 0.00) m to waypoint 1" in problem.message
    assert "by 0.50 m near (5.00, 0.00) m" in problem.message
    assert check([[0, 0], [10, 0]], no_fly=[Zone("t", "no_fly[0]", center=np.array([5.0, 1.5]),
                                                 radius=1.0)]) == []


def test_a_segment_crossing_the_arms_of_a_non_convex_zone_is_refused() -> None:
    zone = Zone("u", "no_fly[0]", vertices=U_SHAPE)
    assert len(check([[-1, 5], [11, 5]], no_fly=[zone])) == 1
    assert check([[5, 5], [5, 9.5]], no_fly=[zone]) == []  # inside the notch: clear


def _brute_depth(p0, p1, v: np.ndarray) -> tuple[bool, float]:
    """Dense samples: any point inside (matplotlib), and the deepest one's boundary distance."""
    s = np.linspace(0, 1, 4001)[:, None]
    pts = p0 + s * (p1 - p0)
    inside = MplPath(v).contains_points(pts)
    if not inside.any():
        return False, 0.0
    a, b = v, np.roll(v, -1, axis=0)
    ab = b - a
    q = pts[inside][:, None, :] - a[None]
    u = np.clip(np.sum(q * ab, -1) / np.sum(ab * ab, -1), 0, 1)
    d = np.linalg.norm(q - u[..., None] * ab, axis=-1).min(axis=1)
    return True, float(d.max())


def test_segment_depth_matches_a_brute_force_reference() -> None:
    rng = np.random.default_rng(3)
    zone = Zone("u", "no_fly[0]", vertices=U_SHAPE)
    for _ in range(150):
        p0, p1 = rng.uniform(-2, 12, size=(2, 2))
        depth, _ = segment_depth(p0, p1, zone, outside=False)
        any_inside, brute = _brute_depth(p0, p1, U_SHAPE)
        if not any_inside:
            assert depth <= TOLERANCE_M
        else:  # sampling grids differ: agree to their spacing
            assert depth == pytest.approx(brute, abs=0.01)


def test_the_area_boundary_is_allowed_and_leaving_it_is_refused() -> None:
    area = Zone("area", "area", vertices=np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float))
    assert check([[0, 0], [10, 0], [10, 10 + 0.5 * TOLERANCE_M]], area=area) == []
    (problem,) = check([[5, 5], [12, 5], [5, 6]], area=area)
    assert problem.path == "area"
    assert problem.message.startswith("waypoint 1 at (12.00, 5.00) m is outside the area")
    assert "by 2.00 m" in problem.message


def test_speed_between_waypoints_is_limited_to_max_speed() -> None:
    xy = [[0, 0], [5, 0], [10, 0], [16, 0]]
    assert check(xy, max_speed=5.0, t=[0, 1, 2, 3.2]) == []  # exactly 5 m/s is fine
    (problem,) = check(xy, max_speed=5.0, t=[0, 1, 2, 3])
    assert problem.path == "vehicle.max_speed"
    assert problem.message.startswith("waypoint 3 at (16.00, 0.00) m")
    assert "6.000 m/s (6.00 m in 1.000 s), above vehicle.max_speed 5 m/s" in problem.message


def test_a_constant_speed_plan_at_max_speed_passes() -> None:
    m = mission(max_speed=5.0)
    traj = polyline_trajectory([[80, 40], [90, 40], [90, 70], [10, 70]], speed=5.0)
    export = build_export(m, traj, file="m.yaml", tolerance=0.1)
    assert len(export.waypoints) == 4  # RDP keeps exactly the corners


def test_altitude_must_be_positive() -> None:
    (problem,) = check([[0, 0], [1, 0]], alt=[10.0, 0.0])
    assert problem.path == "vehicle.altitude"
    assert problem.message.startswith("waypoint 1 at (1.00, 0.00) m: altitude 0.00 m")


def test_return_to_launch_leg_is_checked_only_when_flown() -> None:
    # Out along y = 40 and up; the straight way home cuts the zone between.
    traj = polyline_trajectory([[80, 40], [80, 70], [20, 70], [20, 40]], speed=3.0)
    m = mission(no_fly=["{name: pond, center: [50.0, 40.0], radius: 5.0}"])
    with pytest.raises(InputError) as exc:
        build_export(m, traj, file="m.yaml", end="rtl")
    (problem,) = exc.value.problems
    assert "return-to-launch leg" in problem.message and "--end land" in problem.message
    # The same mission passes when the flight ends where it is.
    build_export(m, traj, file="m.yaml", end="land")
    build_export(m, traj, file="m.yaml", end="hold")


def test_many_problems_are_capped(tmp_path: Path) -> None:
    text = mission_yaml(no_fly=["{name: big, center: [50.0, 40.0], radius: 28.0}"])
    with pytest.raises(InputError) as exc:
        export_run(tmp_path, mission_text=text)
    assert len(exc.value.problems) == MAX_PROBLEMS + 1
    assert "more safety problems; nothing was written" in exc.value.problems[-1].message
    written = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert written == ["mission.yaml", "trajectory.csv"]  # the run folder as it was


def _min_clearance(xy: np.ndarray, center: np.ndarray) -> float:
    """Brute force: the closest any straight segment between waypoints comes to ``center``."""
    s = np.linspace(0.0, 1.0, 401)[None, :, None]
    pts = xy[:-1, None, :] + s * (xy[1:, None, :] - xy[:-1, None, :])
    return float(np.min(np.linalg.norm(pts - center, axis=-1)))


def test_chords_cutting_a_zone_the_path_goes_round_get_extra_waypoints(tmp_path: Path) -> None:
    # The ellipse keeps >= 20 m from its centre; 2 s chords sag ~0.1 m inwards at the top.
    zone = "{name: pen, center: [50.0, 40.0], radius: 19.95}"
    m = mission(no_fly=[zone])
    traj = ellipse_trajectory()
    center = np.array([50.0, 40.0])
    plain = traj.positions[::20]
    assert _min_clearance(plain, center) < 19.95 - TOLERANCE_M  # the naive export would cut
    export = build_export(m, traj, file="m.yaml", every=2.0)
    assert export.added_for_safety > 0
    assert len(export.waypoints) == len(plain) + export.added_for_safety
    assert _min_clearance(export.waypoints.xy, center) >= 19.95 - TOLERANCE_M
    result = export_run(tmp_path, mission_text=mission_yaml(no_fly=[zone]), every=2.0)
    assert any("added" in note for note in result.notes)


def test_a_plan_that_crosses_between_its_own_samples_is_refused() -> None:
    # Samples every 0.5 m along x = 80; a 0.2 m zone sits between two of them.
    m = mission(no_fly=["{name: post, center: [80.0, 50.25], radius: 0.2}"])
    traj = polyline_trajectory([[80, 40], [80, 70]], speed=5.0)
    with pytest.raises(InputError) as exc:
        build_export(m, traj, file="m.yaml", tolerance=1.0, end="land")
    (problem,) = exc.value.problems
    assert "straight segment from waypoint" in problem.message
    assert "(80.00, 50.00) m" in problem.message and "'post' by 0.20 m" in problem.message
