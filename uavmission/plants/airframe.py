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
import re
import typing
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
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


def bundled_airframes_dir() -> Path:
    """The folder of the bundled airframe files (inside the installed package)."""
    return Path(str(resources.files("uavmission") / "data" / "airframes"))


def _is_path(name: str) -> bool:
    """An airframe given as a file (``*.yaml``, ``*.yml`` or containing a folder) rather
    than a built-in name."""
    return name.endswith((".yaml", ".yml")) or "/" in name or "\\" in name


def resolve_airframe(name: str, mission_path: str | Path, *, allow_any: bool = False,
                     field: str = "simulation.airframe") -> str | Path:
    """Where the mission's ``simulation.airframe`` comes from: a built-in name as is, or a
    file path resolved relative to the mission file's folder.

    Parameters
    ----------
    name
        The ``simulation.airframe`` value.
    mission_path
        The mission file (its folder anchors a relative path and bounds where an airframe
        file may be).
    allow_any
        Accept a file outside the mission's folder and the bundled airframes
        (``simulation.allow_any_airframe: true`` or ``--allow-any-airframe``).
    field
        Names the setting in problems.

    Returns
    -------
    str or Path
        The built-in name, or the resolved path (symbolic links followed) of the file.

    Raises
    ------
    InputError
        An unknown built-in name, or a file outside the allowed folders.
    """
    file = str(mission_path)
    if not _is_path(name):
        if name not in builtin_airframes():
            raise InputError(Problem(file, f"unknown airframe {name!r}; built-in: "
                                     + ", ".join(builtin_airframes())
                                     + " (or give the path of a .yaml airframe file)", field))
        return name
    folder = Path(mission_path).resolve().parent
    given = Path(name).expanduser()
    path = (given if given.is_absolute() else folder / given).resolve()
    if allow_any:
        return path
    roots = (folder, bundled_airframes_dir().resolve())
    if not any(path.is_relative_to(root) for root in roots):
        raise InputError(Problem(
            file, f"{name!r} lies outside the mission's folder and the bundled airframes; "
            "copy it next to the mission, or allow it with `simulation.allow_any_airframe: "
            "true` (command line: --allow-any-airframe)", field))
    return path


def _redact(message: str) -> str:
    """A YAML message without the quoted text it may carry from the file."""
    return re.sub(r"'[^']*'|\"[^\"]*\"", "…", message)


def _field_path(loc: tuple) -> tuple[str, str | None]:
    """(dotted path of the known fields in ``loc``, the first unknown key or None). Only
    model field names and list indices are ever printed, never a key from the file."""
    model: type[BaseModel] | None = Airframe
    parts: list[str] = []
    for part in loc:
        if isinstance(part, int):
            parts[-1:] = [f"{parts[-1]}[{part}]"] if parts else [f"[{part}]"]
            continue
        fields_ = model.model_fields if model is not None else {}
        if model is Airframe and part == "mass_parts":
            parts.append(part)
            model = None
            break
        if part not in fields_:
            return ".".join(parts), "unknown"
        parts.append(part)
        ann = fields_[part].annotation
        inner = [a for a in (ann, *typing.get_args(ann)) if isinstance(a, type)
                 and issubclass(a, BaseModel)]
        model = inner[0] if inner else None
    return ".".join(parts), None


def _expected_keys(path: str) -> str:
    model: type[BaseModel] = Airframe
    for part in [p.split("[")[0] for p in path.split(".") if p]:
        ann = model.model_fields[part].annotation
        inner = [a for a in (ann, *typing.get_args(ann)) if isinstance(a, type)
                 and issubclass(a, BaseModel)]
        if not inner:
            return ""
        model = inner[0]
    return ", ".join(model.model_fields)


