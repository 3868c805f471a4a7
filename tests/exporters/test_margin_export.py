"""Exports under a navigation margin: the planned reference re-timed where it restarts
from the estimate, and the waypoints that lie within the margin of a boundary counted."""

from __future__ import annotations

import numpy as np
import pytest

from uavmission.core.geometry import box_polygon
from uavmission.core.trajectory import Trajectory
from uavmission.exporters.flown import retime_reference
from uavmission.exporters.safety import Zone, within_margin


def test_a_jump_in_the_reference_is_stretched_to_v_max() -> None:
    t = np.arange(6) * 0.5
    x = np.array([0.0, 0.5, 1.0, 2.6, 3.1, 3.6])  # a 1.6 m jump in 0.5 s at v_max 2 m/s
    states = np.stack([x, np.zeros(6), np.full(6, 1.0), np.zeros(6)], axis=1)
    ref, added = retime_reference(Trajectory(t, states, np.zeros((6, 2))), 2.0)
    np.testing.assert_array_equal(ref.positions, states[:, :2])
    speeds = np.diff(ref.positions[:, 0]) / np.diff(ref.t)
    assert speeds.max() <= 2.0 + 1e-9
    assert added == pytest.approx(1.6 / 2.0 - 0.5, rel=1e-6)
    same, none = retime_reference(Trajectory(t, states, np.zeros((6, 2))), 10.0)
    assert none == 0.0 and same.t is t
    # planned at 1 m/s against a 0.8 m/s limit: a plan too fast, not a jump — unchanged
    fast, none = retime_reference(Trajectory(t, states, np.zeros((6, 2))), 0.8)
    assert none == 0.0 and fast.t is t


def test_waypoints_within_the_margin_are_counted() -> None:
    area = Zone("area", "area", vertices=box_polygon(0.0, 0.0, 10.0, 10.0))
    mast = Zone("mast", "no_fly[0]", center=np.array([7.0, 7.0]), radius=1.0)
    xy = np.array([[0.2, 0.2],   # the start: not counted, whatever its clearance
                   [0.5, 5.0],   # 0.5 m from the edge
                   [5.0, 5.0],   # 5 m from the edge, 1.83 m from the mast's rim
                   [7.0, 8.5],   # 0.5 m from the mast's rim
                   [4.0, 4.0]])  # 4 m from the edge, 3.24 m from the mast
    assert within_margin(xy, area, [mast], 3.0) == 3
    assert within_margin(xy, area, [mast], 0.4) == 0
    assert within_margin(xy, area, [mast], 0.0) == 0
