"""PX4-like cascaded controller: allocation, thrust/attitude mapping, closed-loop tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.controllers.px4 import LoopRates, Px4Controller, Px4Gains, Setpoint, normalized_mix
from uavmission.plants.airframe import GRAVITY, load_airframe
from uavmission.plants.quadrotor import QUAT, Quadrotor, tilt_angle

IRIS = load_airframe("iris")
AERO_OFF = load_airframe("iris", {"motor": {"rotor_drag_coefficient": 0.0}})


def _square_quad():
    return load_airframe("iris", {"rotors": [
        {"position": [0.15, -0.15, 0.0], "direction": "ccw"},
        {"position": [-0.15, 0.15, 0.0], "direction": "ccw"},
        {"position": [0.15, 0.15, 0.0], "direction": "cw"},
        {"position": [-0.15, -0.15, 0.0], "direction": "cw"},
    ]})


def test_mix_of_symmetric_quad_is_px4_quad_x():
    mix = normalized_mix(_square_quad())
    # PX4's quad_x mixer: roll/pitch ±0.707107, yaw ±1, thrust 1 per motor
    assert np.allclose(np.abs(mix[:, 0:2]), 1 / math.sqrt(2))
    assert np.allclose(np.abs(mix[:, 2]), 1.0) and np.allclose(mix[:, 3], 1.0)


def test_mix_decouples_the_axes_on_the_wide_iris():
    af = IRIS
    mix = normalized_mix(af)
    eff = (af.effectiveness * af.max_rotor_thrust)[[1, 2, 3, 0]]  # roll, pitch, yaw, thrust
    produced = eff @ mix
    # each normalised input moves only its own axis
    assert np.allclose(produced - np.diag(np.diag(produced)), 0.0, atol=1e-9)
    assert np.all(np.diag(produced) > 0)


def _run(ctl, plant, x, ref, t_end, wind=(0.0, 0.0, 0.0)):
    dt = ctl.dt
    errs, tilts = [], []
    for k in range(int(round(t_end / dt))):
        p, v, a = ref(k * dt)
        cmd = ctl.update(x, Setpoint(p, v, a))
        x = plant.step_list(x, cmd, dt, *wind)
        pr, _, _ = ref((k + 1) * dt)
        errs.append(math.dist(x[0:3], pr))
        tilts.append(float(tilt_angle(np.array(x[6:10]))))
    return x, np.array(errs), np.array(tilts)


def _circle(radius, speed, z=10.0):
    w = speed / radius

    def ref(t):
        c, s = math.cos(w * t), math.sin(w * t)
        return ((radius * c, radius * s, z), (-speed * s, speed * c, 0.0),
                (-radius * w * w * c, -radius * w * w * s, 0.0))
    return ref


def test_hover_hold_from_offset_converges():
    plant, ctl = Quadrotor(IRIS), Px4Controller(IRIS)
    x = plant.hover_state((1.0, -0.5, 9.0)).tolist()
    x, errs, _ = _run(ctl, plant, x, lambda t: ((0.0, 0.0, 10.0), None, None), 10.0)
    assert errs[-1] < 0.01 and errs[0] > 1.0


def test_tracks_circle_at_2_m_s_aero_off():
    plant, ctl = Quadrotor(AERO_OFF), Px4Controller(AERO_OFF)
    ref = _circle(5.0, 2.0)
    x = plant.hover_state((5.0, 0.0, 10.0))
    x[3:5] = (0.0, 2.0)
    _, errs, tilts = _run(ctl, plant, x.tolist(), ref, 20.0)
    assert math.sqrt(np.mean(errs**2)) <= 0.15
    # centripetal 0.8 m/s² needs atan(0.8/g) of tilt
    assert np.median(tilts) == pytest.approx(math.atan(0.8 / GRAVITY), abs=0.01)


def test_tracks_straight_line_at_2_m_s_with_rotor_drag():
    """The velocity integrator learns the rotor drag (PX4 has no drag feed-forward)."""
    plant, ctl = Quadrotor(IRIS), Px4Controller(IRIS)

    def ref(t):
        s = min(t, 2.0)  # accelerate at 1 m/s² for 2 s, then cruise at 2 m/s
        return ((0.5 * s * s + 2.0 * max(t - 2.0, 0.0), 0.0, 10.0),
                (s if t < 2.0 else 2.0, 0.0, 0.0), (1.0 if t < 2.0 else 0.0, 0.0, 0.0))
    _, errs, _ = _run(ctl, plant, plant.hover_state((0, 0, 10)).tolist(), ref, 20.0)
    assert math.sqrt(np.mean(errs**2)) <= 0.15
    assert errs[-1] < 0.02


def test_tilt_limit_holds_for_an_extreme_setpoint():
    plant, ctl = Quadrotor(IRIS), Px4Controller(IRIS, Px4Gains(mpc_tiltmax_air=30.0))
    _, _, tilts = _run(ctl, plant, plant.hover_state((0, 0, 10)).tolist(),
                       lambda t: ((50.0, 0.0, 10.0), None, None), 3.0)
    # the setpoint respects the limit exactly; the attitude loop overshoots it a little
    assert float(tilt_angle(np.array(ctl.status.attitude_sp))) <= math.radians(30.0) + 1e-9
    assert tilts.max() < math.radians(30.0 + 5.0)
    assert tilts.max() > math.radians(25.0)


def test_acceleration_to_thrust_matches_geometry():
    ctl = Px4Controller(IRIS)
    hover = IRIS.mass * GRAVITY / IRIS.max_thrust
    assert ctl._acceleration_to_thrust([0.0, 0.0, 0.0]) == pytest.approx((0, 0, hover))
    thr = ctl._acceleration_to_thrust([3.0, -1.0, 0.0])
    # horizontal over vertical thrust = horizontal acceleration over g
    assert thr[0] / thr[2] == pytest.approx(3.0 / GRAVITY)
    assert thr[1] / thr[2] == pytest.approx(-1.0 / GRAVITY)
    assert thr[2] == pytest.approx(hover)


def test_allocation_saturates_within_unit_range():
    ctl = Px4Controller(IRIS)
    u = ctl._allocate((2.0, -1.5, 3.0), 0.9)
    assert all(0.0 <= ui <= 1.0 for ui in u) and ctl._saturated
    u = ctl._allocate((0.01, 0.0, 0.0), 0.5)
    assert not ctl._saturated and np.mean(u) == pytest.approx(0.5)


def test_loop_rates_must_divide_the_rate_loop():
    with pytest.raises(ValueError, match="position_hz"):
        LoopRates(position_hz=60.0, attitude_hz=250.0, rate_hz=250.0).divisors()
    assert LoopRates(50.0, 250.0, 500.0).divisors() == (10, 2)


def test_attitude_settles_to_the_commanded_yaw():
    plant, ctl = Quadrotor(IRIS), Px4Controller(IRIS)
    x = plant.hover_state((0, 0, 10)).tolist()
    for _ in range(int(5.0 / ctl.dt)):
        x = plant.step_list(x, ctl.update(x, Setpoint((0.0, 0.0, 10.0), yaw=0.8)), ctl.dt)
    q = np.array(x[QUAT])
    assert 2 * math.atan2(q[3], q[0]) == pytest.approx(0.8, abs=0.01)
