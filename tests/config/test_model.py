"""Model validators and helpers, checked against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from uavmission.config.loader import load_mission_text
from uavmission.config.model import Area, MapComponent, Mission, NoFlyZone, UncertaintyMap
from uavmission.errors import InputError, Problem

from .texts import MINIMAL, line_of


def problems_of(text: str) -> list[Problem]:
    with pytest.raises(InputError) as info:
        load_mission_text(text, "m.yaml")
    return info.value.problems


def with_covariance(cov: str) -> str:
    return MINIMAL.replace("[[2.0, 0.0], [0.0, 2.0]]", cov)


# ----------------------------------------------------------------------------- covariances
@pytest.mark.parametrize("seed", range(20))
def test_covariance_accepted_iff_cholesky_succeeds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-2, 2, size=2)
    c = rng.uniform(-2, 2)
    cov = [[float(a), float(c)], [float(c), float(b)]]
    try:
        np.linalg.cholesky(np.array(cov))
        expect_ok = True
    except np.linalg.LinAlgError:
        expect_ok = False
    text = with_covariance(repr(cov))
    if expect_ok:
        load_mission_text(text)
    else:
        [p] = problems_of(text)
        assert p.path == "map.components[0].covariance"
        assert p.message.startswith("not positive definite")
        assert p.line == line_of(text, "covariance")


def test_asymmetric_covariance_is_named() -> None:
    [p] = problems_of(with_covariance("[[2.0, 0.5], [0.4, 2.0]]"))
    assert p.path == "map.components[0].covariance" and "not symmetric" in p.message


def test_third_component_is_named_by_index() -> None:
    text = MINIMAL + (
        "    - {weight: 1, mean: [1, 1], sigma: [1, 1]}\n"
        "    - {weight: 1, mean: [1, 1], covariance: [[1, 0], [0, 0]]}\n"
    )
    [p] = problems_of(text)
    assert p.path == "map.components[2].covariance"
    assert p.line == line_of(text, "[[1, 0], [0, 0]]")


def test_exactly_one_of_covariance_or_sigma() -> None:
    both = MINIMAL.replace("      covariance:", "      sigma: [1, 2]\n      covariance:")
    neither = MINIMAL.replace("      covariance: [[2.0, 0.0], [0.0, 2.0]]\n", "")
    for text in (both, neither):
        [p] = problems_of(text)
        assert p.path == "map.components[0]" and "exactly one of 'covariance' or 'sigma'" in (
            p.message
        )


def test_angle_only_with_sigma() -> None:
    [p] = problems_of(MINIMAL + "      angle_deg: 30\n")
    assert p.path == "map.components[0].angle_deg"


def test_sigma_must_be_positive() -> None:
    text = MINIMAL.replace("covariance: [[2.0, 0.0], [0.0, 2.0]]", "sigma: [1.0, 0.0]")
    [p] = problems_of(text)
    assert p.path == "map.components[0].sigma[1]" and p.message.startswith("must be > 0")


def test_weight_must_be_positive() -> None:
    [p] = problems_of(MINIMAL.replace("weight: 1.0", "weight: 0"))
    assert p.path == "map.components[0].weight"


def test_empty_map_is_rejected() -> None:
    text = MINIMAL.split("map:")[0] + "map:\n  components: []\n"
    [p] = problems_of(text)
    assert p.path == "map.components" and "at least 1" in p.message


# ----------------------------------------------------------------------------- mixture
def test_to_mixture_normalises_and_rotates_sigma() -> None:
    umap = UncertaintyMap(
        components=[
            MapComponent(weight=3.0, mean=(1.0, 2.0), sigma=(2.0, 0.5), angle_deg=30.0),
            MapComponent(weight=1.0, mean=(-1.0, 0.0), covariance=((1.0, 0.3), (0.3, 2.0))),
        ]
    )
    assert umap.weight_sum == pytest.approx(4.0)
    mix = umap.to_mixture()
    np.testing.assert_allclose(mix.weights, [0.75, 0.25])
    # Independent: the covariance of sigma/angle is the variance of rotated samples.
    rng = np.random.default_rng(0)
    z = rng.standard_normal((200_000, 2)) * [2.0, 0.5]
    t = math.radians(30.0)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    np.testing.assert_allclose(mix.covs[0], np.cov((z @ rot.T).T), atol=0.03)
    # And the density is the weighted sum of scipy's normals.
    pts = rng.uniform(-3, 3, size=(50, 2))
    expect = 0.75 * multivariate_normal(mix.means[0], mix.covs[0]).pdf(pts) + 0.25 * (
        multivariate_normal([-1.0, 0.0], [[1.0, 0.3], [0.3, 2.0]]).pdf(pts)
    )
    np.testing.assert_allclose(mix.pdf(pts), expect, rtol=1e-10)


# ----------------------------------------------------------------------------- areas
def area_text(area_yaml: str, start: str = "[1.0, 1.0]") -> str:
    return MINIMAL.replace("[1.0, 1.0]", start) + "area:\n" + area_yaml


def test_box_vertices_are_ccw_and_contain_start() -> None:
    mission = load_mission_text(area_text("  box: {min: [0, 0], max: [20, 10]}\n")).mission
    v = mission.area.vertices()
    assert v.shape == (4, 2)
    shoelace = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    assert shoelace == pytest.approx(200.0)
    assert mission.area.bounds() == (0.0, 0.0, 20.0, 10.0)


def test_clockwise_polygon_is_returned_ccw() -> None:
    cw = [(0.0, 0.0), (0.0, 10.0), (10.0, 10.0), (10.0, 0.0)]
    v = Area(polygon=cw).vertices()
    shoelace = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    assert shoelace == pytest.approx(100.0)
    assert {tuple(p) for p in v} == set(cw)


def test_box_min_must_be_below_max() -> None:
    [p] = problems_of(area_text("  box: {min: [0, 5], max: [20, 5]}\n"))
    assert p.path == "area.box.max" and "max y must be greater than min y" in p.message


@pytest.mark.parametrize(
    ("polygon", "needle"),
    [
        ("[[0, 0], [10, 0]]", "at least 3 vertices"),
        ("[[0, 0], [5, 5], [10, 10]]", "zero area"),
        ("[[0, 0], [10, 10], [10, 0], [0, 10]]", "self-intersecting"),  # bow tie
    ],
)
def test_bad_area_polygons(polygon: str, needle: str) -> None:
    text = area_text(f"  polygon: {polygon}\n")
    [p] = problems_of(text)
    assert p.path == "area.polygon" and needle in p.message
    assert p.line == line_of(text, "polygon:")


def test_repeated_vertex_is_named() -> None:
    text = area_text("  polygon: [[0, 0], [10, 0], [10, 0], [10, 10], [0, 10]]\n")
    [p] = problems_of(text)
    assert p.path == "area.polygon[2]" and "repeats" in p.message
    [p] = problems_of(area_text("  polygon: [[0, 0], [10, 0], [10, 10], [0, 0]]\n"))
    assert p.path == "area.polygon[0]" and "repeats the one before it (3)" in p.message


def test_area_needs_exactly_one_shape() -> None:
    both = area_text("  box: {min: [0, 0], max: [9, 9]}\n  polygon: [[0, 0], [9, 0], [0, 9]]\n")
    for text in (both, area_text("  {}\n")):
        [p] = problems_of(text)
        assert p.path == "area" and "exactly one of 'box' or 'polygon'" in p.message


def test_start_outside_area() -> None:
    [p] = problems_of(area_text("  box: {min: [2, 2], max: [9, 9]}\n"))
    assert p.path == "start.position" and "outside the area" in p.message


# ----------------------------------------------------------------------------- no-fly zones
def test_start_inside_no_fly_circle_and_polygon() -> None:
    text = MINIMAL + (
        "no_fly:\n"
        "  - {name: mast, center: [1.5, 1.0], radius: 1.0}\n"
        "  - {center: [9, 9], radius: 1.0}\n"
        "  - polygon: [[0, 0], [3, 0], [3, 3], [2, 0.5], [0, 3]]\n"  # non-convex is fine
    )
    ps = problems_of(text)
    assert [p.path for p in ps] == ["start.position", "start.position"]
    assert "'mast'" in ps[0].message and "'no_fly[2]'" in ps[1].message


def test_no_fly_shape_rules() -> None:
    text = MINIMAL + (
        "no_fly:\n"
        "  - {center: [9, 9]}\n"
        "  - {center: [9, 9], radius: 1, polygon: [[0, 0], [1, 0], [0, 1]]}\n"
        "  - {polygon: [[5, 5], [6, 6], [6, 5], [5, 6]]}\n"
        "  - {center: [9, 9], radius: -1}\n"
    )
    got = {p.path: p.message for p in problems_of(text)}
    assert "missing 'radius'" in got["no_fly[0].radius"]
    assert "exactly one of" in got["no_fly[1]"]
    assert "self-intersecting" in got["no_fly[2].polygon"]
    assert got["no_fly[3].radius"].startswith("must be > 0")


def test_no_fly_helpers() -> None:
    circle = NoFlyZone(center=(0.0, 0.0), radius=2.0)
    square = NoFlyZone(polygon=[(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)])
    assert circle.is_circle and not square.is_circle
    pts = np.array([[1.9, 0.0], [2.1, 0.0], [0.5, 0.5], [1.5, 0.5]])
    np.testing.assert_array_equal(circle.contains(pts), np.hypot(pts[:, 0], pts[:, 1]) < 2.0)
    np.testing.assert_array_equal(square.contains(pts), [False, False, True, False])


# ----------------------------------------------------------------------------- the rest
def test_horizon_longer_than_duration() -> None:
    [p] = problems_of(MINIMAL + "planner:\n  horizon: 40\n  sample_time: 0.5\n  duration: 19\n")
    assert p.path == "planner.horizon" and "20 s" in p.message and "19 s" in p.message
    load_mission_text(MINIMAL + "planner:\n  horizon: 40\n  sample_time: 0.5\n  duration: 20\n")


@pytest.mark.parametrize(
    ("origin", "field"),
    [("{lat: 91, lon: 0}", "origin.lat"), ("{lat: 0, lon: -180.5}", "origin.lon")],
)
def test_origin_ranges(origin: str, field: str) -> None:
    [p] = problems_of(MINIMAL + f"origin: {origin}\n")
    assert p.path == field


def test_initial_speed_within_limit() -> None:
    text = MINIMAL.replace("position: [1.0, 1.0]", "position: [1.0, 1.0]\n  velocity: [3, 3]")
    [p] = problems_of(text)
    assert p.path == "start.velocity" and "exceeds vehicle.max_speed" in p.message


@pytest.mark.parametrize(
    "field",
    ["max_speed", "max_accel", "altitude"],
)
def test_positive_limits(field: str) -> None:
    text = MINIMAL.replace("  max_speed: 4.0\n", f"  max_speed: 4.0\n  {field}: -2\n")
    if field == "max_speed":
        text = MINIMAL.replace("max_speed: 4.0", "max_speed: -2")
    elif field == "max_accel":
        text = MINIMAL.replace("max_accel: 4.0", "max_accel: -2")
    [p] = problems_of(text)
    assert p.path == f"vehicle.{field}" and p.message.startswith("must be > 0")


def test_start_state_and_python_construction() -> None:
    mission = load_mission_text(
        MINIMAL.replace("position: [1.0, 1.0]", "position: [1.0, 2.0]\n  velocity: [0.5, -1]")
    ).mission
    np.testing.assert_array_equal(mission.start_state(), [1.0, 2.0, 0.5, -1.0])
    # A mission built in Python goes through the same validators.
    data = mission.model_dump(by_alias=True)
    data["start"]["position"] = (float("nan"), 0.0)
    with pytest.raises(ValueError, match="finite"):
        Mission.model_validate(data)


@pytest.mark.parametrize("seed", range(10))
def test_convex_hull_order_accepted_other_orders_self_intersect(seed: int) -> None:
    # Points in convex position admit exactly one simple polygon: the hull order
    # (up to rotation and reflection). Every other order must be reported as crossing.
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, size=6))
    pts = np.c_[10 * np.cos(angles), 6 * np.sin(angles)]
    hull = list(ConvexHull(pts).vertices)
    assert len(hull) == 6
    Area(polygon=[tuple(pts[i]) for i in hull])  # accepted
    Area(polygon=[tuple(pts[i]) for i in hull[::-1]])  # clockwise too
    order = list(rng.permutation(6))
    rotations = {tuple(np.roll(hull, k)) for k in range(6)}
    rotations |= {tuple(np.roll(hull[::-1], k)) for k in range(6)}
    if tuple(order) in rotations:
        order = [hull[0], hull[2], hull[1], *hull[3:]]
    with pytest.raises(ValueError, match="self-intersecting"):
        Area(polygon=[tuple(pts[i]) for i in order])
