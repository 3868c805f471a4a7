"""Planar geometry against brute force and hand-checked shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.core.geometry import (
    box_polygon,
    circle_polygon,
    convex_halfplanes,
    distance_point_to_segment,
    ensure_ccw,
    is_convex,
    is_simple_polygon,
    points_in_circle,
    points_in_polygon,
    polygon_bounds,
    polygon_signed_area,
    segment_inside_polygon,
    segment_intersects_circle,
    segment_intersects_polygon,
    segments_intersect,
)

# An L shape (non-convex), CCW, area 3.
L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
# A pentagram traced star-wise: all turns the same sign, but not convex (self-intersecting).
STAR = np.array([[np.cos(a), np.sin(a)] for a in np.deg2rad(90 + 144 * np.arange(5))])


def test_box_and_areas() -> None:
    b = box_polygon(1.0, 2.0, 4.0, 6.0)
    assert polygon_signed_area(b) == pytest.approx(12.0)
    assert polygon_bounds(b) == (1.0, 2.0, 4.0, 6.0)
    assert polygon_signed_area(b[::-1]) == pytest.approx(-12.0)
    np.testing.assert_array_equal(ensure_ccw(b[::-1]), b[::-1][::-1])
    assert polygon_signed_area(L_SHAPE) == pytest.approx(3.0)
    with pytest.raises(ValueError):
        box_polygon(1.0, 0.0, 1.0, 2.0)
    with pytest.raises(ValueError):
        polygon_signed_area(np.zeros((2, 2)))


def test_is_convex() -> None:
    assert is_convex(box_polygon(0, 0, 1, 1))
    assert is_convex(box_polygon(0, 0, 1, 1)[::-1])
    assert is_convex(circle_polygon([0, 0], 1.0, 12))
    assert not is_convex(L_SHAPE)
    assert not is_convex(STAR)
    # A collinear extra vertex keeps a square convex.
    assert is_convex(np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    assert not is_convex(np.array([[0, 0], [1, 0], [2, 0]], dtype=float))


def brute_in_polygon(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Winding number by summing signed angles (independent of the even-odd code)."""
    d = v[None, :, :] - p[:, None, :]
    d2 = np.roll(d, -1, axis=1)
    ang = np.arctan2(d[..., 0] * d2[..., 1] - d[..., 1] * d2[..., 0], np.sum(d * d2, -1))
    return np.abs(np.sum(ang, axis=1)) > np.pi


def test_points_in_polygon_vs_winding_number() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 2.5, (2000, 2))
    for poly in (L_SHAPE, L_SHAPE[::-1], box_polygon(0.2, 0.1, 1.7, 2.2)):
        np.testing.assert_array_equal(points_in_polygon(pts, poly), brute_in_polygon(pts, poly))
    shaped = points_in_polygon(pts.reshape(40, 50, 2), L_SHAPE)
    assert shaped.shape == (40, 50)


def test_boundary_counts_as_inside() -> None:
    edge_pts = np.array([[1.0, 0.0], [2.0, 0.5], [1.5, 1.0], [1.0, 1.5], [0.0, 0.0], [1, 1]])
    assert np.all(points_in_polygon(edge_pts, L_SHAPE))
    outside = np.array([[1.5, 1.5], [2.0 + 1e-6, 0.5], [-1e-6, 1.0]])
    assert not np.any(points_in_polygon(outside, L_SHAPE))


def test_points_in_circle_strict() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.6, 0.79], [0.0, -1.01]])
    np.testing.assert_array_equal(
        points_in_circle(pts, [0.0, 0.0], 1.0), [True, False, True, False]
    )


@settings(max_examples=30, deadline=None, database=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 12))
def test_halfplanes_agree_with_point_in_polygon(seed: int, n: int) -> None:
    # Random convex polygon: the convex hull of random points via sorted angles of a
    # random ellipse sample (always convex), in random orientation.
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    if np.min(np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))) < 1e-3:
        return
    v = np.stack([3 * np.cos(ang), np.sin(ang)], axis=1) + rng.normal(0, 2, 2)
    if rng.uniform() < 0.5:
        v = v[::-1]
    a, b = convex_halfplanes(v)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0)
    pts = rng.uniform(-8, 8, (500, 2))
    signed = pts @ a.T - b
    by_planes = np.all(signed <= 1e-9, axis=1)
    clear = np.min(np.abs(signed), axis=1) > 1e-7  # skip points on an edge line
    np.testing.assert_array_equal(by_planes[clear], points_in_polygon(pts, v)[clear])


