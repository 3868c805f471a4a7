"""The sweep file: strict checks with line numbers (exit 2), expansion, cell identity."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app
from uavmission.config.loader import load_mission_text
from uavmission.sweep.config import load_sweep

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "coverage-example-1.yaml"


def _write(tmp_path: Path, body: str, name: str = "s.sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body).format(mission=MISSION), encoding="utf-8")
    return path


def _sweep(*args: str):
    return CliRunner().invoke(app, ["sweep", *args])


GOOD = """\
name: t
command: plan
missions: [{mission}]
planners: [greedy, lawnmower]
grid:
  planner.lambda: [0.003, 0.006]
  start: [[1, 1], [10, 10]]
options: {{duration: 2}}
"""

# (sweep file, the line the error must name, a piece of its message)
BAD = {
    "unknown key": ("""\
        name: t
        command: plan
        grids: {{}}
        missions: [{mission}]
        """, 3, "unknown key 'grids'"),
    "grid path not a mission field": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          planner.horizon: [10, 15]
          planner.lambdaa: [0.003]
        """, 6, "not a mission field"),
    "grid section not a mission field": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          plannr.horizon: [10]
        """, 5, "not a mission field"),
    "empty grid": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid: {{}}
        """, 4, "empty grid"),
    "empty value list": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          planner.horizon: []
        """, 5, "non-empty list"),
    "a value the mission field refuses": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          planner.horizon:
            - 10
            - 0
        """, 7, "planner.horizon"),
    "a grid value that is not a list": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          duration: 5
        """, 5, "expected a list of values"),
    "bad option value": ("""\
        name: t
        command: plan
        missions: [{mission}]
        options: {{duration: -1}}
        """, 4, "positive number of seconds"),
    "seeds on plan": ("""\
        name: t
        command: plan
        missions: [{mission}]
        seeds: 1..3
        """, 4, "command: simulate"),
    "missing mission file": ("""\
        name: t
        command: simulate
        missions:
          - nowhere.yaml
        """, 4, "no such mission file"),
    "horizon longer than the duration": ("""\
        name: t
        command: plan
        missions: [{mission}]
        grid:
          planner.horizon: [15]
        options: {{duration: 1}}
        """, 5, "longer than the mission duration"),
    "bad planner": ("""\
        name: t
        command: plan
        missions: [{mission}]
        planners: [mpc, lawnmover]
        """, 4, "must be one of"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_sweep_file_exit_2_naming_the_line(tmp_path: Path, case: str) -> None:
    body, line, message = BAD[case]
    path = _write(tmp_path, body)
    result = _sweep(str(path), "-o", str(tmp_path / "out"))
    assert result.exit_code == 2, result.output + result.stderr
    assert "Traceback" not in result.stderr
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
    assert any(f"{path}:{line}:" in ln and message in ln for ln in errors), result.stderr
    assert not (tmp_path / "out").exists()  # nothing written for a bad sweep


def test_expansion_and_overrides(tmp_path: Path) -> None:
    plan = load_sweep(_write(tmp_path, GOOD), "0.1.0")
    assert len(plan.cells) == 1 * 2 * 2 * 2
    assert len({c.name for c in plan.cells}) == len(plan.cells)
    seen = set()
    for cell in plan.cells:
        grid = dict(cell.grid)
        # The cell's mission text is what the mission loader accepts, with the override.
        mission = load_mission_text(cell.mission_text, file="cell").mission
        assert mission.planner.lambda_ == grid["planner.lambda"]
        assert dict(cell.options) == {"duration": 2, "start": grid["start"]}
        seen.add((cell.planner, grid["planner.lambda"], tuple(grid["start"])))
    assert len(seen) == 8


def test_cell_hash_follows_its_inputs(tmp_path: Path) -> None:
    base = load_sweep(_write(tmp_path, GOOD), "0.1.0")
    again = load_sweep(_write(tmp_path, GOOD, "copy.sweep.yaml"), "0.1.0")
    assert [c.hash for c in base.cells] == [c.hash for c in again.cells]
    assert base.digest == again.digest
    other_version = load_sweep(_write(tmp_path, GOOD), "0.2.0")
    assert not {c.hash for c in base.cells} & {c.hash for c in other_version.cells}
    # One changed value changes exactly the cells that use it.
    changed = load_sweep(_write(tmp_path, GOOD.replace("0.006]", "0.007]")), "0.1.0")
    same = {c.hash for c in base.cells} & {c.hash for c in changed.cells}
    assert len(same) == 4
    # The mission's bytes count, even a comment.
    edited = tmp_path / "m.yaml"
    edited.write_text(MISSION.read_text() + "# edited\n")
    moved = load_sweep(_write(tmp_path, GOOD.replace("{mission}", str(edited))), "0.1.0")
    assert not {c.hash for c in base.cells} & {c.hash for c in moved.cells}


def test_seeds_and_simulate_start(tmp_path: Path) -> None:
    body = """\
        name: s
        command: simulate
        missions: [{mission}]
        seeds: 3..7
        grid:
          start: [[2, 3]]
        """
    plan = load_sweep(_write(tmp_path, body), "0.1.0")
    assert [c.seed for c in plan.cells] == [3, 4, 5, 6, 7]
    mission = load_mission_text(plan.cells[0].mission_text, file="cell").mission
    assert tuple(mission.start.position) == (2.0, 3.0)
    assert "start" not in dict(plan.cells[0].options)  # simulate has no --start


def test_dry_run_lists_cells_and_writes_nothing(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    result = _sweep(str(path), "-o", str(tmp_path / "out"), "--dry-run")
    assert result.exit_code == 0, result.stderr
    listed = [ln for ln in result.output.splitlines() if ln.startswith("to run")]
    assert len(listed) == 8
    assert "8 cells, 0 complete, 8 to run; estimated" in result.output
    assert not (tmp_path / "out").exists()
