"""The ``simulation`` section of a mission file: plant, commanding, disturbances, gains.

Every field has a default, so a mission without the section simulates the default Iris
behind PX4's default gains in calm air with perfect navigation. The command-line flags of
``uavmission simulate`` override the matching fields.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    PositiveInt,
    create_model,
    model_validator,
)

from uavmission.config import limits as lim
from uavmission.controllers.px4 import LoopRates, Px4Gains
from uavmission.disturbances.baro import BaroProfile
from uavmission.disturbances.gps import PROFILES, GpsProfile

_BARO = BaroProfile()
# k of the navigation margin k·σ_h (docs/benchmarks.md, "Navigation-error margin").
DEFAULT_MARGIN_SIGMAS = 3.0


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# PX4 gains: one optional field per Px4Gains attribute (same lower-cased PX4 names), so
# the mission lists only what it changes, e.g. ``controller: {mpc_xy_p: 1.2}``.
_GainOverrides = create_model(
    "GainOverrides",
    __base__=_Strict,
    **{f.name: (NonNegativeFloat | None,
                Field(None, le=lim.MAX_GAIN, description=f"PX4 {f.name.upper()} override"))
       for f in fields(Px4Gains)},
)


# Gains the controller divides by (filter cut-offs, hover thrust, thrust limit): > 0.
_POSITIVE_GAINS = ("mpc_veld_lp", "imu_dgyro_cutoff", "mpc_thr_hover", "mpc_thr_max")


class GainOverrides(_GainOverrides):  # type: ignore[misc, valid-type]
    """PX4 parameters to change from PX4's defaults (names lower-cased)."""

    @model_validator(mode="after")
    def _positive(self) -> GainOverrides:
        for name in _POSITIVE_GAINS:
            value = getattr(self, name)
            if value is not None and value <= 0.0:
                raise ValueError(f"{name} must be > 0, got {value:g}")
        return self

    def to_gains(self) -> Px4Gains:
        return Px4Gains(**{k: v for k, v in self.model_dump().items() if v is not None})


class Rates(_Strict):
    position_hz: PositiveFloat = Field(
        50.0, le=lim.MAX_RATE_HZ, description="Position/velocity loop (Hz)."
    )
    attitude_hz: PositiveFloat = Field(
        250.0, le=lim.MAX_RATE_HZ, description="Attitude loop (Hz)."
    )
    rate_hz: PositiveFloat = Field(
        250.0, ge=250.0, le=lim.MAX_RATE_HZ,
        description="Body-rate loop and plant integration step (Hz; ≥ 250, i.e. a step of "
        "at most 4 ms).",
    )

    @model_validator(mode="after")
    def _divides(self) -> Rates:
        self.to_loop_rates().divisors()  # ValueError names the offending rate
        return self

    def to_loop_rates(self) -> LoopRates:
        return LoopRates(self.position_hz, self.attitude_hz, self.rate_hz)


class FeedForwardSettings(_Strict):
    """What the offboard node adds to the planned acceleration it sends to PX4.

    Off everywhere = PX4's plain pos+vel+acc setpoint; the defaults make a vehicle that is
    on the planned path stay on it (see ``uavmission.controllers.px4.FeedForward``). On
    the MPC path of gazebo-experiment-1 at 2 m/s (Iris, calm air, default PX4 gains) the
    RMS horizontal error is 0.31 m with everything off and 0.07 m with the defaults.
    """

    rotor_drag: bool = Field(
        True, description="Add k v_ref, k = Σ c_d Ω_hover / m from the airframe (1/s): the "
        "rotor drag the vehicle will meet at the planned velocity."
    )
    rotor_drag_per_speed: NonNegativeFloat | None = Field(
        None, le=lim.MAX_GAIN, description="Override of k (1/s); None: from the airframe."
    )
    d_term: bool = Field(
        True, description="Scale the acceleration by 1 + MPC_XY_VEL_D_ACC: PX4's velocity "
        "D term acts on the measured acceleration and removes that share of it."
    )
    lead: NonNegativeFloat = Field(
        0.1, le=1.0, description="Take the planned acceleration this far ahead (s) to "
        "make up for the attitude loop's lag (a jerk feed-forward; 0.1 s measured best "
        "on the Iris with PX4's default attitude gains, 1/MC_ROLL_P = 0.15 s)."
    )


