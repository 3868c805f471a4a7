"""Multirotor airframes: data files with cited sources, loaded into a validated ``Airframe``.

Built-in airframes live in ``uavmission/data/airframes/<name>.yaml`` (``iris`` is the
default: PX4's Gazebo-classic SITL Iris). A user adds one by writing a file of the same
shape and passing its path wherever an airframe name is accepted.

Frames: body x forward, y left, z up (FLU); rotor positions in metres from the centre of
mass. Thrust F_i = K_i Ω_i² and reaction moment ∓C_i F_i about body z (2.24); the sign
is set by the spin direction (a rotor spinning counter-clockwise seen from above pushes the
body clockwise, about -z).
"""

from __future__ import annotations

import math
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, model_validator

from uavmission.errors import InputError, Problem

GRAVITY = 9.80665  # standard gravity (m/s²), also PX4's CONSTANTS_ONE_G


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class MotorParameters(_Strict):
    """Motor and propeller constants (shared by all rotors unless a rotor overrides one)."""

    motor_constant: PositiveFloat = Field(description="K in F = K Ω² (N s²/rad²). (2.24)")
    moment_constant: PositiveFloat = Field(description="C in τ = C F (m). (2.24)")
    max_speed: PositiveFloat = Field(description="Rotor speed limit Ω_max (rad/s).")
    min_speed: float = Field(0.0, ge=0.0, description="Lowest commanded speed (rad/s).")
    time_constant_up: PositiveFloat = Field(description="First-order lag spinning up (s).")
    time_constant_down: PositiveFloat = Field(description="First-order lag spinning down (s).")
    rotor_drag_coefficient: float = Field(
        0.0, ge=0.0,
        description="In-plane rotor drag per rotor: F = -c |Ω| v_air⊥ (N s/m per rad/s).",
    )

    @model_validator(mode="after")
    def _speeds(self) -> MotorParameters:
        if self.min_speed >= self.max_speed:
            raise ValueError(f"min_speed ({self.min_speed:g}) must be below max_speed "
                             f"({self.max_speed:g})")
        return self


class Rotor(_Strict):
    position: tuple[float, float, float] = Field(description="[x, y, z] from the CoM (m, FLU).")
    direction: Literal["ccw", "cw"] = Field(description="Spin seen from above.")
    motor_constant: PositiveFloat | None = None
    moment_constant: PositiveFloat | None = None


class Airframe(_Strict):
    """A multirotor with rotors whose axes are parallel to body z."""

    name: str
    description: str = ""
    sources: list[str] = Field(min_length=1, description="Where every number comes from.")
    mass: PositiveFloat = Field(description="Total mass m (kg).")
    mass_parts: dict[str, PositiveFloat] = Field(
        default_factory=dict, description="What the mass is made of (kg), for the record."
    )
    inertia: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        description="Principal moments [Ixx, Iyy, Izz] about body axes (kg m²)."
    )
    motor: MotorParameters
    rotors: list[Rotor] = Field(min_length=3)

    @model_validator(mode="after")
    def _physical(self) -> Airframe:
        ixx, iyy, izz = self.inertia
        # Triangle inequality of principal moments: any real rigid body satisfies it.
        if ixx + iyy < izz or iyy + izz < ixx or ixx + izz < iyy:
            raise ValueError("inertia violates the triangle inequality of principal moments")
        if self.mass_parts and not math.isclose(sum(self.mass_parts.values()), self.mass,
                                                rel_tol=1e-6):
            raise ValueError(f"mass_parts sum to {sum(self.mass_parts.values()):g} kg, "
                             f"not mass {self.mass:g} kg")
        if self.max_thrust <= self.mass * GRAVITY:
            raise ValueError(f"the rotors' maximum thrust {self.max_thrust:.4g} N cannot lift "
                             f"the weight {self.mass * GRAVITY:.4g} N")
        if np.linalg.matrix_rank(self.effectiveness) < 4:
            raise ValueError("rotor layout cannot produce independent thrust, roll, pitch "
                             "and yaw moments")
        return self

    # ------------------------------------------------------------------ derived arrays
    @cached_property
    def positions(self) -> np.ndarray:
        """(n, 3) rotor positions (m)."""
        return np.array([r.position for r in self.rotors], dtype=float)

    @cached_property
    def spin(self) -> np.ndarray:
        """(n,) +1 for ccw, -1 for cw (sign of the rotor's angular velocity about body z)."""
        return np.array([1.0 if r.direction == "ccw" else -1.0 for r in self.rotors])

    @cached_property
    def thrust_constants(self) -> np.ndarray:
        """(n,) K_i (2.24)."""
        return np.array([r.motor_constant or self.motor.motor_constant for r in self.rotors])

    @cached_property
    def moment_constants(self) -> np.ndarray:
        """(n,) C_i (2.24)."""
        return np.array([r.moment_constant or self.motor.moment_constant for r in self.rotors])

    @cached_property
    def effectiveness(self) -> np.ndarray:
        """(4, n) map from rotor thrusts F_i (N) to [F_T, τx, τy, τz] (N, N m).

        The general form of (2.25): τ = Σ r_i × F_i e_z plus the reaction moment
        -spin_i C_i F_i about z.
        """
        p = self.positions
        return np.vstack([
            np.ones(len(p)), p[:, 1], -p[:, 0], -self.spin * self.moment_constants
        ])

    @cached_property
    def max_rotor_thrust(self) -> np.ndarray:
        """(n,) K_i Ω_max² (N)."""
        return self.thrust_constants * self.motor.max_speed**2

    @property
    def max_thrust(self) -> float:
        """F_T^max, all rotors at Ω_max (N)."""
        return float(np.sum(self.max_rotor_thrust))

    @property
    def hover_speed(self) -> float:
        """Common rotor speed that balances the weight, sqrt(m g / ΣK_i) (rad/s)."""
        return math.sqrt(self.mass * GRAVITY / float(np.sum(self.thrust_constants)))

    @property
    def inertia_matrix(self) -> np.ndarray:
        return np.diag(self.inertia)