def test_halfplanes_signed_distance_and_nonconvex() -> None:
    a, b = convex_halfplanes(box_polygon(0, 0, 4, 2))
    p = np.array([1.0, 0.5])
    np.testing.assert_allclose(np.sort(a @ p - b), np.sort([-0.5, -1.0, -1.5, -3.0]))
    with pytest.raises(ValueError):
        convex_halfplanes(L_SHAPE)


def test_distance_point_to_segment() -> None:
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    pts = np.array([[1.0, 1.0], [-1.0, 0.0], [3.0, 4.0], [0.5, 0.0]])
    np.testing.assert_allclose(
        distance_point_to_segment(pts, a, b), [1.0, 1.0, np.hypot(1.0, 4.0), 0.0]
    )
    # Degenerate segment: distance to the point.
    np.testing.assert_allclose(distance_point_to_segment(pts[0], a, a), np.sqrt(2.0))


def test_distance_vs_dense_sampling() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=2), rng.normal(size=2)
    p = rng.normal(size=(50, 2)) * 2
    t = np.linspace(0, 1, 20001)
    samples = a + t[:, None] * (b - a)
    brute = np.min(np.linalg.norm(p[:, None, :] - samples[None], axis=-1), axis=1)
    got = distance_point_to_segment(p, a, b)
    assert np.all(got <= brute + 1e-12) and np.all(brute - got < 1e-3)


def test_segment_circle() -> None:
    c = np.array([0.0, 0.0])
    assert segment_intersects_circle([-2, 0.5], [2, 0.5], c, 1.0)
    assert not segment_intersects_circle([-2, 1.0], [2, 1.0], c, 1.0)  # tangent: not inside
    assert not segment_intersects_circle([2, 0.0], [3, 0.0], c, 1.0)  # on the line, beyond
    assert segment_intersects_circle([0.1, 0.1], [0.2, 0.2], c, 1.0)  # fully inside


def test_segment_polygon_intersection() -> None:
    sq = box_polygon(0, 0, 1, 1)
    assert segment_intersects_polygon([-1, 0.5], [2, 0.5], sq)  # crosses
    assert segment_intersects_polygon([0.2, 0.2], [0.8, 0.7], sq)  # inside
    assert segment_intersects_polygon([-1, 1.0], [2, 1.0], sq)  # along an edge
    assert segment_intersects_polygon([1, 2], [2, 1], box_polygon(0, 0, 1.5, 1.5))  # corner
    assert not segment_intersects_polygon([-1, 2], [2, 1.5], sq)
    assert not segment_intersects_polygon([1.5, 1.5], [1.6, 1.7], L_SHAPE)  # in the notch


def test_segment_inside_nonconvex_polygon() -> None:
    assert segment_inside_polygon([0.2, 0.2], [1.8, 0.5], L_SHAPE)
    assert segment_inside_polygon([0.5, 1.8], [0.5, 0.2], L_SHAPE)
    # Both ends inside, the segment cuts across the notch.
    assert not segment_inside_polygon([1.8, 0.5], [0.5, 1.8], L_SHAPE)
    # Ends on the boundary, chord through the notch touching only at vertices.
    assert not segment_inside_polygon([2.0, 1.0], [1.0, 2.0], L_SHAPE)
    # Along an edge counts as inside; from the reflex vertex into the interior too.
    assert segment_inside_polygon([0.0, 0.0], [2.0, 0.0], L_SHAPE)
    assert segment_inside_polygon([1.0, 1.0], [0.0, 0.0], L_SHAPE)
    assert not segment_inside_polygon([0.5, 0.5], [2.5, 0.5], L_SHAPE)


