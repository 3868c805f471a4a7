"""Airframe files: the Iris numbers, user files, validation messages, (2.27)."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from uavmission.errors import InputError
from uavmission.plants.airframe import (
    GRAVITY,
    builtin_airframes,
    load_airframe,
    max_horizontal_accel,
)

IRIS_TEXT = (resources.files("uavmission") / "data" / "airframes" / "iris.yaml").read_text()


def test_iris_matches_px4_sitl_model():
    af = load_airframe("iris")
    assert "iris" in builtin_airframes()
    # base_link 1.5 + imu 0.015 + 4 rotors x 0.005 + gps 0.01
    assert af.mass == pytest.approx(1.5 + 0.015 + 4 * 0.005 + 0.01)
    assert af.inertia == (0.029125, 0.029125, 0.055225)
    assert af.motor.motor_constant == 5.84e-6
    assert af.motor.moment_constant == 0.06
    assert af.motor.max_speed == 1100.0
    assert (af.motor.time_constant_up, af.motor.time_constant_down) == (0.0125, 0.025)
    # "wide" quad: roll levers 0.20-0.22 m, pitch levers 0.13 m
    assert sorted(np.abs(af.positions[:, 1])) == [0.2, 0.2, 0.22, 0.22]
    assert np.allclose(np.abs(af.positions[:, 0]), 0.13)
    assert af.sources


def test_hover_speed_balances_weight():
    af = load_airframe("iris")
    thrust = np.sum(af.thrust_constants * af.hover_speed**2)
    assert thrust == pytest.approx(af.mass * GRAVITY)


def test_max_horizontal_accel_is_2_27():
    af = load_airframe("iris")
    f_max = 4 * 5.84e-6 * 1100.0**2
    for az in (0.0, 2.0, 4.0):
        expected = math.sqrt((f_max / af.mass) ** 2 - (GRAVITY + az) ** 2)
        assert max_horizontal_accel(af, az) == pytest.approx(expected)
    assert max_horizontal_accel(af, 100.0) == 0.0


def test_user_airframe_file_and_overrides(tmp_path):
    text = IRIS_TEXT
    path = tmp_path / "heavy.yaml"
    path.write_text(text.replace("name: iris", "name: heavy"))
    af = load_airframe(path, {"mass": 2.0})
    assert af.name == "heavy" and af.mass == 2.0
    af2 = load_airframe("iris", {"motor": {"time_constant_up": 0.02}})
    assert af2.motor.time_constant_up == 0.02 and af2.motor.motor_constant == 5.84e-6


def test_bad_airframe_reports_field_and_line(tmp_path):
    path = tmp_path / "bad.yaml"
    src = IRIS_TEXT
    path.write_text(src.replace("max_speed: 1100.0", "max_speed: -5"))
    with pytest.raises(InputError) as exc:
        load_airframe(path)
    (problem,) = exc.value.problems
    assert problem.path == "motor.max_speed" and problem.file == str(path)
    line = next(i for i, s in enumerate(src.splitlines(), 1) if "max_speed:" in s)
    assert problem.line == line


def test_airframe_that_cannot_lift_itself_is_refused():
    with pytest.raises(InputError, match="cannot lift"):
        load_airframe("iris", {"mass": 3.0})


def test_unknown_airframe_name():
    with pytest.raises(InputError, match="unknown airframe"):
        load_airframe("no-such-frame")
