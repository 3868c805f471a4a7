"""A PX4-like cascaded multirotor controller (thesis 2.4.5, Figure 2.11).

The structure of PX4's mc_pos_control (PositionControl), mc_att_control (AttitudeControl),
mc_rate_control (RateControl) and control_allocator (pseudo-inverse with sequential
desaturation), re-derived here in world ENU / body FLU (PX4 works in NED / FRD; the
gains are the same numbers because every loop is symmetric in the sign flip):

    position P (+ velocity feed-forward)        50 Hz
    velocity PID (+ acceleration feed-forward)  50 Hz
    acceleration -> thrust vector (hover thrust, tilt and thrust limits)
    thrust vector + yaw -> attitude setpoint
    quaternion attitude P (reduced attitude first, yaw weighted)   250 Hz
    body-rate PID (derivative on measurement)   250 Hz
    normalised torque/thrust -> actuators by the pseudo-inverse of the effectiveness
    matrix, normalised as PX4 does, desaturated and clipped to [0, 1]

Actuator u_i ∈ [0, 1] is the normalised rotor thrust F_i / F_max,i; the commanded rotor
speed is Ω_max sqrt(u_i) (an ideally linearised ESC, i.e. PX4's THR_MDL_FAC fitted
perfectly). The hover thrust is taken from the airframe (PX4 estimates it online).

All loops run on plain floats: the controller runs at the plant's rate and is on the
simulator's hot path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uavmission.plants.airframe import GRAVITY, Airframe


@dataclass(frozen=True)
class Px4Gains:
    """PX4 parameters (names lower-cased) with PX4's defaults. Units as in PX4."""

    mpc_xy_p: float = 0.95  # position -> velocity (1/s)
    mpc_z_p: float = 1.0
    mpc_xy_vel_p_acc: float = 1.8  # velocity PID -> acceleration (1/s, 1/s², -)
    mpc_xy_vel_i_acc: float = 0.4
    mpc_xy_vel_d_acc: float = 0.2
    mpc_z_vel_p_acc: float = 4.0
    mpc_z_vel_i_acc: float = 2.0
    mpc_z_vel_d_acc: float = 0.0
    mpc_xy_vel_max: float = 12.0  # m/s
    mpc_z_vel_max_up: float = 3.0
    mpc_z_vel_max_dn: float = 1.5
    mpc_tiltmax_air: float = 45.0  # deg
    mpc_thr_min: float = 0.12  # normalised collective thrust
    mpc_thr_max: float = 1.0
    mpc_thr_xy_marg: float = 0.3  # thrust kept for horizontal control when z saturates
    mpc_thr_hover: float | None = None  # None: from the airframe, m g / F_T^max
    mc_roll_p: float = 6.5  # attitude error -> rate (1/s)
    mc_pitch_p: float = 6.5
    mc_yaw_p: float = 2.8
    mc_yaw_weight: float = 0.4
    mc_rollrate_max: float = 220.0  # deg/s
    mc_pitchrate_max: float = 220.0
    mc_yawrate_max: float = 200.0
    mc_rollrate_p: float = 0.15  # rate PID -> normalised torque
    mc_rollrate_i: float = 0.2
    mc_rollrate_d: float = 0.003
    mc_rollrate_ff: float = 0.0
    mc_rollrate_k: float = 1.0
    mc_pitchrate_p: float = 0.15
    mc_pitchrate_i: float = 0.2
    mc_pitchrate_d: float = 0.003
    mc_pitchrate_ff: float = 0.0
    mc_pitchrate_k: float = 1.0
    mc_yawrate_p: float = 0.2
    mc_yawrate_i: float = 0.1
    mc_yawrate_d: float = 0.0
    mc_yawrate_ff: float = 0.0
    mc_yawrate_k: float = 1.0
    mc_rr_int_lim: float = 0.3
    mc_pr_int_lim: float = 0.3
    mc_yr_int_lim: float = 0.3
    imu_dgyro_cutoff: float = 30.0  # Hz, low-pass of the rate derivative (D term)
    mpc_veld_lp: float = 5.0  # Hz, low-pass of the velocity derivative (D term)


@dataclass(frozen=True)
class LoopRates:
    """Loop frequencies (Hz). The rate loop runs every controller call."""

    position_hz: float = 50.0
    attitude_hz: float = 250.0
    rate_hz: float = 250.0

    def divisors(self) -> tuple[int, int]:
        """Rate-loop ticks per position and per attitude update; raises if not integers."""
        out = []
        for name, hz in (("position_hz", self.position_hz), ("attitude_hz", self.attitude_hz)):
            ratio = self.rate_hz / hz
            if hz <= 0 or ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(f"{name} ({hz:g}) must divide rate_hz ({self.rate_hz:g})")
            out.append(int(round(ratio)))
        return out[0], out[1]


