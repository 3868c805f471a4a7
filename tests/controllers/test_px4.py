"""PX4-like cascaded controller: allocation, thrust/attitude mapping, closed-loop tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmission.controllers.px4 import (
    FeedForward,
    LoopRates,
    Px4Controller,
    Px4Gains,
    Setpoint,
    normalized_mix,
    rotor_drag_per_speed,
)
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


# ----------------------------------------------------------------------------- feed-forward
def test_rotor_drag_per_speed_is_the_plants_deceleration_at_hover():
    plant = Quadrotor(IRIS)
    x = plant.hover_state((0.0, 0.0, 10.0))
    x[3:6] = (1.5, -0.5, 0.0)
    xdot = plant.derivative(x, x[13:])
    k = rotor_drag_per_speed(IRIS)
    assert xdot[3:5] == pytest.approx(-k * x[3:5], rel=1e-12)
    assert k == pytest.approx(0.365, abs=0.005)  # Gazebo Iris: ~0.37 m/s² per m/s
    assert rotor_drag_per_speed(AERO_OFF) == 0.0


def _steady_lag(airframe, ref, feed_forward, t_end):
    """Position error at ``t_end`` with the velocity integrator off (so nothing but the
    feed-forward can remove a steady-state error)."""
    gains = Px4Gains(mpc_xy_vel_i_acc=0.0)
    plant, ctl = Quadrotor(airframe), Px4Controller(airframe, gains)
    x = plant.hover_state((0.0, 0.0, 10.0)).tolist()
    dt = ctl.dt
    for k in range(int(round(t_end / dt))):
        p, v, a = ref(k * dt)
        sp = Setpoint(p, v, feed_forward.acceleration(gains, a, v))
        x = plant.step_list(x, ctl.update(x, sp), dt)
    p, _, _ = ref(t_end)
    return p[0] - x[0], abs(x[1] - p[1])


def test_drag_feed_forward_removes_the_cruise_lag():
    """Cruise at 2 m/s against rotor drag, no integrator: the P loops alone settle
    k v / (MPC_XY_VEL_P · MPC_XY_P) behind; the drag feed-forward removes that lag."""
    v = 2.0

    def ref(t):
        return (v * t, 0.0, 10.0), (v, 0.0, 0.0), (0.0, 0.0, 0.0)
    k = rotor_drag_per_speed(IRIS)
    g = Px4Gains()
    lag, _ = _steady_lag(IRIS, ref, FeedForward(), 12.0)
    assert lag == pytest.approx(k * v / (g.mpc_xy_vel_p_acc * g.mpc_xy_p), rel=0.05)
    lag, cross = _steady_lag(IRIS, ref, FeedForward(drag_per_speed=k), 12.0)
    assert abs(lag) < 0.01 and cross < 0.01


def test_d_term_compensation_removes_the_lag_under_constant_acceleration():
    """PX4's velocity D term acts on the measured acceleration: under a constant planned
    acceleration a the P loops settle MPC_XY_VEL_D_ACC · a / (MPC_XY_VEL_P · MPC_XY_P)
    behind unless the feed-forward is scaled by 1 + MPC_XY_VEL_D_ACC."""
    a = 1.0

    def ref(t):
        return (0.5 * a * t * t, 0.0, 10.0), (a * t, 0.0, 0.0), (a, 0.0, 0.0)
    g = Px4Gains()
    lag, _ = _steady_lag(AERO_OFF, ref, FeedForward(), 8.0)
    assert lag == pytest.approx(g.mpc_xy_vel_d_acc * a / (g.mpc_xy_vel_p_acc * g.mpc_xy_p),
                                rel=0.05)
    lag, _ = _steady_lag(AERO_OFF, ref, FeedForward(d_term=True), 8.0)
    assert abs(lag) < 0.01


def test_feed_forward_off_is_the_plain_setpoint():
    ff = FeedForward()
    assert ff.acceleration(Px4Gains(), (0.3, -0.2, 0.1), (2.0, 1.0, 0.0)) == (0.3, -0.2, 0.1)


def test_acceleration_feed_forward_alone_sets_the_tilt():
    """With every horizontal feedback gain at 0 (allowed by the config; no division by
    zero), the acceleration feed-forward alone tilts the Iris to atan(a / g), reaching
    63% of it about 1/MC_ROLL_P (+ rate loop, motors and the 50 Hz position loop) after
    the step."""
    gains = Px4Gains(mpc_xy_p=0.0, mpc_xy_vel_p_acc=0.0, mpc_xy_vel_i_acc=0.0,
                     mpc_xy_vel_d_acc=0.0)
    plant, ctl = Quadrotor(AERO_OFF), Px4Controller(AERO_OFF, gains)
    x = plant.hover_state((0.0, 0.0, 10.0)).tolist()
    a = 2.0
    tilts = []
    for _ in range(int(round(3.0 / ctl.dt))):
        x = plant.step_list(x, ctl.update(x, Setpoint((0.0, 0.0, 10.0), (x[3], x[4], 0.0),
                                                      (a, 0.0, 0.0))), ctl.dt)
        tilts.append(float(tilt_angle(np.array(x[6:10]))))
    target = math.atan(a / GRAVITY)
    assert tilts[-1] == pytest.approx(target, rel=1e-3)
    t63 = (int(np.argmax(np.array(tilts) >= (1 - math.exp(-1)) * target)) + 1) * ctl.dt
    assert 1.0 / gains.mc_roll_p <= t63 <= 1.0 / gains.mc_roll_p + 0.06
