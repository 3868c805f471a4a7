"""Full multirotor dynamics (2.21)–(2.25) with motor lag and rotor drag, fixed-step RK4.

Frames: world ENU (z up, gravity -g e_z as in (2.21)), body FLU. Attitude is the unit
quaternion q = [w, x, y, z] rotating body vectors into the world (^I R_B of (2.22)); the
Euler form (2.22)–(2.23) is singular at θ = ±90°, the quaternion is not.

State (13 + n floats, n = number of rotors)::

    [0:3]   p        position (m, world)
    [3:6]   v        velocity (m/s, world)
    [6:10]  q        attitude quaternion [w, x, y, z]
    [10:13] ω        body rates [p, q, r] (rad/s, body)
    [13:]   Ω        rotor speeds (rad/s, ≥ 0)

Command: n commanded rotor speeds (rad/s), clipped to [min_speed, max_speed] and held
constant over the step (zero-order hold). The rotors follow with a first-order lag whose
time constant is ``time_constant_up`` when speeding up and ``time_constant_down`` when
slowing (as Gazebo's motor model).

Forces: thrust F_i = K_i Ω_i² along body z and reaction moment -spin_i C_i F_i (2.24);
roll/pitch moments from the rotor positions (the general form of (2.25)); in-plane rotor
drag -c_d Ω_i v_air⊥ at each rotor, with v_air = v − wind (the drag acts against the
relative wind, and its lever arm about the CoM adds a moment).

Speed: the right-hand side works on plain Python floats (no numpy temporaries); for
4-element vectors that is several times faster than numpy in CPython.
"""

from __future__ import annotations

import math

import numpy as np

from uavmission.plants.airframe import GRAVITY, Airframe

POS, VEL, QUAT, RATES, ROTORS = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), 13


