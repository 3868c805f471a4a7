"""Control limits (planners/limits.py) against direct computations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.planners.limits import braking_control, project_control

TS = 0.1


@given(st.floats(-6, 6), st.floats(-6, 6), st.floats(0.5, 5.0))
@settings(max_examples=60, deadline=None)
def test_braking_decelerates_along_minus_v_and_stops_when_it_can(vx, vy, a_max) -> None:
    v = np.array([vx, vy])
    u = braking_control(v, a_max, TS)
    speed = float(np.hypot(vx, vy))
    assert np.hypot(*u) <= a_max
    if speed <= a_max * TS * (1 - 1e-6):
        np.testing.assert_allclose(v + TS * u, 0.0, atol=1e-12)  # at rest this sample
    elif speed > 0:
        # full deceleration, exactly opposite to v
        np.testing.assert_allclose(np.hypot(*u), a_max, rtol=1e-8)
        np.testing.assert_allclose(u / np.hypot(*u), -v / speed, atol=1e-12)


def test_project_control_keeps_a_feasible_request_and_brakes_over_speed() -> None:
    v = np.array([1.0, 0.5])
    u = np.array([0.3, -0.2])
    np.testing.assert_allclose(project_control(u, v, 4.0, 4.0, TS), u, rtol=1e-8)
    fast = np.array([5.0, 0.0])  # above v_max = 4: brake along −v back toward the limit
    b = project_control(np.array([1.0, 1.0]), fast, 4.0, 4.0, TS)
    assert b[0] < 0 and abs(b[1]) < 1e-12 and np.hypot(*b) <= 4.0
