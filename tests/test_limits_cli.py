"""Issue 13's hostile and extreme inputs through the CLI: each is refused with exit 2 within
a few seconds, the message names the field (or option), the value and the limit, and no
traceback or line of a foreign file is printed."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

ROOT = Path(__file__).resolve().parents[1]

BASE = """\
name: hostile
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area: {box: {min: [0.0, 0.0], max: [10.0, 10.0]}}
map:
  components:
    - {weight: 1.0, mean: [5.0, 5.0], covariance: [[2.0, 0.0], [0.0, 2.0]]}
    - {weight: 1.0, mean: [8.0, 8.0], covariance: [[1.0, 0.0], [0.0, 1.0]]}
planner: {duration: 3.0}
"""

TARGET = """\
target:
  prior: {components: [{mean: [5.0, 5.0, 0.0, 0.0], diag: [4.0, 4.0, 0.1, 0.1]}]}
  truth: {state: [5.0, 5.0, 0.0, 0.0]}
  reduction: {max_components: 100000, threshold: 0}
"""

# A file in /etc/shadow's format (invented entries): none of its text may be echoed.
SHADOW = (
    "root:$6$Qw3rTy$abcdefSECRETHASH0123456789:20263:0:99999:7:::\n"
    "daemon:*:20263:0:99999:7:::\n"
    "messagebus:!:20263::::::\n"
    "sshd: !:20263::::::\n"
)

# The figure is 5 s per case. The machines running the suite are shared, so the tests bound
# the CPU time spent (what the input costs) and allow the wall clock a generous margin.
SECONDS = 5.0
WALL_SECONDS = 30.0


def mutate(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new)


def components(n: int) -> str:
    rows = "".join(
        f"    - {{weight: 1.0, mean: [{1 + (i % 9)}.0, {1 + (i // 9) % 9}.0], "
        "covariance: [[1.0, 0.0], [0.0, 1.0]]}\n"
        for i in range(n)
    )
    head, _, _ = BASE.partition("  components:\n")
    return head + "  components:\n" + rows + "planner: {duration: 3.0}\n"


# (case id, mission text, the field path the message must name, a part of the message)
MISSION_CASES = [
    ("seed -1", BASE + "simulation: {seed: -1}\n", "simulation.seed", "≥ 0"),
    ("seed 2**64", BASE + f"simulation: {{seed: {2**64}}}\n", "simulation.seed", "≤"),
    ("weights 1e308", BASE.replace("weight: 1.0", "weight: 1e308"),
     "map.components[0].weight", "1e+12"),
    ("start 1e15", mutate("position: [1.0, 1.0]", "position: [1e15, 1.0]"),
     "start.position[0]", "±1e+06"),
    ("mean 1e15", mutate("mean: [5.0, 5.0]", "mean: [1e15, 5.0]"),
     "map.components[0].mean[0]", "±1e+06"),
    ("area ±1e15", mutate("min: [0.0, 0.0], max: [10.0, 10.0]", "min: [-1e15, -1e15], "
                          "max: [1e15, 1e15]"), "area.box.min[0]", "±1e+06"),
    ("area 1e6 wide", mutate("min: [0.0, 0.0], max: [10.0, 10.0]", "min: [0.0, 0.0], "
                             "max: [1e6, 1e6]"), "map.cell_size", "cells"),
    ("footprint 1e-6", mutate("footprint_radius: 1.0", "footprint_radius: 1e-6"),
     "sensor.footprint_radius", "0.001"),
    ("duration 1e300", mutate("duration: 3.0", "duration: 1e300"), "planner.duration",
     "86400"),
    ("steps 8.6e6", mutate("duration: 3.0", "duration: 86000, sample_time: 0.01"),
     "planner.duration", "1000000"),
    ("max_speed 1e300", mutate("max_speed: 4.0", "max_speed: 1e300"), "vehicle.max_speed",
     "100 m/s"),
    ("max_accel 1e300", mutate("max_accel: 4.0", "max_accel: 1e300"), "vehicle.max_accel",
     "100 m/s²"),
    ("wind 1e6", BASE + "simulation: {wind: {speed: 1e6}}\n", "simulation.wind.speed", "50"),
    ("gust 1e6", BASE + "simulation: {wind: {gusts: [{start: 1, duration: 1, "
     "amplitude: 1e6}]}}\n", "simulation.wind.gusts[0].amplitude", "50"),
    ("covariance 1e-300", mutate("[[2.0, 0.0], [0.0, 2.0]]", "[[1e-300, 0.0], [0.0, 1e-300]]"),
     "map.components[0].covariance", "0.001 × the footprint radius"),
    ("covariance needle", mutate("[[2.0, 0.0], [0.0, 2.0]]", "[[1e6, 0.0], [0.0, 1e-3]]"),
     "map.components[0].covariance", "condition number"),
    ("10,000 components", components(10_000), "map.components", "limit of 200"),
    ("horizon 1000", mutate("planner: {duration: 3.0}", "planner: {duration: 200.0, "
                            "horizon: 1000}"), "planner.horizon", "500"),
    ("horizon 120 NLP", mutate("planner: {duration: 3.0}", "planner: {duration: 20.0, "
                               "horizon: 120}"), "planner.horizon", "terms"),
    ("reference slots", mutate("planner: {duration: 3.0}", "planner: {duration: 300.0, "
                               "past: {mode: reference}}"), "planner.horizon", "terms"),
    ("target max_components 100000", BASE + TARGET, "target.reduction.max_components",
     "1000"),
]


def invoke(args: list[str]) -> tuple[int, str, float]:
    t0, w0 = time.process_time(), time.perf_counter()
    result = CliRunner().invoke(app, args)
    elapsed = time.process_time() - t0
    assert time.perf_counter() - w0 < WALL_SECONDS
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"uncaught {type(result.exception).__name__}: {result.exception}")
    return result.exit_code, result.output, elapsed  # output holds stderr too


def assert_refused(code: int, output: str, elapsed: float, field: str, part: str) -> None:
    assert code == 2, output
    assert elapsed < SECONDS, f"took {elapsed:.1f} s"
    assert "Traceback" not in output
    lines = [ln for ln in output.splitlines() if ln.startswith("error: ")]
    assert any(f": {field}: " in ln and part in ln for ln in lines), output


@pytest.mark.parametrize(("text", "field", "part"),
                         [c[1:] for c in MISSION_CASES], ids=[c[0] for c in MISSION_CASES])
def test_validate_refuses(tmp_path: Path, text: str, field: str, part: str) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text(text, "utf-8")
    assert_refused(*invoke(["validate", "-q", str(mission)]), field, part)


@pytest.mark.parametrize(("text", "field", "part"),
                         [c[1:] for c in MISSION_CASES if c[0] in
                          ("seed -1", "weights 1e308", "area ±1e15", "footprint 1e-6",
                           "duration 1e300", "max_speed 1e300", "covariance 1e-300",
                           "10,000 components", "horizon 1000",
                           "target max_components 100000")],
                         ids=["seed", "weights", "area", "footprint", "duration", "speed",
                              "covariance", "components", "horizon", "target"])
def test_plan_refuses_before_work(tmp_path: Path, text: str, field: str, part: str) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text(text, "utf-8")
    out = tmp_path / "run"
    assert_refused(*invoke(["plan", str(mission), "-o", str(out), "-q"]), field, part)
    assert not out.exists()  # nothing was started


# ----------------------------------------------------------------------------- airframes
def airframe_mission(tmp_path: Path, airframe: str, extra: str = "") -> Path:
    mission = tmp_path / "mission" / "m.yaml"
    mission.parent.mkdir(exist_ok=True)
    mission.write_text(BASE + f"simulation: {{airframe: {airframe!r}{extra}}}\n", "utf-8")
    return mission


def test_airframe_outside_the_mission_folder(tmp_path: Path) -> None:
    mission = airframe_mission(tmp_path, "../../../../etc/hostname")
    code, output, elapsed = invoke(["validate", "-q", str(mission)])
    assert_refused(code, output, elapsed, "simulation.airframe", "allow_any_airframe")
    hostname = Path("/etc/hostname")
    if hostname.is_file() and hostname.read_text().strip():
        assert hostname.read_text().strip() not in output


def test_airframe_symlink_out_of_the_folder_is_refused(tmp_path: Path) -> None:
    outside = tmp_path / "elsewhere.yaml"
    outside.write_text((ROOT / "uavmission/data/airframes/iris.yaml").read_text())
    mission = airframe_mission(tmp_path, "frame.yaml")
    (mission.parent / "frame.yaml").symlink_to(outside)
    assert_refused(*invoke(["validate", "-q", str(mission)]), "simulation.airframe",
                   "outside the mission's folder")


def test_airframe_next_to_the_mission_and_the_opt_in(tmp_path: Path) -> None:
    iris = (ROOT / "uavmission/data/airframes/iris.yaml").read_text()
    mission = airframe_mission(tmp_path, "frames/mine.yaml")
    (mission.parent / "frames").mkdir()
    (mission.parent / "frames" / "mine.yaml").write_text(iris)
    code, output, _ = invoke(["validate", "-q", str(mission)])
    assert code == 0, output
    # Outside the folder: refused, then accepted with the mission's explicit opt-in.
    (tmp_path / "shared.yaml").write_text(iris)
    refused = airframe_mission(tmp_path, "../shared.yaml")
    assert invoke(["validate", "-q", str(refused)])[0] == 2
    allowed = airframe_mission(tmp_path, "../shared.yaml", ", allow_any_airframe: true")
    code, output, _ = invoke(["validate", "-q", str(allowed)])
    assert code == 0, output


def test_missing_airframe_fails_validate(tmp_path: Path) -> None:
    mission = airframe_mission(tmp_path, "missing.yaml")
    assert_refused(*invoke(["validate", "-q", str(mission)]), "simulation.airframe",
                   "no such file")


def test_unknown_builtin_airframe_fails_validate(tmp_path: Path) -> None:
    mission = airframe_mission(tmp_path, "no-such-frame")
    assert_refused(*invoke(["validate", "-q", str(mission)]), "simulation.airframe",
                   "unknown airframe")


def test_gigabyte_airframe(tmp_path: Path) -> None:
    mission = airframe_mission(tmp_path, "big.yaml")
    with open(mission.parent / "big.yaml", "wb") as fh:  # sparse: no disk space used
        fh.truncate(2**30)
    assert_refused(*invoke(["validate", "-q", str(mission)]), "simulation.airframe",
                   "at most 1 MiB")


@pytest.mark.parametrize("content", ["[" * 200_000, "a: " + "{x: " * 100 + "1" + "}" * 100],
                         ids=["200KB-of-brackets", "nested-mappings"])
def test_deep_airframe(tmp_path: Path, content: str) -> None:
    mission = airframe_mission(tmp_path, "deep.yaml")
    (mission.parent / "deep.yaml").write_text(content)
    code, output, elapsed = invoke(["validate", "-q", str(mission)])
    assert code == 2 and elapsed < SECONDS and "Traceback" not in output
    assert "deep.yaml:1: YAML nested deeper than 32 levels" in output
    assert len(output.splitlines()) == 1


def test_alias_bomb_airframe(tmp_path: Path) -> None:
    mission = airframe_mission(tmp_path, "bomb.yaml")
    (mission.parent / "bomb.yaml").write_text(
        "a: &a [x, x]\nb: &b [*a, *a]\nc: &c [*b, *b]\nname: *c\n")
    code, output, elapsed = invoke(["validate", "-q", str(mission)])
    assert code == 2 and elapsed < SECONDS and "aliases" in output and "Traceback" not in output


@pytest.mark.parametrize("content", [SHADOW, SHADOW.replace(":", ": ", 1),
                                     "name: x\n" + "".join(f"k{i}secret: v{i}secret\n"
                                                           for i in range(30))],
                         ids=["shadow", "shadow-as-mapping", "mapping-of-secrets"])
def test_foreign_file_content_is_never_echoed(tmp_path: Path, content: str) -> None:
    mission = airframe_mission(tmp_path, "shadow", ", allow_any_airframe: true")
    foreign = tmp_path / "shadow"
    foreign.write_text(content)
    mission.write_text(mission.read_text().replace("'shadow'", repr(str(foreign))))
    code, output, elapsed = invoke(["validate", "-q", str(mission)])
    assert code == 2 and elapsed < SECONDS and "Traceback" not in output, output
    for token in ("SECRET", "secret", "messagebus", "daemon", "sshd", "$6$", "20263", "99999"):
        assert token not in output, (token, output)
    assert all(ln.startswith(f"error: {foreign}") for ln in output.splitlines()), output


def test_airframe_problems_name_field_and_line(tmp_path: Path) -> None:
    iris = (ROOT / "uavmission/data/airframes/iris.yaml").read_text()
    broken = iris.replace("mass: 1.545", "mass: -1.0").replace(
        "  max_speed: 1100.0", "  max_speed: 1100.0\n  bogus_key_xyz: 1")
    mission = airframe_mission(tmp_path, "frame.yaml")
    (mission.parent / "frame.yaml").write_text(broken)
    code, output, _ = invoke(["validate", "-q", str(mission)])
    assert code == 2
    lines = broken.splitlines()
    mass_line = next(i for i, ln in enumerate(lines, 1) if ln.startswith("mass:"))
    bogus_line = next(i for i, ln in enumerate(lines, 1) if "bogus_key_xyz" in ln)
    assert f"frame.yaml:{mass_line}: mass: " in output
    assert f"frame.yaml:{bogus_line}: motor: unknown key" in output
    assert "bogus_key_xyz" not in output


# ----------------------------------------------------------------------------- subprocess
def test_real_process_refuses_10000_components_quickly(tmp_path: Path) -> None:
    """A fresh interpreter (imports included) refuses the 10,000-component map in < 5 s of
    CPU time: the list is refused at its 201st item, the rest of the file is never parsed."""
    mission = tmp_path / "m.yaml"
    mission.write_text(components(10_000), "utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, "-m", "uavmission", "plan", str(mission), "-o",
                           str(tmp_path / "run"), "-q"], capture_output=True, text=True,
                          env=env, timeout=WALL_SECONDS)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    elapsed = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    assert done.returncode == 2, done.stderr
    assert elapsed < SECONDS, f"took {elapsed:.1f} s"
    assert "Traceback" not in done.stderr
    assert "map.components: more than the limit of 200 components" in done.stderr


def test_environment_override_raises_a_size_limit(tmp_path: Path) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text(components(250), "utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "uavmission", "validate", "-q", str(mission)]
    refused = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert refused.returncode == 2 and "limit of 200" in refused.stderr
    env["UAVMISSION_LIMIT_MAX_MAP_COMPONENTS"] = "300"
    accepted = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert accepted.returncode == 0, accepted.stderr
    env["UAVMISSION_LIMIT_MAX_MAP_COMPONENTS"] = "lots"
    bad = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "UAVMISSION_LIMIT_MAX_MAP_COMPONENTS: must be a positive whole number" in bad.stderr


def test_validate_notes_an_acceleration_the_airframe_cannot_give(tmp_path: Path) -> None:
    import yaml

    iris = yaml.safe_load((ROOT / "uavmission/data/airframes/iris.yaml").read_text())
    motor = iris["motor"]
    thrust = len(iris["rotors"]) * motor["motor_constant"] * motor["max_speed"] ** 2
    # (2.27) with PX4's default a_z^max = 4 m/s² and standard gravity.
    available = ((thrust / iris["mass"]) ** 2 - (9.80665 + 4.0) ** 2) ** 0.5
    for a_max, noted in ((0.9 * available, False), (1.1 * available, True)):
        mission = tmp_path / "m.yaml"
        mission.write_text(mutate("max_accel: 4.0", f"max_accel: {a_max}"), "utf-8")
        code, output, _ = invoke(["validate", str(mission)])
        assert code == 0, output
        assert ("the airframe 'iris' gives horizontally" in output) == noted, output
        if noted:
            assert f"{available:.3g} m/s²" in output