_WIND = lim.MAX_WIND_SPEED
DEFAULT_MAX_STEPS = lim.DEFAULT_LIMITS.max_steps


class GustSettings(_Strict):
    start: NonNegativeFloat = Field(le=lim.MAX_DURATION, description="Time the gust begins (s).")
    duration: PositiveFloat = Field(
        le=lim.MAX_DURATION, description="Rise and fall time of the 1−cos gust (s)."
    )
    amplitude: NonNegativeFloat = Field(le=_WIND, description="Peak horizontal speed (m/s).")
    direction_deg: float = Field(0.0, description="Blowing from, clockwise from north (deg).")
    vertical: float = Field(0.0, ge=-_WIND, le=_WIND,
                            description="Peak vertical speed, + up (m/s).")


class WindSettings(_Strict):
    speed: NonNegativeFloat = Field(0.0, le=_WIND, description="Mean wind speed (m/s).")
    direction_deg: float = Field(
        0.0, description="Where the mean wind blows from, clockwise from north (deg)."
    )
    turbulence: Literal["none", "light", "moderate", "severe"] = Field(
        "none", description="Dryden turbulence (MIL-F-8785C low altitude) severity."
    )
    w20: PositiveFloat | None = Field(
        None, le=_WIND, description="Wind speed at 20 ft setting the turbulence intensity (m/s); "
        "default from the severity (15/30/45 kt)."
    )
    gusts: list[GustSettings] = Field(default_factory=list, description="1−cos gusts.")


class GpsSettings(_Strict):
    profile: Literal["none", "gps", "rtk"] = Field("none", description="Error profile.")
    bias_sigma: NonNegativeFloat | None = Field(
        None, le=lim.MAX_COORDINATE, description="Bias σ override (m)."
    )
    bias_tau: PositiveFloat | None = Field(
        None, le=lim.MAX_DURATION, description="Bias correlation time (s)."
    )
    noise_sigma: NonNegativeFloat | None = Field(
        None, le=lim.MAX_COORDINATE, description="White noise σ (m)."
    )
    velocity_sigma: NonNegativeFloat | None = Field(
        None, le=lim.MAX_SPEED, description="Velocity σ (m/s)."
    )
    margin_sigmas: NonNegativeFloat = Field(
        DEFAULT_MARGIN_SIGMAS, le=10.0,
        description="k of the navigation margin: the planner, the safety guard and the "
        "exporters keep the *estimated* position k·σ_h inside the area and outside every "
        "no-fly zone (σ_h: the profile's per-axis horizontal σ, √(bias² + white²)), so "
        "the true position stays inside; 0 turns the margin off.",
    )

    def error_profile(self) -> GpsProfile:
        """The named profile with this section's overrides applied."""
        over = {k: getattr(self, k) for k in ("bias_sigma", "bias_tau", "noise_sigma",
                                               "velocity_sigma") if getattr(self, k) is not None}
        return replace(PROFILES[self.profile], **over)

    def margin(self) -> float:
        """The navigation-error margin k·σ_h (m)."""
        return float(self.margin_sigmas) * self.error_profile().horizontal_sigma


class HeightSettings(_Strict):
    source: Literal["baro", "gps"] = Field(
        "baro", description="Where the altitude estimate comes from: `baro` (PX4's "
        "default height reference, EKF2_HGT_REF) or `gps` (the profile's vertical error).")
    bias_sigma: NonNegativeFloat = Field(
        _BARO.bias_sigma, le=lim.MAX_COORDINATE,
        description="σ of the barometer's drifting offset (m).")
    bias_tau: PositiveFloat = Field(
        _BARO.bias_tau, le=lim.MAX_DURATION,
        description="Correlation time of that offset (s).")
    noise_sigma: NonNegativeFloat = Field(
        _BARO.noise_sigma, le=lim.MAX_COORDINATE,
        description="White height noise σ (m).")

    def profile(self) -> BaroProfile | None:
        """The barometer model, or None when the height comes from GPS."""
        if self.source != "baro":
            return None
        return BaroProfile(self.bias_sigma, self.bias_tau, self.noise_sigma)


