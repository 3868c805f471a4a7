"""QGC WPL 110: pymavlink's independent loader reads every file we write, item by item."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavwp

from exporters.fixtures import ORIGIN, export_run


def load(path: Path) -> list:
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    assert n == loader.count()
    return [loader.wp(i) for i in range(loader.count())]


@pytest.mark.parametrize(("end", "last"), [("rtl", 20), ("land", 21), ("hold", 16)])
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_pymavlink_loads_every_item(tmp_path: Path, end: str, last: int, firmware: str) -> None:
    result = export_run(tmp_path, formats=["qgc-wpl"], end=end, firmware=firmware)
    (path,) = result.files
    assert path.suffix == ".waypoints"
    wps = load(path)
    assert len(wps) == result.items + 1  # row 0 is home
    home = wps[0]
    assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
    assert home.z == ORIGIN[2]
    commands = [w.command for w in wps[1:]]
    assert commands[:2] == [22, 178] and commands.count(178) == result.speed_items
    assert [c for c in commands if c != 178] == ([22] + [16] * (result.count - 1)
                                                 + ([last] if end != "hold" else []))
    for w in wps[1:]:
        if w.command == 178:
            assert (w.frame, w.param1, w.param3) == (2, 1, -1) and 0.1 <= w.param2 <= 5.0
        if w.command == 16:
            assert w.param2 == pytest.approx(result.acceptance_radius) == 1.0
    assert [w.seq for w in wps] == list(range(len(wps)))
    assert all(w.current == 0 and w.autocontinue == 1 for w in wps[1:])
    for w in wps[1:]:
        if w.command in (16, 22):
            assert w.frame == 3 and w.z == 15.0
            assert math.isnan(w.param4) == (firmware == "px4")
    assert (wps[1].x, wps[1].y) == (home.x, home.y)  # takeoff where home is


def test_every_line_has_exactly_12_tab_separated_fields(tmp_path: Path) -> None:
    (path,) = export_run(tmp_path, formats=["qgc-wpl"]).files
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    assert all(len(line.split("\t")) == 12 for line in lines[1:])
    assert all(" " not in line for line in lines[1:])  # QGC splits on tabs only
    assert lines[1].split("\t")[:8] == ["0", "1", "0", "16", "0.0", "0.0", "0.0", "0.0"]
