"""Full quadrotor (2.21)–(2.25): physical checks against closed forms and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from uavmission.plants.airframe import GRAVITY, load_airframe
from uavmission.plants.quadrotor import (
    POS,
    QUAT,
    RATES,
    ROTORS,
    VEL,
    Quadrotor,
    euler_to_quat,
    quat_to_euler,
)

IRIS = load_airframe("iris")


def _fly(plant: Quadrotor, x: np.ndarray, cmd, t_end: float, dt: float,
         wind=(0.0, 0.0, 0.0)) -> np.ndarray:
    for _ in range(int(round(t_end / dt))):
        x = plant.step(x, np.asarray(cmd, dtype=float), dt, wind=wind)
    return x


def _world(q_wxyz: np.ndarray) -> Rotation:
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w])


def test_hover_at_sqrt_mg_over_4k_stays_put():
    plant = Quadrotor(IRIS)
    omega = math.sqrt(IRIS.mass * GRAVITY / (4 * 5.84e-6))
    x0 = plant.hover_state((1.0, 2.0, 10.0))
    assert x0[ROTORS:] == pytest.approx([omega] * 4)
    x = _fly(plant, x0, [omega] * 4, 2.0, 0.004)
    assert np.allclose(x[POS], [1.0, 2.0, 10.0], atol=1e-9)
    assert np.allclose(x[VEL], 0.0, atol=1e-9) and np.allclose(x[RATES], 0.0, atol=1e-9)


def test_motors_off_falls_at_g():
    plant = Quadrotor(IRIS)
    x0 = plant.hover_state((0.0, 0.0, 50.0))
    x0[ROTORS:] = 0.0
    x = _fly(plant, x0, [0.0] * 4, 1.5, 0.004)
    assert x[2] == pytest.approx(50.0 - 0.5 * GRAVITY * 1.5**2, abs=1e-9)
    assert x[5] == pytest.approx(-GRAVITY * 1.5, abs=1e-9)


@pytest.mark.parametrize("rotor", range(4))
def test_each_rotor_tilts_and_yaws_the_expected_way(rotor):
    """Speeding up one rotor lifts its side of the frame; a ccw rotor yaws the body cw."""
    plant = Quadrotor(IRIS)
    cmd = np.full(4, IRIS.hover_speed)
    cmd[rotor] *= 1.05
    x = _fly(plant, plant.hover_state((0, 0, 10)), cmd, 0.3, 0.002)
    rot = _world(x[QUAT])
    arm = np.array(IRIS.rotors[rotor].position)
    arm[2] = 0.0
    lifted = rot.apply(arm)[2]
    opposite = rot.apply(-arm)[2]
    assert lifted > 1e-4 and opposite < -1e-4
    # The sides: roll (rotation about body x) raises the side the rotor is on (y).
    roll, pitch, yaw = quat_to_euler(x[QUAT])
    side = np.sign(arm[1])  # +1 left
    front = np.sign(arm[0])  # +1 front
    assert np.sign(roll) == side  # +roll about +x (FLU) raises the left side
    assert np.sign(pitch) == -front  # nose up = negative pitch about +y (FLU)
    # ccw rotor: reaction moment clockwise seen from above -> yaw decreases.
    spins_ccw = IRIS.rotors[rotor].direction == "ccw"
    assert (yaw < 0) == spins_ccw and abs(yaw) > 1e-5


def _reference_solution(plant, x0, cmd, t_end):
    def f(_t, x):
        return plant.derivative(x, cmd)
    sol = solve_ivp(f, (0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    x = sol.y[:, -1]
    x[QUAT] /= np.linalg.norm(x[QUAT])
    return x


def test_rk4_error_shrinks_sixteenfold_when_step_halves():
    plant = Quadrotor(IRIS)
    x0 = plant.hover_state((0, 0, 10))
    x0[RATES] = (0.4, -0.3, 0.2)
    x0[VEL] = (1.0, 0.5, 0.0)
    # Every rotor speeds up from hover (no switch between up/down lag, smooth RHS).
    cmd = IRIS.hover_speed * np.array([1.10, 1.02, 1.06, 1.14])
    ref = _reference_solution(plant, x0, cmd, 0.4)
    errors = [np.linalg.norm(_fly(plant, x0, cmd, 0.4, h) - ref) for h in (0.004, 0.002)]
    assert 12.0 < errors[0] / errors[1] < 20.0


def test_torque_free_spin_conserves_energy_and_angular_momentum():
    af = load_airframe("iris", {"inertia": [0.02, 0.03, 0.04]})
    plant = Quadrotor(af)
    x0 = plant.hover_state((0, 0, 100))
    x0[ROTORS:] = 0.0
    x0[QUAT] = euler_to_quat(0.2, -0.1, 0.5)
    x0[RATES] = (1.5, -0.7, 2.0)
    inertia = np.diag([0.02, 0.03, 0.04])

    def invariants(x):
        w = x[RATES]
        return 0.5 * w @ inertia @ w, _world(x[QUAT]).apply(inertia @ w)

    e0, h0 = invariants(x0)
    x = _fly(plant, x0, [0.0] * 4, 3.0, 0.002)
    e1, h1 = invariants(x)
    assert abs(e1 - e0) / e0 < 1e-8
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-8
    assert not np.allclose(x[RATES], x0[RATES], atol=1e-2)  # it really tumbled


def _euler_rhs(af, x, cmd):
    """(2.21)–(2.25) in ZYX Euler angles, written out from the thesis' matrices."""
    v, eta, w, om = x[3:6], x[6:9], x[9:12], x[12:16]
    phi, th, psi = eta
    c, s, t = np.cos, np.sin, np.tan
    R = np.array([  # (2.22)
        [c(th) * c(psi), s(phi) * s(th) * c(psi) - c(phi) * s(psi),
         c(phi) * s(th) * c(psi) + s(phi) * s(psi)],
        [c(th) * s(psi), s(phi) * s(th) * s(psi) + c(phi) * c(psi),
         c(phi) * s(th) * s(psi) - s(phi) * c(psi)],
        [-s(th), s(phi) * c(th), c(phi) * c(th)],
    ])
    T = np.array([  # (2.23)
        [1, s(phi) * t(th), c(phi) * t(th)],
        [0, c(phi), -s(phi)],
        [0, s(phi) / c(th), c(phi) / c(th)],
    ])
    F = af.thrust_constants * om**2  # (2.24)
    ft, tx, ty, tz = af.effectiveness @ F  # (2.25), general rotor positions
    inertia = np.diag(af.inertia)
    wdot = np.linalg.solve(inertia, -np.cross(w, inertia @ w) + np.array([tx, ty, tz]))
    vdot = -GRAVITY * np.array([0, 0, 1]) + R @ np.array([0, 0, ft]) / af.mass
    tau = np.where(cmd > om, af.motor.time_constant_up, af.motor.time_constant_down)
    return np.concatenate([v, vdot, T @ w, wdot, (cmd - om) / tau])


