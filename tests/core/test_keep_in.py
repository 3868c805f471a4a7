"""The navigation margin's geometry: inset polygons, grown zones, intrusion depths —
each against brute force on a grid of points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.core.envelope import FlightEnvelope
from uavmission.core.geometry import (
    box_polygon,
    convex_hull,
    distance_to_polygon_boundary,
    inset_convex_polygon,
    points_in_polygon,
)


def _grid(lo: float, hi: float, n: int = 81) -> np.ndarray:
    g = np.linspace(lo, hi, n)
    return np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)


@settings(max_examples=20, deadline=None)
@given(st.integers(3, 9), st.floats(0.05, 3.0), st.integers(0, 10_000))
def test_inset_is_the_points_at_least_d_inside(n: int, d: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    poly = convex_hull(rng.uniform(0, 10, (n + 3, 2)))
    inset = inset_convex_polygon(poly, d)
    pts = _grid(-1, 11)
    deep = points_in_polygon(pts, poly) & (distance_to_polygon_boundary(pts, poly) >= d)
    if inset is None:
        assert not np.any(distance_to_polygon_boundary(pts, poly)[deep] > d + 0.2)
        return
    inside = points_in_polygon(pts, inset)
    clear = np.abs(distance_to_polygon_boundary(pts, poly) - d) > 1e-6
    clear &= distance_to_polygon_boundary(pts, inset) > 1e-6
    assert np.array_equal(inside[clear], deep[clear])


def test_growing_a_zone_contains_its_round_offset() -> None:
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [1.0, 3.0]])
    grown = inset_convex_polygon(tri, -0.5)
    pts = _grid(-2, 6)
    near = (distance_to_polygon_boundary(pts, tri) < 0.5) | points_in_polygon(pts, tri)
    assert np.all(points_in_polygon(pts[near], grown)
                  | (distance_to_polygon_boundary(pts[near], grown) < 1e-9))


def test_a_margin_wider_than_the_area_leaves_nothing() -> None:
    assert inset_convex_polygon(box_polygon(0, 0, 4, 4), 2.5) is None
    np.testing.assert_allclose(inset_convex_polygon(box_polygon(0, 0, 4, 4), 1.5),
                               box_polygon(1.5, 1.5, 2.5, 2.5))


@pytest.mark.parametrize("margin", [0.0, 0.7])
def test_intrusion_depths_against_brute_force(margin: float) -> None:
    zone = np.array([[5.0, 5.0], [7.0, 5.0], [7.0, 6.0], [6.0, 6.0], [6.0, 7.0], [5.0, 7.0]])
    env = FlightEnvelope(2.0, 2.0, 0.1, area=box_polygon(0, 0, 10, 10),
                         no_fly_circles=((2.0, 8.0, 1.0),), no_fly_polygons=(zone,),
                         margin=margin)
    for p in _grid(-1, 11, 45):
        hit = env.intrusion(p)
        d_area = distance_to_polygon_boundary(p, box_polygon(0, 0, 10, 10))
        inside_area = bool(points_in_polygon(p, box_polygon(0, 0, 10, 10)))
        area_depth = margin + (d_area if not inside_area else -d_area)
        circle_depth = 1.0 + margin - np.hypot(p[0] - 2.0, p[1] - 8.0)
        dz = distance_to_polygon_boundary(p, zone)
        zone_depth = margin + (dz if points_in_polygon(p, zone) else -dz)
        if area_depth > 1e-9:
            assert hit is not None and hit[0] == "area"
            assert hit[1] == pytest.approx(area_depth)
        elif max(circle_depth, zone_depth) > 1e-9:
            assert hit is not None and hit[0] == "no_fly"
            assert hit[1] == pytest.approx(max(circle_depth, zone_depth))
        else:
            assert hit is None or hit[1] < 1e-6


def test_the_way_back_in_never_enters_a_zone() -> None:
    """From outside the area, a step that comes back in is allowed, but not one that lands
    in a no-fly zone, even when it is less deep into it than the start was out."""
    env = FlightEnvelope(4.0, 4.0, 0.1, area=box_polygon(0, 0, 10, 10),
                         no_fly_circles=((1.0, 5.0, 1.0),))
    x = np.array([-0.5, 8.0, 0.0, 0.0])  # 0.5 m outside, at rest
    assert env.check(x, np.array([4.0, 0.0])) is None  # back toward the area: allowed
    assert env.check(x, np.array([-4.0, 0.0])) is not None  # further out: refused
    near = np.array([-0.05, 5.0, 3.0, 0.0])  # 5 cm outside, heading into the mast
    assert env.check(near, np.array([0.0, 0.0])) is not None