@dataclass
class Setpoint:
    """Trajectory setpoint in world ENU (NaN-free; ``None`` = no feed-forward)."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float] | None = None
    acceleration: tuple[float, float, float] | None = None
    yaw: float = 0.0


@dataclass
class ControllerStatus:
    """What the last update produced (for logging)."""

    thrust_sp: tuple[float, float, float] = (0.0, 0.0, 0.0)  # normalised, world
    attitude_sp: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rate_sp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_sp: tuple[float, float, float] = (0.0, 0.0, 0.0)  # normalised
    actuators: list[float] = field(default_factory=list)  # u_i after desaturation
    saturated: bool = False  # some actuator at 0 or 1 (demand not fully delivered)


def rotor_drag_per_speed(airframe: Airframe) -> float:
    """Linear rotor-drag deceleration per m/s of airspeed near hover, k = Σ c_d Ω_h / m (1/s).

    The plant's in-plane rotor drag is F = -c_d |Ω_i| v_air⊥ per rotor; at the hover speed
    Ω_h all rotors together decelerate the vehicle by k v (≈ 0.36 m/s² per m/s on the
    Gazebo Iris: at 2 m/s that is 0.73 m/s², a third of the planner's a_max).
    """
    c = float(airframe.motor.rotor_drag_coefficient)
    return c * len(airframe.rotors) * airframe.hover_speed / float(airframe.mass)


@dataclass(frozen=True)
class FeedForward:
    """The acceleration feed-forward an offboard node sends with a planned path.

    PX4's velocity PID adds the setpoint's acceleration as feed-forward, but two things
    in the loop then eat part of it, so a vehicle that is exactly on the reference would
    still drift off it; the node inverts them (the vehicle on the reference then needs no
    feedback at all):

    - the D term acts on the *measured* acceleration, acc_sp = a_ff + P e_v + I − D v̇
      (PX4 PositionControl::_velocityControl), so flying a_ref needs
      a_ff = (1 + MPC_XY_VEL_D_ACC) a_ref (``d_term``);
    - rotor drag decelerates by ``drag_per_speed`` · v (:func:`rotor_drag_per_speed`),
      so a_ff gets + k v_ref (``drag_per_speed``; the node does not know the wind and
      uses the ground velocity, the velocity integrator takes the rest);
    - the thrust vector reaches a new acceleration only after the attitude and rate loops
      have tilted the vehicle (time constant ~1/MC_ROLL_P = 0.15 s), so the acceleration
      is taken ``lead`` seconds ahead on the planned path: a(t + lead) ≈ a + lead · jerk,
      a jerk feed-forward from consecutive planner setpoints.

    ``FeedForward()`` (all zero / off) is PX4's plain offboard pos+vel+acc setpoint.
    """

    lead: float = 0.0  # s
    drag_per_speed: float = 0.0  # 1/s
    d_term: bool = False

    def acceleration(self, gains: Px4Gains, accel_ahead: tuple[float, float, float],
                     velocity: tuple[float, float, float]) -> tuple[float, float, float]:
        """a_ff from the planned acceleration ``lead`` ahead and the planned velocity now."""
        kxy = 1.0 + gains.mpc_xy_vel_d_acc if self.d_term else 1.0
        kz = 1.0 + gains.mpc_z_vel_d_acc if self.d_term else 1.0
        k = self.drag_per_speed
        return (kxy * accel_ahead[0] + k * velocity[0],
                kxy * accel_ahead[1] + k * velocity[1],
                kz * accel_ahead[2])


# ---------------------------------------------------------------------- quaternion helpers
def _qmul(a: tuple, b: tuple) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def _qconj(a: tuple) -> tuple[float, float, float, float]:
    return (a[0], -a[1], -a[2], -a[3])


def _body_z(q: tuple) -> tuple[float, float, float]:
    w, x, y, z = q
    return (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))


def _rotation_between(u: tuple, v: tuple) -> tuple[float, float, float, float]:
    """Shortest-arc quaternion rotating unit vector u onto unit vector v."""
    cx = u[1] * v[2] - u[2] * v[1]
    cy = u[2] * v[0] - u[0] * v[2]
    cz = u[0] * v[1] - u[1] * v[0]
    w = 1.0 + u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    if n < 1e-9:  # opposite vectors: caller handles (PX4 falls back to the full attitude)
        return (0.0, 1.0, 0.0, 0.0)
    return (w / n, cx / n, cy / n, cz / n)


def _from_matrix_columns(bx: tuple, by: tuple, bz: tuple) -> tuple[float, float, float, float]:
    """Quaternion of the rotation whose columns are the body axes (Shepperd's method)."""
    m00, m10, m20 = bx
    m01, m11, m21 = by
    m02, m12, m22 = bz
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return q if q[0] >= 0 else (-q[0], -q[1], -q[2], -q[3])


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


# ---------------------------------------------------------------------- allocation
def normalized_mix(airframe: Airframe) -> np.ndarray:
    """(n, 4) map from normalised [roll, pitch, yaw, thrust] to actuators u_i.

    The pseudo-inverse of the effectiveness matrix with respect to u (F_i = u_i F_max,i),
    with PX4's normalisation: roll and pitch columns scaled together so their norm is
    sqrt(n_nonzero / 2) (±0.707 per motor on a symmetric quad), yaw by its largest entry,
    thrust so that a unit collective gives u_i = 1 on average.
    """
    eff = airframe.effectiveness * airframe.max_rotor_thrust  # (4, n) per unit u
    eff = eff[[1, 2, 3, 0]]  # rows: roll, pitch, yaw, thrust
    mix = np.linalg.pinv(eff)
    scale = []
    for col in (0, 1):
        nz = int(np.sum(np.abs(mix[:, col]) > 1e-3 * np.abs(mix[:, col]).max()))
        scale.append(math.sqrt(float(mix[:, col] @ mix[:, col]) / (nz / 2.0)))
    rp = max(scale)
    mix[:, 0] /= rp
    mix[:, 1] /= rp
    mix[:, 2] /= float(np.abs(mix[:, 2]).max())
    nz = int(np.sum(np.abs(mix[:, 3]) > 1e-6))
    mix[:, 3] /= float(mix[:, 3].sum()) / nz
    return mix


def _desaturation_gain(vec: list[float], u: list[float]) -> float:
    """Gain k so that u + k vec pulls the most saturated actuators back to [0, 1]."""
    k_min = k_max = 0.0
    for vi, ui in zip(vec, u, strict=True):
        if abs(vi) < 1e-9:
            continue
        if ui < 0.0:
            k = -ui / vi
            k_min, k_max = min(k_min, k), max(k_max, k)
        elif ui > 1.0:
            k = (1.0 - ui) / vi
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def _desaturate(u: list[float], vec: list[float]) -> None:
    """Slide u along ``vec`` to reduce saturation (PX4's sequential desaturation idea).

    First by the gain that removes the worst saturation, then half of what remains (so a
    saturation on both sides is split evenly).
    """
    for factor in (1.0, 0.5):
        k = factor * _desaturation_gain(vec, u)
        if k:
            for i, vi in enumerate(vec):
                u[i] += k * vi


# ---------------------------------------------------------------------- controller
class Px4Controller:
    """Cascaded position/attitude/rate controller producing rotor-speed commands."""

    def __init__(self, airframe: Airframe, gains: Px4Gains | None = None,
                 rates: LoopRates | None = None):
        self.airframe = airframe
        self.gains = gains or Px4Gains()
        self.rates = rates or LoopRates()
        self.pos_div, self.att_div = self.rates.divisors()
        self.dt = 1.0 / self.rates.rate_hz
        self.n = len(airframe.rotors)
        g = self.gains
        self.hover_thrust = (g.mpc_thr_hover if g.mpc_thr_hover is not None
                             else airframe.mass * GRAVITY / airframe.max_thrust)
        self.omega_max = float(airframe.motor.max_speed)
        self.omega_min = float(airframe.motor.min_speed)
        mix = normalized_mix(airframe)
        self._mix_cols = [mix[:, j].tolist() for j in range(4)]  # roll, pitch, yaw, thrust
        # Attitude gains with PX4's yaw-weight compensation.
        self._yaw_w = _clamp(g.mc_yaw_weight, 0.0, 1.0)
        yaw_gain = g.mc_yaw_p / self._yaw_w if self._yaw_w > 1e-4 else g.mc_yaw_p
        self._att_p = (g.mc_roll_p, g.mc_pitch_p, yaw_gain)
        self._rate_max = tuple(math.radians(v) for v in
                               (g.mc_rollrate_max, g.mc_pitchrate_max, g.mc_yawrate_max))
        k = (g.mc_rollrate_k, g.mc_pitchrate_k, g.mc_yawrate_k)
        self._rp = tuple(k[i] * v for i, v in
                         enumerate((g.mc_rollrate_p, g.mc_pitchrate_p, g.mc_yawrate_p)))
        self._ri = tuple(k[i] * v for i, v in
                         enumerate((g.mc_rollrate_i, g.mc_pitchrate_i, g.mc_yawrate_i)))
        self._rd = tuple(k[i] * v for i, v in
                         enumerate((g.mc_rollrate_d, g.mc_pitchrate_d, g.mc_yawrate_d)))
        self._rff = (g.mc_rollrate_ff, g.mc_pitchrate_ff, g.mc_yawrate_ff)
        self._rlim = (g.mc_rr_int_lim, g.mc_pr_int_lim, g.mc_yr_int_lim)
        self.reset()

    def reset(self) -> None:
        self._tick = 0
        self._vel_int = [0.0, 0.0, 0.0]
        self._vel_prev: list[float] | None = None
        self._vel_dot = [0.0, 0.0, 0.0]
        self._rate_int = [0.0, 0.0, 0.0]
        self._rate_prev: list[float] | None = None
        self._rate_dot = [0.0, 0.0, 0.0]
        self._thr_sp = (0.0, 0.0, self.hover_thrust)
        self._q_sp = (1.0, 0.0, 0.0, 0.0)
        self._rate_sp = (0.0, 0.0, 0.0)
        self._saturated = False
        self.status = ControllerStatus(actuators=[self.hover_thrust] * self.n)

    # ------------------------------------------------------------------ entry point
    def update(self, state: list[float] | np.ndarray, sp: Setpoint) -> list[float]:
        """One rate-loop tick from the (estimated) plant state; returns rotor speeds (rad/s).

        ``state`` uses the quadrotor plant's layout: p, v, q, ω (rotor speeds ignored).
        """
        x = state.tolist() if isinstance(state, np.ndarray) else state
        q = (x[6], x[7], x[8], x[9])
        if self._tick % self.pos_div == 0:
            self._position_loop(x, sp, self.pos_div * self.dt)
        if self._tick % self.att_div == 0:
            self._attitude_loop(q)
        self._tick += 1
        torque = self._rate_loop((x[10], x[11], x[12]))
        thrust = math.sqrt(sum(c * c for c in self._thr_sp))
        u = self._allocate(torque, thrust)
        self.status = ControllerStatus(self._thr_sp, self._q_sp, self._rate_sp, torque, u,
                                       self._saturated)
        wmax, wmin = self.omega_max, self.omega_min
        return [max(wmax * math.sqrt(ui), wmin) for ui in u]

    # ------------------------------------------------------------------ position
    def _position_loop(self, x: list[float], sp: Setpoint, dt: float) -> None:
        g = self.gains
        pos, vel = x[0:3], x[3:6]
        kp = (g.mpc_xy_p, g.mpc_xy_p, g.mpc_z_p)
        vff = sp.velocity or (0.0, 0.0, 0.0)
        vel_sp = [vff[i] + kp[i] * (sp.position[i] - pos[i]) for i in range(3)]
        # Speed limits (PX4 constrains the horizontal norm and the vertical separately).
        vxy = math.hypot(vel_sp[0], vel_sp[1])
        if vxy > g.mpc_xy_vel_max:
            vel_sp[0] *= g.mpc_xy_vel_max / vxy
            vel_sp[1] *= g.mpc_xy_vel_max / vxy
        vel_sp[2] = _clamp(vel_sp[2], -g.mpc_z_vel_max_dn, g.mpc_z_vel_max_up)

        # Velocity derivative for the D term: low-passed finite difference (PX4 uses the
        # estimator's filtered acceleration).
        if self._vel_prev is not None:
            alpha = dt / (dt + 1.0 / (2 * math.pi * g.mpc_veld_lp))
            for i in range(3):
                raw = (vel[i] - self._vel_prev[i]) / dt
                self._vel_dot[i] += alpha * (raw - self._vel_dot[i])
        self._vel_prev = list(vel)

        kvp = (g.mpc_xy_vel_p_acc, g.mpc_xy_vel_p_acc, g.mpc_z_vel_p_acc)
        kvi = (g.mpc_xy_vel_i_acc, g.mpc_xy_vel_i_acc, g.mpc_z_vel_i_acc)
        kvd = (g.mpc_xy_vel_d_acc, g.mpc_xy_vel_d_acc, g.mpc_z_vel_d_acc)
        aff = sp.acceleration or (0.0, 0.0, 0.0)
        vel_err = [vel_sp[i] - vel[i] for i in range(3)]
        acc_sp = [aff[i] + kvp[i] * vel_err[i] + self._vel_int[i] - kvd[i] * self._vel_dot[i]
                  for i in range(3)]
        thr = self._acceleration_to_thrust(acc_sp)

        # Anti-windup, as PX4: vertical — stop integrating into a thrust limit; horizontal —
        # tracking anti-windup on the acceleration the limited thrust actually produces.
        if (thr[2] <= g.mpc_thr_min + 1e-9 and vel_err[2] <= 0.0) or (
                thr[2] >= g.mpc_thr_max - 1e-9 and vel_err[2] >= 0.0):
            vel_err[2] = 0.0
        produced = (thr[0] * GRAVITY / self.hover_thrust, thr[1] * GRAVITY / self.hover_thrust)
        if acc_sp[0] ** 2 + acc_sp[1] ** 2 > produced[0] ** 2 + produced[1] ** 2:
            # PX4's 2 / MPC_XY_VEL_P_ACC (its parameter range keeps the gain > 0)
            arw = 2.0 / g.mpc_xy_vel_p_acc if g.mpc_xy_vel_p_acc > 0.0 else 0.0
            vel_err[0] -= arw * (acc_sp[0] - produced[0])
            vel_err[1] -= arw * (acc_sp[1] - produced[1])
        for i in range(3):
            self._vel_int[i] += kvi[i] * vel_err[i] * dt
        # PX4 bounds the vertical integrator to ±g (it must never outweigh gravity).
        self._vel_int[2] = _clamp(self._vel_int[2], -GRAVITY, GRAVITY)
        self._thr_sp = thr
        self._q_sp = self._thrust_to_attitude(thr, sp.yaw)

    def _acceleration_to_thrust(self, acc: list[float]) -> tuple[float, float, float]:
        """Acceleration setpoint -> normalised thrust vector (PX4 _accelerationControl)."""
        g = self.gains
        bz = [acc[0], acc[1], GRAVITY + acc[2]]
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        bz = [c / n for c in bz] if n > 1e-9 else [0.0, 0.0, 1.0]
        # Tilt limit: rotate body z towards world z until the tilt is at most the limit.
        tilt_max = math.radians(g.mpc_tiltmax_air)
        if bz[2] < math.cos(tilt_max):
            h = math.hypot(bz[0], bz[1])
            s = math.sin(tilt_max) / h if h > 1e-9 else 0.0
            bz = [bz[0] * s, bz[1] * s, math.cos(tilt_max)]
        # Collective from the vertical demand only: horizontal acceleration comes from tilt.
        collective = (acc[2] * self.hover_thrust / GRAVITY + self.hover_thrust) / bz[2]
        collective = max(collective, g.mpc_thr_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]
        # Thrust limits: vertical priority, keeping a horizontal margin (MPC_THR_XY_MARG).
        thr_max = g.mpc_thr_max
        xy = math.hypot(thr[0], thr[1])
        margin = min(xy, g.mpc_thr_xy_marg * thr_max)
        z_max = math.sqrt(max(thr_max**2 - margin**2, 0.0))
        thr[2] = min(thr[2], z_max)
        xy_max = math.sqrt(max(thr_max**2 - thr[2] ** 2, 0.0))
        if xy > xy_max:
            thr[0] *= xy_max / xy
            thr[1] *= xy_max / xy
        return (thr[0], thr[1], thr[2])

    @staticmethod
    def _thrust_to_attitude(thr: tuple, yaw: float) -> tuple[float, float, float, float]:
        """Attitude whose body z is along the thrust and whose heading is ``yaw``."""
        n = math.sqrt(thr[0] ** 2 + thr[1] ** 2 + thr[2] ** 2)
        bz = (thr[0] / n, thr[1] / n, thr[2] / n) if n > 1e-9 else (0.0, 0.0, 1.0)
        yc = (-math.sin(yaw), math.cos(yaw), 0.0)
        bx = (yc[1] * bz[2] - yc[2] * bz[1], yc[2] * bz[0] - yc[0] * bz[2],
              yc[0] * bz[1] - yc[1] * bz[0])
        nx = math.sqrt(bx[0] ** 2 + bx[1] ** 2 + bx[2] ** 2)
        bx = (bx[0] / nx, bx[1] / nx, bx[2] / nx)
        by = (bz[1] * bx[2] - bz[2] * bx[1], bz[2] * bx[0] - bz[0] * bx[2],
              bz[0] * bx[1] - bz[1] * bx[0])
        return _from_matrix_columns(bx, by, bz)

    # ------------------------------------------------------------------ attitude
    def _attitude_loop(self, q: tuple) -> None:
        qd = self._q_sp
        ez, ezd = _body_z(q), _body_z(qd)
        red = _rotation_between(ez, ezd)
        # Reduced attitude: tilt first, then a weighted share of the yaw error (PX4).
        degenerate = abs(red[1]) > 1 - 1e-5 or abs(red[2]) > 1 - 1e-5  # ~180° apart
        qd_red = qd if degenerate else _qmul(red, q)
        mix = _qmul(_qconj(qd_red), qd)
        if mix[0] < 0:
            mix = (-mix[0], -mix[1], -mix[2], -mix[3])
        w = self._yaw_w
        a = w * math.acos(_clamp(mix[0], -1.0, 1.0))
        b = w * math.asin(_clamp(mix[3], -1.0, 1.0))
        qd_eff = _qmul(qd_red, (math.cos(a), 0.0, 0.0, math.sin(b)))
        qe = _qmul(_qconj(q), qd_eff)
        sign = 2.0 if qe[0] >= 0 else -2.0
        eq = (sign * qe[1], sign * qe[2], sign * qe[3])
        lim = self._rate_max
        self._rate_sp = tuple(_clamp(self._att_p[i] * eq[i], -lim[i], lim[i]) for i in range(3))

    # ------------------------------------------------------------------ rates
    def _rate_loop(self, rate: tuple) -> tuple[float, float, float]:
        dt = self.dt
        if self._rate_prev is not None:
            alpha = dt / (dt + 1.0 / (2 * math.pi * self.gains.imu_dgyro_cutoff))
            for i in range(3):
                raw = (rate[i] - self._rate_prev[i]) / dt
                self._rate_dot[i] += alpha * (raw - self._rate_dot[i])
        self._rate_prev = list(rate)
        out = []
        for i in range(3):
            err = self._rate_sp[i] - rate[i]
            out.append(self._rp[i] * err + self._rate_int[i] - self._rd[i] * self._rate_dot[i]
                       + self._rff[i] * self._rate_sp[i])
            if not self._saturated:
                # PX4: integrate less for large errors (avoids windup in fast manoeuvres).
                f = err / math.radians(400.0)
                f = max(0.0, 1.0 - f * f)
                lim = self._rlim[i]
                self._rate_int[i] = _clamp(self._rate_int[i] + f * self._ri[i] * err * dt,
                                           -lim, lim)
        return (out[0], out[1], out[2])

    # ------------------------------------------------------------------ allocation
    def _allocate(self, torque: tuple, thrust: float) -> list[float]:
        roll, pitch, yaw, coll = self._mix_cols
        n = self.n
        tx, ty, tz = torque
        u = [coll[i] * thrust + roll[i] * tx + pitch[i] * ty for i in range(n)]
        # Fast path: nothing saturates, so every desaturation gain below would be zero.
        full = [u[i] + yaw[i] * tz for i in range(n)]
        if min(full) > 1e-9 and max(full) < 1.0 - 1e-9:
            self._saturated = False
            return full
        # Roll/pitch first: shift the collective, then reduce roll and pitch if needed.
        _desaturate(u, coll)
        _desaturate(u, roll)
        _desaturate(u, pitch)
        # Yaw last, and only as much as fits: scale its share by k ∈ [-1, 0] (PX4 mixYaw).
        yaw_vec = [yaw[i] * torque[2] for i in range(n)]
        for i in range(n):
            u[i] += yaw_vec[i]
        for factor in (1.0, 0.5):
            k = _clamp(factor * _desaturation_gain(yaw_vec, u), -1.0, 0.0)
            for i in range(n):
                u[i] += k * yaw_vec[i]
            yaw_vec = [(1.0 + k) * v for v in yaw_vec]
        _desaturate(u, coll)
        # Saturated: some actuator sits at (or beyond) a limit after desaturation, so the
        # demanded torque/thrust was not fully delivered.
        self._saturated = any(ui <= 1e-9 or ui >= 1.0 - 1e-9 for ui in u)
        return [_clamp(ui, 0.0, 1.0) for ui in u]