class Simulation(_Strict):
    """How ``uavmission simulate`` flies the mission."""

    plant: Literal["double-integrator", "quadrotor"] = Field(
        "quadrotor", description="Vehicle model: ideal (2.26) or full quadrotor (2.21)."
    )
    command: Literal["setpoint", "waypoint-slice", "trajectory"] = Field(
        "setpoint",
        description="`setpoint`: the MPC's position/velocity/acceleration every planner "
        "step; `waypoint-slice`: solve every `slice_steps` steps and fly the predicted "
        "positions (thesis 2.6.6); `trajectory`: track the plan computed beforehand.",
    )
    slice_steps: PositiveInt = Field(
        5, le=DEFAULT_MAX_STEPS, description="Planner steps per slice (count)."
    )
    waypoint_feed_forward: bool = Field(
        True,
        description="`waypoint-slice`: send each predicted position with its predicted "
        "velocity (PX4 position+velocity setpoint); false: position only, which the PX4 "
        "position loop follows about v / MPC_XY_P behind.",
    )
    airframe: str = Field(
        "iris", max_length=4096,
        description="Built-in airframe name or path of an airframe YAML file, relative "
        "to the mission file's folder; it must lie inside that folder (or be a bundled "
        "airframe) unless `allow_any_airframe` is true.",
    )
    allow_any_airframe: bool = Field(
        False,
        description="Load an airframe file from anywhere (outside the mission's folder); "
        "the command-line equivalent is `--allow-any-airframe`.",
    )
    airframe_overrides: dict = Field(
        default_factory=dict,
        description="Partial airframe mapping merged over the file, e.g. {mass: 1.7}.",
    )
    max_vertical_accel: PositiveFloat = Field(
        4.0, le=lim.MAX_ACCEL,
        description="a_z^max reserved for altitude control in (2.27) (m/s²; PX4's "
        "MPC_ACC_UP_MAX default)."
    )
    controller: GainOverrides = Field(default_factory=GainOverrides)
    feed_forward: FeedForwardSettings = Field(default_factory=FeedForwardSettings)
    rates: Rates = Field(default_factory=Rates)
    wind: WindSettings = Field(default_factory=WindSettings)
    gps: GpsSettings = Field(default_factory=GpsSettings)
    height: HeightSettings = Field(default_factory=HeightSettings)
    tracking_margin: NonNegativeFloat | None = Field(
        None, le=lim.MAX_COORDINATE,
        description="Distance (m) kept from every boundary for how far the vehicle strays "
        "from its reference, combined with the navigation margin as √(nav² + track²): "
        "null = 0 for the "
        "double integrator (it flies its plan exactly) and 0.5 m for the quadrotor "
        "(measured: up to 0.42 m in 3 m/s wind with moderate turbulence, "
        "docs/benchmarks.md).",
    )
    seed: int = Field(
        0, ge=0, le=lim.MAX_SEED,
        description="Seed of every random disturbance (0 … 2⁶⁴ − 1).",
    )


QUADROTOR_TRACKING_MARGIN = 0.5  # m: the quadrotor's worst measured excursion (0.42 m), rounded up


def keep_in_margin(sim: Simulation) -> float:
    """What the planner and guard keep from every boundary in a flown run (m): the
    navigation margin k·σ_h and the tracking margin combined as independent error-budget
    terms, √(nav² + track²).

    Parameters
    ----------
    sim : Simulation
        The run's settings.

    Returns
    -------
    float
    """
    track = sim.tracking_margin
    if track is None:
        track = QUADROTOR_TRACKING_MARGIN if sim.plant == "quadrotor" else 0.0
    return math.hypot(sim.gps.margin(), float(track))