def test_segment_inside_vs_dense_sampling() -> None:
    rng = np.random.default_rng(4)
    for _ in range(150):
        p0, p1 = rng.uniform(-0.2, 2.2, (2, 2))
        t = np.linspace(0, 1, 2001)
        samples = p0 + t[:, None] * (p1 - p0)
        brute = bool(np.all(points_in_polygon(samples, L_SHAPE)))
        got = segment_inside_polygon(p0, p1, L_SHAPE)
        if got != brute:
            # Only possible if the excursion is thinner than the sampling.
            pytest.fail(f"segment {p0} -> {p1}: exact {got}, sampled {brute}")


def test_circle_polygon_contains_circle() -> None:
    n, r, c = 16, 2.0, np.array([1.0, -1.0])
    poly = circle_polygon(c, r, n)
    assert poly.shape == (n, 2)
    assert polygon_signed_area(poly) > 0
    theta = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    rim = c + r * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    assert np.all(points_in_polygon(rim, poly))
    a, b = convex_halfplanes(poly)
    # Edges are tangent: the centre is exactly r from every edge line.
    np.testing.assert_allclose(b - a @ c, r, rtol=1e-12)


def test_closed_ring_and_chunking(monkeypatch: pytest.MonkeyPatch) -> None:
    ring = np.vstack([L_SHAPE, L_SHAPE[:1]])  # GeoJSON-style closed ring
    assert polygon_signed_area(ring) == pytest.approx(3.0)
    assert not is_convex(ring)
    assert is_convex(np.vstack([box_polygon(0, 0, 1, 1), [[0, 0]]]))
    rng = np.random.default_rng(8)
    pts = rng.uniform(-0.5, 2.5, (997, 2))
    whole = points_in_polygon(pts, L_SHAPE)
    import uavmission.core.geometry as geometry

    monkeypatch.setattr(geometry, "_CHUNK_PAIRS", 50)
    np.testing.assert_array_equal(points_in_polygon(pts, ring), whole)


def test_segments_intersect() -> None:
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    assert segments_intersect(a, b, [1, -1], [1, 1])  # proper crossing
    assert segments_intersect(a, b, [2, 0], [3, 1])  # touching at an end
    assert segments_intersect(a, b, [1, 0], [3, 0])  # collinear overlap
    assert not segments_intersect(a, b, [2.5, 0], [3, 0])  # collinear, disjoint
    assert not segments_intersect(a, b, [1, 0.1], [1, 1])
    many = segments_intersect(a, b, np.array([[1, -1], [5, 5]]), np.array([[1, 1], [6, 6]]))
    np.testing.assert_array_equal(many, [True, False])


def test_is_simple_polygon() -> None:
    assert is_simple_polygon(L_SHAPE)
    assert is_simple_polygon(box_polygon(0, 0, 1, 1))
    assert is_simple_polygon(circle_polygon([0, 0], 1.0, 64))
    assert not is_simple_polygon(STAR)
    bowtie = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float)
    assert not is_simple_polygon(bowtie)
    repeated = np.array([[0, 0], [1, 0], [1, 0], [1, 1]], dtype=float)
    assert not is_simple_polygon(repeated)
    spike = np.array([[0, 0], [2, 0], [1, 0], [1, 1]], dtype=float)  # folds back on itself
    assert not is_simple_polygon(spike)
    # A vertex touching a non-neighbouring edge is not simple.
    touching = np.array([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], dtype=float)
    assert not is_simple_polygon(touching)


def test_segment_intersects_vs_dense_sampling() -> None:
    rng = np.random.default_rng(12)
    for _ in range(150):
        p0, p1 = rng.uniform(-1.0, 3.0, (2, 2))
        t = np.linspace(0, 1, 4001)
        samples = p0 + t[:, None] * (p1 - p0)
        brute = bool(np.any(points_in_polygon(samples, L_SHAPE)))
        got = segment_intersects_polygon(p0, p1, L_SHAPE)
        # Sampling can only miss a graze thinner than its step, never invent a hit.
        assert got or not brute
        if got and not brute:
            lens = np.linalg.norm(p1 - p0) / 4000
            dist = np.min(
                distance_point_to_segment(
                    L_SHAPE[:, None, :], samples[None, :-1], samples[None, 1:]
                )
            )
            assert dist < lens
