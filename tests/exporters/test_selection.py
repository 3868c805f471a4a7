"""Waypoint selection: every-N-seconds and Ramer–Douglas–Peucker, checked by brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.exporters.selection import max_deviation, select_every, select_rdp


def brute_deviation(points: np.ndarray, kept: np.ndarray) -> float:
    """Plain-Python distance of every skipped point to its bracketing segment."""
    worst = 0.0
    for i, j in zip(kept[:-1], kept[1:], strict=True):
        ax, ay = points[i]
        bx, by = points[j]
        dx, dy = bx - ax, by - ay
        for k in range(i + 1, j):
            px, py = points[k]
            L2 = dx * dx + dy * dy
            s = 0.0 if L2 == 0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / L2))
            worst = max(worst, math.hypot(px - (ax + s * dx), py - (ay + s * dy)))
    return worst


def random_walk(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(n, 2)), axis=0)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("tol", [0.05, 0.5, 2.0])
def test_rdp_keeps_deviation_within_tolerance(seed: int, tol: float) -> None:
    p = random_walk(seed, 300)
    kept = select_rdp(p, tol)
    assert kept[0] == 0 and kept[-1] == len(p) - 1
    assert np.all(np.diff(kept) > 0)
    assert brute_deviation(p, kept) <= tol + 1e-12
    assert max_deviation(p, kept) == pytest.approx(brute_deviation(p, kept), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 80), st.floats(0.01, 5.0))
def test_rdp_property(seed: int, n: int, tol: float) -> None:
    p = random_walk(seed, n)
    kept = select_rdp(p, tol)
    assert kept[0] == 0 and kept[-1] == n - 1
    assert brute_deviation(p, kept) <= tol + 1e-12
    # RDP splits at the same farthest points whatever the tolerance and only stops sooner
    # with a larger one, so a tighter tolerance keeps a superset.
    assert set(kept.tolist()) <= set(select_rdp(p, tol / 4).tolist())


def test_rdp_straight_line_keeps_only_the_ends() -> None:
    s = np.linspace(0.0, 1.0, 50)
    p = np.stack([3 * s, -2 * s], axis=1)
    assert select_rdp(p, 1e-9).tolist() == [0, 49]


def test_rdp_keeps_a_turning_point_on_a_path_that_doubles_back() -> None:
    # Out and back along the same line: the far end is on the chord's line, not its segment.
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.5, 0.0]])
    assert 2 in select_rdp(p, 0.1).tolist()


def test_rdp_zero_tolerance_keeps_every_corner() -> None:
    p = np.array([[0, 0], [1, 0], [1, 1], [2, 1], [2, 2]], dtype=float)
    assert select_rdp(p, 0.0).tolist() == [0, 1, 2, 3, 4]


def test_every_picks_multiples_of_the_period_and_the_last_sample() -> None:
    t = np.arange(301) * 0.1  # 0 .. 30 s, float steps like a planner writes them
    kept = select_every(t, 0.5)
    assert kept.tolist() == list(range(0, 301, 5))
    uneven = np.arange(0, 3.25, 0.1)  # last sample 3.2 s, not a multiple of 0.5 s
    kept = select_every(uneven, 0.5)
    assert kept[-1] == len(uneven) - 1
    assert np.allclose(uneven[kept[:-1]], np.arange(0, 3.01, 0.5))


def test_every_shorter_than_the_sample_time_keeps_every_sample() -> None:
    t = np.arange(11) * 0.1
    assert select_every(t, 0.01).tolist() == list(range(11))


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_every_rejects_non_positive_periods(bad: float) -> None:
    with pytest.raises(ValueError):
        select_every(np.arange(5.0), bad)


def test_refine_splits_refused_segments_down_to_single_steps() -> None:
    from uavmission.exporters.selection import refine

    def ok(i: int, j: int) -> bool:  # refuse any segment spanning sample 37
        return not (i < 37 < j)

    out = refine(np.array([0, 50, 100]), ok)
    assert out[0] == 0 and out[-1] == 100 and 50 in out and np.all(np.diff(out) > 0)
    assert all(ok(int(i), int(j)) for i, j in zip(out[:-1], out[1:], strict=True))
    assert 37 in out  # reached by halving: the segments touching it pass
    assert refine(np.array([0, 50, 100]), lambda i, j: True).tolist() == [0, 50, 100]