class Quadrotor:
    """Plant for an :class:`Airframe` (any number of rotors with axes along body z)."""

    name = "quadrotor"

    def __init__(self, airframe: Airframe, gravity: float = GRAVITY):
        self.airframe = airframe
        self.n = len(airframe.rotors)
        self.state_size = 13 + self.n
        self.command_size = self.n
        self.g = float(gravity)
        self.mass = float(airframe.mass)
        self.ixx, self.iyy, self.izz = (float(v) for v in airframe.inertia)
        m = airframe.motor
        self.omega_min, self.omega_max = float(m.min_speed), float(m.max_speed)
        self.tau_up, self.tau_down = float(m.time_constant_up), float(m.time_constant_down)
        # Per-rotor rows (plain floats): K_i, thrust moment arms (y_i, -x_i), yaw moment
        # per newton (-spin_i C_i), drag coefficient and its lever arm about the CoM.
        eff = airframe.effectiveness
        k = airframe.thrust_constants
        cd = float(m.rotor_drag_coefficient)
        pos = airframe.positions
        self._rotors = tuple(
            (float(k[i]), float(eff[1, i]), float(eff[2, i]), float(eff[3, i]), cd,
             float(pos[i, 0]), float(pos[i, 1]), float(pos[i, 2]))
            for i in range(self.n)
        )

    # ------------------------------------------------------------------ states
    def hover_state(self, position: tuple[float, float, float] = (0.0, 0.0, 0.0),
                    yaw: float = 0.0) -> np.ndarray:
        """At rest, level, rotors at the hover speed sqrt(m g / ΣK) (2.24)."""
        x = np.zeros(self.state_size)
        x[POS] = position
        x[QUAT] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        x[ROTORS:] = self.airframe.hover_speed
        return x

    def clip_command(self, command: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(command, dtype=float), self.omega_min, self.omega_max)

    # ------------------------------------------------------------------ dynamics
    def derivative(self, state: np.ndarray, command: np.ndarray,
                   wind: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """ẋ at ``state`` for (already clipped) rotor-speed ``command`` (numpy in/out)."""
        return np.array(self._f(list(map(float, state)), list(map(float, command)),
                                float(wind[0]), float(wind[1]), float(wind[2])))

    def step(self, state: np.ndarray, command: np.ndarray, dt: float,
             wind: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """One RK4 step of length ``dt`` holding ``command`` and ``wind`` constant."""
        cmd = [min(max(float(c), self.omega_min), self.omega_max) for c in command]
        x = self.step_list(state.tolist(), cmd, float(dt), float(wind[0]), float(wind[1]),
                           float(wind[2]))
        return np.array(x)

    def step_list(self, x: list[float], cmd: list[float], h: float,
                  wx: float = 0.0, wy: float = 0.0, wz: float = 0.0) -> list[float]:
        """RK4 on plain lists (the fast path used by the simulator; ``cmd`` pre-clipped)."""
        f = self._f
        k1 = f(x, cmd, wx, wy, wz)
        h2 = 0.5 * h
        k2 = f([a + h2 * b for a, b in zip(x, k1, strict=True)], cmd, wx, wy, wz)
        k3 = f([a + h2 * b for a, b in zip(x, k2, strict=True)], cmd, wx, wy, wz)
        k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], cmd, wx, wy, wz)
        h6 = h / 6.0
        out = [a + h6 * (b + 2.0 * (c + d) + e)
               for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
        # Project back onto the unit sphere: RK4 keeps |q| = 1 only to O(h⁵) per step.
        qw, qx, qy, qz = out[6], out[7], out[8], out[9]
        inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        out[6], out[7], out[8], out[9] = qw * inv, qx * inv, qy * inv, qz * inv
        return out

    def _f(self, x: list[float], cmd: list[float], wx: float, wy: float,
           wz: float) -> list[float]:
        vx, vy, vz = x[3], x[4], x[5]
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        p, q, r = x[10], x[11], x[12]
        # Rotation body -> world from the quaternion (equal to (2.22) for ZYX angles).
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        # Air-relative velocity in the body frame (R^T (v - wind)), in-plane part only.
        ax_, ay_, az_ = vx - wx, vy - wy, vz - wz
        ubx = r00 * ax_ + r10 * ay_ + r20 * az_
        uby = r01 * ax_ + r11 * ay_ + r21 * az_

        thrust = fbx = fby = tx = ty = tz = 0.0
        out = [0.0] * (13 + self.n)
        tau_up, tau_down = self.tau_up, self.tau_down
        for i, (k, arm_x, arm_y, yaw_per_n, cd, px, py, pz) in enumerate(self._rotors):
            om = x[13 + i]
            fi = k * om * abs(om)  # F_i = K_i Ω_i² (2.24)
            thrust += fi
            tx += arm_x * fi
            ty += arm_y * fi
            tz += yaw_per_n * fi  # ∓C_i F_i by spin direction (2.24)
            if cd:
                s = -cd * abs(om)  # drag force per m/s of in-plane air velocity
                dx, dy = s * ubx, s * uby
                fbx += dx
                fby += dy
                tx -= pz * dy  # r × F with F = (dx, dy, 0)
                ty += pz * dx
                tz += px * dy - py * dx
            err = cmd[i] - om
            out[13 + i] = err / (tau_up if err > 0.0 else tau_down)

        m = self.mass
        out[0], out[1], out[2] = vx, vy, vz
        # m v̇ = -m g e3 + R (F_T e3 + drag) (2.21)
        out[3] = (r00 * fbx + r01 * fby + r02 * thrust) / m
        out[4] = (r10 * fbx + r11 * fby + r12 * thrust) / m
        out[5] = (r20 * fbx + r21 * fby + r22 * thrust) / m - self.g
        # q̇ = ½ q ⊗ [0, ω] (quaternion form of η̇ = T(η) ω, (2.23))
        out[6] = 0.5 * (-qx * p - qy * q - qz * r)
        out[7] = 0.5 * (qw * p + qy * r - qz * q)
        out[8] = 0.5 * (qw * q - qx * r + qz * p)
        out[9] = 0.5 * (qw * r + qx * q - qy * p)
        # I ω̇ = -ω × I ω + τ (2.21), principal axes
        ixx, iyy, izz = self.ixx, self.iyy, self.izz
        out[10] = (tx + (iyy - izz) * q * r) / ixx
        out[11] = (ty + (izz - ixx) * r * p) / iyy
        out[12] = (tz + (ixx - iyy) * p * q) / izz
        return out


# ---------------------------------------------------------------------- attitude helpers
def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles [φ, θ, ψ] (rad) of quaternion(s) [w, x, y, z] (..., 4)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion [w, x, y, z] of ZYX Euler angles (R = Rz(ψ) Ry(θ) Rx(φ), (2.22))."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def tilt_angle(q: np.ndarray) -> np.ndarray:
    """Angle between body z and world z (rad) of quaternion(s) (..., 4)."""
    q = np.asarray(q, dtype=float)
    r22 = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.arccos(np.clip(r22, -1.0, 1.0))
