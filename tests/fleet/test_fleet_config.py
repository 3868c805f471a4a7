"""The mission's fleet section: its checks name the field, one line per problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmission.config import limits as lim
from uavmission.config.fleet import fleet_members
from uavmission.config.loader import load_mission_text
from uavmission.errors import InputError

BASE = (Path(__file__).parents[2] / "missions" / "coverage-example-4.yaml").read_text()
NOFLY = "no_fly:\n  - {name: pond, center: [10.0, 10.0], radius: 2.0}\n"


def _fleet(vehicles: str, extra: str = "", head: str = "") -> str:
    return BASE + head + "fleet:\n  separation: 2.0\n" + extra + "  vehicles:\n" + vehicles


def _problems(text: str) -> list[tuple[str, str]]:
    with pytest.raises(InputError) as err:
        load_mission_text(text, "m.yaml")
    return [(p.path, p.message) for p in err.value.problems]


def test_members_resolve_overrides_and_defaults() -> None:
    text = _fleet("    - {name: a, start: {position: [1, 1]}}\n"
                  "    - {name: b, start: {position: [19, 1], velocity: [1, 0]}, "
                  "footprint_radius: 1.5, max_speed: 3.0, altitude: 12.0}\n")
    members = fleet_members(load_mission_text(text).mission)
    assert [m.name for m in members] == ["a", "b"]
    assert members[0].kind == (4.0, 4.0, 1.0) and members[0].altitude == 10.0
    assert members[1].kind == (3.0, 4.0, 1.5) and members[1].altitude == 12.0
    assert list(members[1].start) == [19.0, 1.0, 1.0, 0.0]


def test_a_mission_without_fleet_is_a_fleet_of_one() -> None:
    mission = load_mission_text(BASE).mission
    assert mission.fleet is None
    (one,) = fleet_members(mission)
    assert one.name == "uav" and list(one.start) == [1.0, 1.0, 0.0, 0.0]


def test_duplicate_names_and_close_starts_one_line_each() -> None:
    found = _problems(_fleet("    - {name: a, start: {position: [1, 1]}}\n"
                             "    - {name: a, start: {position: [1.5, 1]}}\n"))
    assert found == [
        ("fleet.vehicles[1].name", "duplicate name 'a' (also vehicles[0])"),
        ("fleet.vehicles[1].start.position",
         "0.5 m from 'a''s start, closer than the separation 2 m"),
    ]


def test_start_outside_the_area_or_in_a_zone_or_too_fast() -> None:
    found = _problems(_fleet("    - {name: a, start: {position: [1, 1]}}\n"
                             "    - {name: b, start: {position: [25, 1]}}\n"
                             "    - {name: c, start: {position: [10, 10.5], velocity: [5, 0]}}\n",
                             head=NOFLY))
    assert found == [
        ("fleet.vehicles[1].start.position", "start [25, 1] of 'b' is outside the area"),
        ("fleet.vehicles[2].start.position",
         "start [10, 10.5] of 'c' is inside no-fly zone 'pond'"),
        ("fleet.vehicles[2].start.velocity",
         "initial speed 5 m/s exceeds the vehicle's max_speed 4 m/s"),
    ]


def test_too_many_vehicles_is_refused_at_the_limit() -> None:
    rows = "".join(f"    - {{name: v{i}, start: {{position: [{1 + 2.1 * i:.1f}, 1]}}}}\n"
                   for i in range(lim.MAX_FLEET_VEHICLES + 1))
    found = _problems(_fleet(rows))
    assert len(found) == 1 and found[0][0] == "fleet.vehicles"
    assert str(lim.MAX_FLEET_VEHICLES) in found[0][1]


@pytest.mark.parametrize("field, value", [("separation", "-1"), ("comms", "{loss: 1.0}"),
                                          ("coordination", "round-robin")])
def test_bad_values_name_their_field(field: str, value: str) -> None:
    found = _problems(_fleet("    - {name: a, start: {position: [1, 1]}}\n",
                             extra=f"  {field}: {value}\n"))
    assert len(found) == 1 and found[0][0].startswith(f"fleet.{field}")


def test_validate_prints_the_fleet_line() -> None:
    from typer.testing import CliRunner

    from uavmission.cli import app

    path = Path(__file__).parents[2] / "missions" / "fleet-example-4-3.yaml"
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 0
    assert ("  fleet     3 vehicle(s) (a, b, c), separation 2 m, gauss-seidel, plans every "
            "0.1 s, loss 0") in result.stdout.splitlines()
