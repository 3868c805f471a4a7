"""`uavmission validate` through typer's CliRunner: summaries, one-line errors, exit codes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

MISSION = """\
name: cli test
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area: {box: {min: [0, 0], max: [20, 20]}}
map:
  components:
    - {weight: 3.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
    - {weight: 1.0, mean: [15.0, 5.0], sigma: [2.0, 1.0], angle_deg: 30}
"""

LINE = re.compile(r"^error: (?P<file>[^:]+)(?::(?P<line>\d+))?: (?P<rest>.+)$")


def run(*args: str):
    result = CliRunner().invoke(app, ["validate", *args])
    assert "Traceback" not in result.output + result.stderr
    return result


def error_lines(result) -> list[re.Match[str]]:
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    matches = [LINE.match(ln) for ln in lines]
    assert all(matches), lines
    return matches


def write(tmp_path: Path, name: str, data: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data, encoding="utf-8")
    return path


def test_valid_file_prints_summary_and_exits_0(tmp_path: Path) -> None:
    path = write(tmp_path, "ok.yaml", MISSION)
    result = run(str(path))
    assert result.exit_code == 0, result.stderr
    out = result.stdout
    assert f"{path}: ok — cli test" in out
    assert "weights sum to 4 as written" in out
    # normalised weights 3/4 and 1/4 appear in the table
    assert re.search(r"^\s+0\s+3\s+0\.7500\s+\[5, 5\]", out, re.M)
    assert re.search(r"^\s+1\s+1\s+0\.2500\s+\[15, 5\]\s+2\s+1\s+30$", out, re.M)
    assert "box, 4 vertices, [0, 0] to [20, 20] m, 400 m²" in out
    assert "max speed 4 m/s" in out and "footprint radius r = 1 m" in out
    assert "Ts 0.1 s, N 15" in out
    assert "note: map weights normalised from sum 4 to 1" in out
    assert result.stderr == ""


def test_quiet_prints_nothing_for_valid_files(tmp_path: Path) -> None:
    result = run("--quiet", str(write(tmp_path, "ok.yaml", MISSION)))
    assert result.exit_code == 0 and result.stdout == ""


BAD_FILES: list[tuple[str, str | bytes | None, str]] = [
    ("missing.yaml", None, "no such file"),
    ("binary.yaml", b"\x7fELF\x02\x01\x01\x00\x00\x00", "binary file"),
    ("big.yaml", b"#" * (1024 * 1024 + 1), "at most 1 MiB"),
    ("empty.yaml", b"", "empty file"),
    ("list.yaml", "- name: a\n- name: b\n", "must be a mapping"),
    ("scalar.yaml", "42\n", "must be a mapping"),
    ("latin1.yaml", "name: café\n".encode("latin-1"), "not UTF-8"),
]


@pytest.mark.parametrize(("name", "data", "needle"), BAD_FILES)
def test_unusable_file_one_line_exit_2(
    tmp_path: Path, name: str, data: str | bytes | None, needle: str
) -> None:
    path = tmp_path / name if data is None else write(tmp_path, name, data)
    result = run(str(path))
    assert result.exit_code == 2
    [m] = error_lines(result)
    assert m["file"] == str(path) and needle in m["rest"]
    assert result.stdout == ""


def test_a_folder_without_mission_files_exits_2(tmp_path: Path) -> None:
    write(tmp_path, "notes.txt", MISSION)  # not a *.yaml / *.yml file
    result = run(str(tmp_path))
    assert result.exit_code == 2
    [m] = error_lines(result)
    assert m["file"] == str(tmp_path) and "no mission files (*.yaml, *.yml)" in m["rest"]


def test_a_folder_validates_each_yaml_and_yml_file_in_sorted_order(tmp_path: Path) -> None:
    folder = tmp_path / "missions"
    (folder / "sub").mkdir(parents=True)
    names = ["b.yml", "a.yaml", "C.YAML"]
    for i, name in enumerate(names):
        write(folder, name, MISSION.replace("name: cli test", f"name: mission {i}"))
    write(folder, "readme.txt", "not a mission")
    write(folder / "sub", "deeper.yaml", "not: [a, mission")  # sub-folders are not read
    result = run(str(folder))
    assert result.exit_code == 0, result.stderr
    heads = [ln for ln in result.stdout.splitlines() if ": ok — " in ln]
    expected = sorted(folder / n for n in names)
    assert heads == [f"{p}: ok — mission {names.index(p.name)}" for p in expected]


def test_a_folder_with_a_bad_file_reports_it_beside_a_given_file(tmp_path: Path) -> None:
    folder = tmp_path / "missions"
    folder.mkdir()
    write(folder, "good.yaml", MISSION)
    bad = write(folder, "bad.yaml", MISSION.replace("max_speed: 4.0", "max_speed: -4.0"))
    single = write(tmp_path, "single.yaml", MISSION)
    result = run(str(single), str(folder))
    assert result.exit_code == 2
    assert [m["file"] for m in error_lines(result)] == [str(bad)]
    assert "vehicle.max_speed" in error_lines(result)[0]["rest"]
    assert f"{single}: ok" in result.stdout and f"{folder / 'good.yaml'}: ok" in result.stdout
    assert "1 of 3 mission files have problems" in result.stderr


def test_json_prints_one_document_with_each_result(tmp_path: Path) -> None:
    import json

    from uavmission.config.loader import load_mission
    from uavmission.config.summary import summarise

    good = write(tmp_path, "good.yaml", MISSION)
    bad = write(tmp_path, "bad.yaml", MISSION.replace("footprint_radius: 1.0",
                                                      "footprint_radius: -1"))
    result = run("--json", str(good), str(bad))
    assert result.exit_code == 2
    doc = json.loads(result.stdout)  # the whole of stdout is one JSON document
    assert (doc["valid"], doc["invalid"]) == (1, 1)
    ok, broken = doc["files"]
    assert ok["path"] == str(good) and ok["ok"] is True and ok["problems"] == []
    expected = summarise(load_mission(good).mission)
    assert ok["summary"]["name"] == expected.name == "cli test"
    assert ok["summary"]["planner"]["steps"] == expected.planner.steps
    assert ok["summary"]["weight_sum"] == expected.weight_sum == 4.0
    assert [c["weight_normalised"] for c in ok["summary"]["components"]] == [0.75, 0.25]
    assert ok["notes"] == ["map weights normalised from sum 4 to 1"]
    assert broken["ok"] is False and broken["summary"] is None
    [problem] = broken["problems"]
    assert problem["file"] == str(bad) and problem["path"] == "sensor.footprint_radius"
    # the same problem, as text, is the stderr line
    assert f"error: {problem['text']}" in result.stderr.splitlines()


def test_duplicate_key(tmp_path: Path) -> None:
    path = write(tmp_path, "dup.yaml", MISSION + "sensor: {footprint_radius: 2.0}\n")
    result = run(str(path))
    assert result.exit_code == 2
    [m] = error_lines(result)
    assert m["file"] == str(path) and m["line"] == str(len(MISSION.splitlines()) + 1)
    assert m["rest"] == "sensor: duplicate key 'sensor' (first given on line 3)"


def test_alias_bomb_finishes_with_one_line(tmp_path: Path) -> None:
    rows = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 12):
        prev, cur = chr(ord("a") + i - 1), chr(ord("a") + i)
        rows.append(f"{cur}: &{cur} [{', '.join(['*' + prev] * 9)}]")
    path = write(tmp_path, "bomb.yaml", "\n".join(rows) + "\n")
    result = run(str(path))
    assert result.exit_code == 2
    [m] = error_lines(result)
    assert m["line"] == "2" and "aliases" in m["rest"]


def test_unknown_key_suggests(tmp_path: Path) -> None:
    path = write(tmp_path, "typo.yaml", MISSION.replace("sensor:", "sensr:"))
    result = run(str(path))
    assert result.exit_code == 2
    lines = {m["rest"] for m in error_lines(result)}
    assert lines == {
        "sensr: unknown key 'sensr' (did you mean 'sensor'?)",
        "sensor: missing required field",
    }


def test_every_problem_on_its_own_line_with_field(tmp_path: Path) -> None:
    text = (
        MISSION.replace("max_speed: 4.0", "max_speed: 0")
        .replace("[[2.0, 0.0], [0.0, 2.0]]", "[[1.0, 3.0], [3.0, 1.0]]")
        .replace("angle_deg: 30", "angle_deg: .nan")
    )
    path = write(tmp_path, "many.yaml", text)
    result = run(str(path))
    assert result.exit_code == 2
    ms = error_lines(result)
    got = {m["rest"].split(": ", 1)[0]: m for m in ms}
    assert set(got) == {
        "vehicle.max_speed",
        "map.components[0].covariance",
        "map.components[1].angle_deg",
    }
    assert got["vehicle.max_speed"]["line"] == "2"
    assert got["map.components[0].covariance"]["line"] == "8"
    assert "not positive definite" in got["map.components[0].covariance"]["rest"]
    assert got["map.components[1].angle_deg"]["line"] == "9"
    assert len(result.stderr.splitlines()) == 3


def test_mixed_files_report_all_and_exit_2(tmp_path: Path) -> None:
    good = write(tmp_path, "good.yaml", MISSION)
    broken = MISSION.replace("footprint_radius: 1.0", "footprint_radius: -1")
    bad = write(tmp_path, "bad.yaml", broken)
    result = run(str(good), str(bad), str(tmp_path / "nope.yaml"))
    assert result.exit_code == 2
    assert f"{good}: ok" in result.stdout and f"{bad}: ok" not in result.stdout
    files = [m["file"] for m in error_lines(result)]
    assert files == [str(bad), str(tmp_path / "nope.yaml")]
    assert "2 of 3 mission files have problems" in result.stderr


def test_no_arguments_is_a_usage_error() -> None:
    result = CliRunner().invoke(app, ["validate"])
    assert result.exit_code == 2


def test_guarded_turns_os_errors_into_exit_3() -> None:
    import typer

    from uavmission.cli._common import guarded

    def boom() -> None:
        raise PermissionError(13, "Permission denied", "/out/run.mcap")

    demo = typer.Typer()

    @demo.command()
    def go() -> None:
        guarded(boom)

    result = CliRunner().invoke(demo, [])
    assert result.exit_code == 3
    assert result.stderr == "error: cannot write /out/run.mcap: Permission denied\n"


def test_summary_describes_a_target_section() -> None:
    from pathlib import Path

    from uavmission.config.loader import load_mission

    path = Path(__file__).resolve().parents[2] / "missions" / "track-example-2.yaml"
    target = load_mission(path).mission.target
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 0, result.stderr
    [line] = [ln for ln in result.stdout.splitlines() if ln.strip().startswith("target")]
    assert f"{len(target.prior.components)} prior component(s)" in line
    assert f"at most {target.reduction.max_components} belief components" in line