def test_quaternion_model_equals_zyx_euler_form():
    af = load_airframe("iris", {"motor": {"rotor_drag_coefficient": 0.0}})
    plant = Quadrotor(af)
    eta0 = np.array([0.1, -0.2, 0.4])
    cmd = af.hover_speed * np.array([1.03, 0.99, 1.01, 1.04])
    x0 = plant.hover_state((0, 0, 10))
    x0[QUAT] = euler_to_quat(*eta0)
    x0[RATES] = (0.3, 0.2, -0.1)
    y0 = np.concatenate([x0[0:6], eta0, x0[RATES], x0[ROTORS:]])
    sol = solve_ivp(lambda _t, y: _euler_rhs(af, y, cmd), (0, 0.6), y0, method="DOP853",
                    rtol=1e-11, atol=1e-11)
    y = sol.y[:, -1]
    x = _fly(plant, x0, cmd, 0.6, 0.001)
    assert np.allclose(x[POS], y[0:3], atol=1e-7)
    assert np.allclose(x[VEL], y[3:6], atol=1e-7)
    assert np.allclose(quat_to_euler(x[QUAT]), y[6:9], atol=1e-7)
    assert np.allclose(x[RATES], y[9:12], atol=1e-7)
    # the rotation (2.22) of the final angles equals the quaternion's
    assert np.allclose(Rotation.from_euler("ZYX", y[8:5:-1]).as_matrix(),
                       _world(x[QUAT]).as_matrix(), atol=1e-7)


def test_rotor_drag_acts_against_relative_wind():
    plant = Quadrotor(IRIS)
    x = plant.hover_state((0, 0, 10))
    cmd = x[ROTORS:]
    wind = (3.0, -1.0, 0.0)
    a = plant.derivative(x, cmd, wind)[VEL]
    expected = 0.000175 * 4 * IRIS.hover_speed * np.array([3.0, -1.0]) / IRIS.mass
    assert np.allclose(a[:2], expected, rtol=1e-12)
    # Moving with the air: no drag.
    x[VEL] = wind
    assert np.allclose(plant.derivative(x, cmd, wind)[VEL][:2], 0.0, atol=1e-14)


def test_motor_lag_up_and_down_time_constants():
    plant = Quadrotor(IRIS)
    x = plant.hover_state((0, 0, 10))
    x[ROTORS:] = 500.0
    cmd = np.array([900.0, 100.0, 500.0, 2000.0])  # last is above the limit
    t = 0.02
    x1 = _fly(plant, x, cmd, t, 0.0005)
    om = x1[ROTORS:]
    assert om[0] == pytest.approx(900 - 400 * math.exp(-t / 0.0125), rel=1e-6)
    assert om[1] == pytest.approx(100 + 400 * math.exp(-t / 0.025), rel=1e-6)
    assert om[2] == pytest.approx(500.0)
    assert om[3] == pytest.approx(1100 - 600 * math.exp(-t / 0.0125), rel=1e-6)
