"""The safe YAML loader: file checks, YAML hazards, line numbers, error messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmission.config.loader import MAX_BYTES, load_mission, load_mission_text
from uavmission.errors import InputError, Problem

from .texts import MINIMAL, line_of


def problems_of(text: str, file: str = "m.yaml") -> list[Problem]:
    with pytest.raises(InputError) as info:
        load_mission_text(text, file)
    return info.value.problems


def file_problems(path: Path) -> list[Problem]:
    with pytest.raises(InputError) as info:
        load_mission(path)
    return info.value.problems


# ----------------------------------------------------------------------------- valid input
def test_minimal_mission_loads_with_exact_text(tmp_path: Path) -> None:
    raw = MINIMAL.replace("\n", "\r\n").encode("utf-8")  # CRLF must survive untouched
    path = tmp_path / "m.yaml"
    path.write_bytes(raw)
    loaded = load_mission(path)
    assert loaded.text.encode("utf-8") == raw
    assert loaded.path == path
    assert loaded.mission.name == "test mission"
    assert loaded.mission.map.components[0].mean == (5.0, 5.0)
    assert loaded.notes == []


def test_yaml_12_exponent_floats_are_numbers() -> None:
    # YAML 1.1 (PyYAML) reads 1e-4 as a string; mission files mean a number.
    text = MINIMAL + "planner:\n  lambda: 1e-4\n  gamma: 2E+0\n"
    planner = load_mission_text(text).mission.planner
    assert planner.lambda_ == pytest.approx(1e-4)
    assert planner.gamma == pytest.approx(2.0)


def test_byte_order_mark_is_accepted_and_kept(tmp_path: Path) -> None:
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + MINIMAL.encode())
    loaded = load_mission(path)
    assert loaded.text.encode("utf-8") == path.read_bytes()


def test_weight_normalisation_is_noted() -> None:
    text = MINIMAL.replace("weight: 1.0", "weight: 1.5") + (
        "    - weight: 0.5\n      mean: [1.0, 2.0]\n      sigma: [1.0, 2.0]\n"
    )
    loaded = load_mission_text(text)
    assert any("normalised from sum 2 to 1" in n for n in loaded.notes)
    assert loaded.mission.map.weight_sum == pytest.approx(2.0)


def test_mean_outside_area_is_noted() -> None:
    text = MINIMAL + "area:\n  box: {min: [0, 0], max: [4, 4]}\n"
    loaded = load_mission_text(text)
    assert any("map.components[0].mean lies outside the area" in n for n in loaded.notes)


# ----------------------------------------------------------------------------- file checks
def test_missing_file(tmp_path: Path) -> None:
    [p] = file_problems(tmp_path / "nope.yaml")
    assert p.file.endswith("nope.yaml") and "no such file" in p.message


def test_directory(tmp_path: Path) -> None:
    [p] = file_problems(tmp_path)
    assert "directory" in p.message


def test_file_over_one_mib(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_bytes(b"# padding\n" * (MAX_BYTES // 10 + 1))
    assert path.stat().st_size > MAX_BYTES
    [p] = file_problems(path)
    assert "1 MiB" in p.message


def test_file_of_exactly_one_mib_is_read(tmp_path: Path) -> None:
    body = MINIMAL.encode()
    path = tmp_path / "padded.yaml"
    path.write_bytes(body + b"#" * (MAX_BYTES - len(body)))
    assert path.stat().st_size == MAX_BYTES
    assert load_mission(path).mission.name == "test mission"


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (b"name: x\x00\x01\x02", "binary"),
        (b"\x89PNG\r\n\x1a\n\xff\xfe", "not UTF-8"),
        (b"", "empty"),
        (b"  \n\n\t\n", "empty"),
        (b"# only a comment\n", "empty"),
        (b"- a\n- b\n", "is a list"),
        (b"just a sentence\n", "single value"),
        (b"name: [unclosed\n", "invalid YAML"),
    ],
)
def test_unusable_files(tmp_path: Path, data: bytes, needle: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_bytes(data)
    [p] = file_problems(path)
    assert needle in p.message
    assert p.file == str(path)


# ----------------------------------------------------------------------------- YAML hazards
def test_billion_laughs_is_refused() -> None:
    levels = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        prev, cur = chr(ord("a") + i - 1), chr(ord("a") + i)
        levels.append(f"{cur}: &{cur} [{', '.join(['*' + prev] * 9)}]")
    bomb = "\n".join(levels) + "\n"
    [p] = problems_of(bomb)
    assert "alias" in p.message
    assert p.line == 2  # the first *a


def test_single_alias_is_refused_too() -> None:
    text = MINIMAL + "origin: &o {lat: 1, lon: 2}\ntarget: *o\n"
    [p] = problems_of(text)
    assert "alias" in p.message and p.line == line_of(text, "*o")


def test_duplicate_key_names_both_lines() -> None:
    text = MINIMAL.replace("  max_accel: 4.0\n", "  max_accel: 4.0\n  max_speed: 5.0\n")
    [p] = problems_of(text)
    assert p.path == "vehicle.max_speed"
    assert p.line == line_of(text, "max_speed: 5.0")
    assert f"line {line_of(text, 'max_speed: 4.0')}" in p.message


def test_python_tags_are_refused() -> None:
    for value in ("!!python/object/apply:os.system ['true']", "!!python/name:os.system"):
        ps = problems_of(MINIMAL + f"target: {value}\n")
        assert any(p.path == "target" and "tag" in p.message for p in ps), ps


def test_deep_nesting_is_refused_without_recursion_error() -> None:
    [p] = problems_of("a: " + "[" * 100_000)
    assert "nested deeper" in p.message


def test_yaml11_boolean_key_stays_a_name() -> None:
    # `on:` is True in YAML 1.1; the user wrote a key called "on".
    [p] = problems_of(MINIMAL + "on: 1\n")
    assert p.path == "on" and "unknown key 'on'" in p.message


# ----------------------------------------------------------------------------- messages
def test_unknown_key_suggests_close_match() -> None:
    text = MINIMAL.replace("sensor:", "sensr:")
    ps = problems_of(text)
    unknown = [p for p in ps if p.path == "sensr"]
    assert len(unknown) == 1
    assert unknown[0].message == "unknown key 'sensr' (did you mean 'sensor'?)"
    assert unknown[0].line == line_of(text, "sensr:")
    assert any(p.path == "sensor" and p.message == "missing required field" for p in ps)


def test_unknown_nested_key_suggests_alias() -> None:
    [p] = problems_of(MINIMAL + "planner:\n  lamda: 0.1\n")
    assert p.path == "planner.lamda" and "did you mean 'lambda'" in p.message


def test_unknown_key_without_close_match_lists_the_choices() -> None:
    [p] = problems_of(MINIMAL.replace("  max_accel: 4.0\n", "  max_accel: 4.0\n  zzz: 1\n"))
    assert p.path == "vehicle.zzz"
    assert "max_speed" in p.message and "altitude" in p.message


def test_all_problems_of_a_file_at_once_with_lines() -> None:
    text = (
        MINIMAL.replace("max_speed: 4.0", "max_speed: -1")
        .replace("footprint_radius: 1.0", "footprint_radius: fast")
        .replace("[[2.0, 0.0], [0.0, 2.0]]", "[[1.0, 2.0], [2.0, 1.0]]")
    )
    ps = problems_of(text)
    got = {p.path: p for p in ps}
    assert set(got) == {
        "vehicle.max_speed",
        "sensor.footprint_radius",
        "map.components[0].covariance",
    }
    assert got["vehicle.max_speed"].message == "must be > 0, got -1"
    assert got["sensor.footprint_radius"].message.startswith("expected a number")
    assert got["map.components[0].covariance"].message.startswith("not positive definite")
    for path, marker in [
        ("vehicle.max_speed", "max_speed"),
        ("sensor.footprint_radius", "footprint_radius"),
        ("map.components[0].covariance", "covariance"),
    ]:
        assert got[path].line == line_of(text, marker)
    assert [p.line for p in ps] == sorted(p.line for p in ps)


def test_quoted_number_is_not_a_number() -> None:
    [p] = problems_of(MINIMAL.replace("max_speed: 4.0", "max_speed: '4'"))
    assert p.path == "vehicle.max_speed" and "expected a number" in p.message


def test_nan_and_inf_are_rejected() -> None:
    text = MINIMAL.replace("position: [1.0, 1.0]", "position: [.nan, 1.0]") + (
        "planner:\n  duration: .inf\n"
    )
    ps = problems_of(text)
    paths = [p.path for p in ps]
    assert "start.position[0]" in paths and set(paths) <= {"start.position[0]", "planner.duration"}
    assert all("finite" in p.message for p in ps)
    # The planner section is checked by its own fields or, at the latest, by the mission.
    [p] = problems_of(MINIMAL + "planner:\n  duration: .inf\n")
    assert p.path == "planner.duration" and "finite" in p.message


def test_missing_nested_field_points_at_parent_line() -> None:
    text = MINIMAL.replace("    - weight: 1.0\n", "    - \n")
    ps = problems_of(text)
    [p] = [p for p in ps if p.path == "map.components[0].weight"]
    assert p.message == "missing required field"
    assert p.line == line_of(text, "mean: [5.0, 5.0]")


def test_wrong_tuple_length_and_wrong_kind() -> None:
    text = MINIMAL.replace("position: [1.0, 1.0]", "position: [1.0, 1.0, 3.0]").replace(
        "footprint_radius: 1.0", "footprint_radius: [1.0]"
    )
    got = {p.path: p.message for p in problems_of(text)}
    assert got["start.position"] == "expected exactly 2 values, got 3"
    assert got["sensor.footprint_radius"].startswith("expected a number")


def test_literal_choices_are_listed() -> None:
    [p] = problems_of(MINIMAL + "planner:\n  kind: spiral\n")
    assert p.path == "planner.kind"
    assert "'mpc'" in p.message and "'spiral'" in p.message


def test_problem_prints_as_file_line_path_message() -> None:
    text = MINIMAL.replace("max_speed: 4.0", "max_speed: 0")
    [p] = problems_of(text, "dir/m.yaml")
    line = line_of(text, "max_speed")
    assert str(p) == f"dir/m.yaml:{line}: vehicle.max_speed: must be > 0, got 0"


@pytest.mark.parametrize(
    "value", ["!!int abc", "!!float abc", "!!bool maybe", "!!timestamp foo", "-e5", ".e5"]
)
def test_values_that_do_not_fit_their_tag(value: str) -> None:
    text = MINIMAL.replace("max_speed: 4.0", f"max_speed: {value}")
    [p] = problems_of(text)
    assert p.path == "vehicle.max_speed" and p.line == line_of(text, "max_speed")
    assert "not a valid" in p.message or "expected a number" in p.message
