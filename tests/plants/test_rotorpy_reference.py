"""Independent reference: RotorPy's Multirotor with the same Iris parameters.

Optional: skipped when RotorPy is not installed. Aerodynamics off in both models (RotorPy's
drag terms differ in form), one motor time constant (RotorPy has no up/down split), the
same gravity; both integrate with DOP853 at tight tolerances for 1 s of varying commands.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uavmission.plants.airframe import load_airframe
from uavmission.plants.quadrotor import QUAT, Quadrotor

multirotor = pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy not installed")

TAU = 0.0125
TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}


def _rotorpy_params(af):
    return {
        "mass": af.mass, "Ixx": af.inertia[0], "Iyy": af.inertia[1], "Izz": af.inertia[2],
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {f"r{i + 1}": np.array(r.position) for i, r in enumerate(af.rotors)},
        # RotorPy: yaw moment = dir k_m Ω² about +z; ours: -spin C K Ω² (ccw spin = +1)
        "rotor_directions": -af.spin,
        "rI": np.zeros(3),
        "k_eta": af.motor.motor_constant,
        "k_m": af.motor.moment_constant * af.motor.motor_constant,
        "tau_m": TAU,
        "rotor_speed_min": 0.0, "rotor_speed_max": af.motor.max_speed,
        "motor_noise_std": 0.0,
    }  # fmt: skip


def test_iris_agrees_with_rotorpy_to_1e_8():
    af = load_airframe("iris", {"motor": {"time_constant_up": TAU, "time_constant_down": TAU,
                                          "rotor_drag_coefficient": 0.0}})
    plant = Quadrotor(af, gravity=9.81)  # RotorPy's g
    x = plant.hover_state((0.0, 0.0, 10.0))
    ref = multirotor.Multirotor(
        _rotorpy_params(af),
        initial_state={"x": x[0:3].copy(), "v": np.zeros(3), "q": np.array([0.0, 0, 0, 1]),
                       "w": np.zeros(3), "wind": np.zeros(3),
                       "rotor_speeds": x[13:].copy()},
        control_abstraction="cmd_motor_speeds", aero=False, enable_ground=False,
        integrator_kwargs=TIGHT,
    )
    state = {k: np.array(v, dtype=float) for k, v in ref.initial_state.items()}
    rng = np.random.default_rng(0)
    dt = 0.05
    for _ in range(int(round(1.0 / dt))):
        cmd = af.hover_speed * (1.0 + 0.05 * rng.standard_normal(4))
        state = ref.step(state, {"cmd_motor_speeds": cmd}, dt)
        sol = solve_ivp(lambda _t, s, c=cmd: plant.derivative(s, c), (0.0, dt), x, **TIGHT)
        x = sol.y[:, -1]
        x[QUAT] /= np.linalg.norm(x[QUAT])
    q_ref = np.concatenate([state["q"][3:], state["q"][:3]])  # [x,y,z,w] -> [w,x,y,z]
    assert np.allclose(x[0:3], state["x"], atol=1e-8)
    assert np.allclose(x[3:6], state["v"], atol=1e-8)
    assert np.allclose(x[QUAT], q_ref, atol=1e-8)
    assert np.allclose(x[10:13], state["w"], atol=1e-8)
    assert np.allclose(x[13:], state["rotor_speeds"], atol=1e-6)
    assert np.linalg.norm(x[3:6]) > 0.05  # the commands really moved it