def parse_airframe(text: str, file: str, overrides: dict | None = None) -> Airframe:
    """Validate airframe YAML ``text`` (named ``file`` in messages), then apply ``overrides``.

    Read with the mission loader's safe YAML layer (no aliases, no tags, ≤ 32 levels,
    duplicate keys refused). ``overrides`` is a partial mapping of the same shape (e.g.
    ``{"mass": 1.7}`` or ``{"motor": {"time_constant_up": 0.02}}``), merged key by key.
    Problems name the file, the line and the field, never the file's own text (it may
    not be an airframe at all).
    """
    from uavmission.config.limits import AIRFRAME_LIST_LIMITS
    from uavmission.config.loader import _line_for, parse_yaml

    try:
        tree = parse_yaml(text, file, kind="airframe", list_limits=AIRFRAME_LIST_LIMITS)
    except InputError as exc:
        raise InputError([Problem(p.file, _redact(p.message), _field_path(_split(p.path))[0],
                                  p.line) for p in exc.problems]) from None
    if tree.problems:
        raise InputError([Problem(p.file, _redact(p.message), _field_path(
            _split(p.path))[0], p.line) for p in tree.problems])
    data = tree.data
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
            path, unknown = _field_path(loc)
            line = _line_for(loc, tree.lines)
            if unknown or e["type"] == "extra_forbidden":
                keys = _expected_keys(path)
                message = "unknown key" + (f" (expected one of: {keys})" if keys else "")
            else:
                message = ("missing required field" if e["type"] == "missing"
                           else str(e["msg"]).removeprefix("Value error, "))
            problems.append(Problem(file, message, path, line))
        raise InputError(problems) from None


def _split(path: str) -> tuple:
    parts: list[str | int] = []
    for token in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        parts.append(int(token[1:-1]) if token.startswith("[") else token)
    return tuple(parts)


def read_airframe_file(path: str | Path) -> str:
    """The text of an airframe file, read like a mission file: a regular file, ≤ 1 MiB,
    UTF-8 without NUL bytes. Raises InputError naming the file (never its content)."""
    from uavmission.config.loader import read_yaml_file

    return read_yaml_file(path, "airframe")


def load_airframe(name_or_path: str | Path, overrides: dict | None = None) -> Airframe:
    """Load a built-in airframe by name (``"iris"``) or an airframe YAML file by path.

    No folder restriction here: a mission's airframe goes through
    :func:`load_mission_airframe`, which resolves and bounds the path first.
    """
    name = str(name_or_path)
    if isinstance(name_or_path, Path) or _is_path(name):
        return parse_airframe(read_airframe_file(name_or_path), name, overrides)
    if name not in builtin_airframes():
        raise InputError(Problem(name, "unknown airframe; built-in: "
                                 + ", ".join(builtin_airframes())
                                 + " (or give the path of a .yaml airframe file)"))
    res = resources.files("uavmission") / "data" / "airframes" / f"{name}.yaml"
    return parse_airframe(res.read_text(encoding="utf-8"), f"airframe:{name}", overrides)


def load_mission_airframe(simulation: Any, mission_path: str | Path, *,
                          allow_any: bool = False) -> Airframe:
    """The airframe a mission flies: ``simulation.airframe`` resolved against the mission
    file (:func:`resolve_airframe`), read safely, with ``simulation.airframe_overrides``.

    Parameters
    ----------
    simulation
        The mission's ``simulation`` section (``uavmission.config.simulation.Simulation``).
    mission_path
        The mission file.
    allow_any
        The command line's ``--allow-any-airframe``; ``simulation.allow_any_airframe``
        allows it as well.

    Returns
    -------
    Airframe

    Raises
    ------
    InputError
        Unknown name, a file outside the allowed folders, unreadable, or not an airframe.
    """
    allow = allow_any or bool(getattr(simulation, "allow_any_airframe", False))
    source = resolve_airframe(simulation.airframe, mission_path, allow_any=allow)
    if isinstance(source, Path):
        try:
            text = read_airframe_file(source)
        except InputError as exc:
            # Say which setting named the file that cannot be read.
            raise InputError([Problem(str(mission_path), f"airframe file {str(source)!r}: "
                                      f"{p.message}", "simulation.airframe")
                              for p in exc.problems]) from None
        return parse_airframe(text, str(source), simulation.airframe_overrides or None)
    return load_airframe(source, simulation.airframe_overrides or None)


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out