def max_horizontal_accel(airframe: Airframe, max_vertical_accel: float) -> float:
    """a_xy^max = sqrt((F_T^max/m)² - (g + a_z^max)²), (2.27).

    Returns 0 when the airframe cannot even give ``max_vertical_accel`` upwards.
    """
    a_total = airframe.max_thrust / airframe.mass
    vertical = GRAVITY + max_vertical_accel
    return math.sqrt(max(a_total**2 - vertical**2, 0.0))


# ---------------------------------------------------------------------- loading
def builtin_airframes() -> list[str]:
    """Names of the airframes shipped with the package."""
    folder = resources.files("uavmission") / "data" / "airframes"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _yaml_line(text: str, path: tuple[str | int, ...]) -> int | None:
    """1-based line of the YAML node at ``path`` (best effort: deepest node found)."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None
    line = None
    for key in path:
        if node is None:
            break
        line = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            node = next((v for k, v in node.value if k.value == str(key)), None)
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and key < len(
            node.value
        ):
            node = node.value[key]
        else:
            node = None
    if node is not None:
        line = node.start_mark.line + 1
    return line


def parse_airframe(text: str, file: str, overrides: dict | None = None) -> Airframe:
    """Validate airframe YAML ``text`` (named ``file`` in messages), then apply ``overrides``.

    ``overrides`` is a partial mapping of the same shape (e.g. ``{"mass": 1.7}`` or
    ``{"motor": {"time_constant_up": 0.02}}``), merged key by key.
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputError(Problem(file, f"not valid YAML: {exc}",
                                 line=None if mark is None else mark.line + 1)) from None
    if not isinstance(data, dict):
        raise InputError(Problem(file, "an airframe file must be a mapping"))
    if overrides:
        data = _merge(data, overrides)
        if "mass" in overrides and "mass_parts" not in overrides:
            data.pop("mass_parts", None)  # the breakdown no longer describes the new mass
    try:
        return Airframe.model_validate(data)
    except ValidationError as exc:
        problems = []
        for e in exc.errors():
            loc = tuple(e["loc"])
            problems.append(Problem(file, e["msg"], ".".join(str(p) for p in loc),
                                    _yaml_line(text, loc)))
        raise InputError(problems) from None


def load_airframe(name_or_path: str | Path, overrides: dict | None = None) -> Airframe:
    """Load a built-in airframe by name (``"iris"``) or a user's airframe YAML by path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        if not candidate.is_file():
            raise InputError(Problem(str(candidate), "airframe file not found"))
        return parse_airframe(candidate.read_text(encoding="utf-8"), str(candidate), overrides)
    name = str(name_or_path)
    if name not in builtin_airframes():
        raise InputError(Problem(name, "unknown airframe; built-in: "
                                 + ", ".join(builtin_airframes())
                                 + " (or give the path of a .yaml airframe file)"))
    res = resources.files("uavmission") / "data" / "airframes" / f"{name}.yaml"
    return parse_airframe(res.read_text(encoding="utf-8"), f"airframe:{name}", overrides)


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out
