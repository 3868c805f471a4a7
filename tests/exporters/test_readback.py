"""A run folder's trajectory.csv is read back as strictly as a mission file: through the
command line, a run folder written by ``uavmission plan`` with one cell spoiled (NaN,
infinite, a word, times that stop increasing) is refused by ``export-waypoints`` with exit
2 and one line naming the file, the line and the column; nothing is written and nothing
of a traceback is printed."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "coverage-example-1.yaml"


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One run folder from ``uavmission plan`` (lawnmower, 3 s: 31 rows), never modified."""
    out = tmp_path_factory.mktemp("readback") / "run"
    result = CliRunner().invoke(app, ["plan", str(MISSION), "-o", str(out), "-q",
                                      "--planner", "lawnmower", "--duration", "3"])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture
def run(planned: Path, tmp_path: Path) -> Path:
    """A copy of the planned run folder for one test to spoil."""
    return Path(shutil.copytree(planned, tmp_path / "run"))


def rows(path: Path) -> list[list[str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.reader(fh))


def set_cell(path: Path, line: int, column: str, text: str) -> None:
    """Replace the cell of ``column`` on file line ``line`` (1 = the header) by ``text``."""
    table = rows(path)
    table[line - 1][table[0].index(column)] = text
    path.write_text("".join(",".join(r) + "\n" for r in table), encoding="utf-8")


def export(run: Path) -> tuple[int, list[str], str]:
    """Exit code, stderr lines and stdout of ``export-waypoints RUN -f csv``."""
    result = CliRunner().invoke(app, ["export-waypoints", str(run), "-f", "csv"])
    return result.exit_code, result.stderr.splitlines(), result.stdout


def assert_refused(run: Path, line: int, column: str, code: int, errors: list[str],
                   stdout: str) -> None:
    csv_path = run / "trajectory.csv"
    assert code == 2, errors
    assert len(errors) == 1, errors
    assert errors[0].startswith(f"error: {csv_path}:{line}: {column}: "), errors
    assert "Traceback" not in stdout + "".join(errors)
    assert not (run / "mission.csv").exists()


def test_the_planned_run_exports(run: Path) -> None:
    code, errors, stdout = export(run)
    assert code == 0, errors
    assert (run / "mission.csv").is_file()


# Every column the export reads, each with a spelling Python's float() turns into NaN or
# ±inf (what a NaN-producing solver, a hand edit or another tool would write).
@pytest.mark.parametrize(("column", "text"), [
    ("t", "nan"), ("x", "inf"), ("y", "-inf"), ("vx", "nan"), ("vy", "NaN"),
    ("ax", "Infinity"), ("ay", "1e999"), ("coverage", "inf"), ("coverage", "-inf"),
])
def test_a_non_finite_cell_is_refused_naming_file_line_and_column(
        run: Path, column: str, text: str) -> None:
    csv_path = run / "trajectory.csv"
    line = 12  # t = 1.0 s, a waypoint of the default selection (every 0.5 s)
    set_cell(csv_path, line, column, text)
    code, errors, stdout = export(run)
    assert_refused(run, line, column, code, errors, stdout)
    assert repr(text) in errors[0]


def test_nan_velocity_between_waypoints_is_refused_too(run: Path) -> None:
    # The case: a NaN in vx used to give waypoints a speed of nan, exit 0. A row the
    # selection skips (t = 0.4 s, line 6) must be refused as well: the file is bad.
    set_cell(run / "trajectory.csv", 6, "vx", "nan")
    assert_refused(run, 6, "vx", *export(run))


def test_a_word_in_a_cell_is_refused(run: Path) -> None:
    set_cell(run / "trajectory.csv", 20, "y", "oops")
    code, errors, stdout = export(run)
    assert_refused(run, 20, "y", code, errors, stdout)
    assert "'oops' is not a number" in errors[0]


@pytest.mark.parametrize("shift", [0.0, -0.05])
def test_times_that_do_not_increase_are_refused(run: Path, shift: float) -> None:
    csv_path = run / "trajectory.csv"
    table = rows(csv_path)
    previous = float(table[9][0])  # line 10
    set_cell(csv_path, 11, "t", repr(previous + shift))
    code, errors, stdout = export(run)
    assert_refused(run, 11, "t", code, errors, stdout)
    assert "must increase" in errors[0]


def test_a_short_row_is_refused(run: Path) -> None:
    csv_path = run / "trajectory.csv"
    table = rows(csv_path)
    table[7] = table[7][:3]  # line 8
    csv_path.write_text("".join(",".join(r) + "\n" for r in table), encoding="utf-8")
    code, errors, stdout = export(run)
    assert code == 2 and len(errors) == 1, errors
    assert errors[0].startswith(f"error: {csv_path}:8: not a row of numbers")
    assert not (run / "mission.csv").exists()


def test_nan_coverage_is_kept_and_does_not_change_the_export(planned: Path,
                                                              tmp_path: Path) -> None:
    # NaN coverage is what a run whose metric failed writes; the export does not use it,
    # so the waypoints are those of the untouched run, byte for byte.
    clean = Path(shutil.copytree(planned, tmp_path / "clean"))
    spoiled = Path(shutil.copytree(planned, tmp_path / "spoiled"))
    for line in range(2, len(rows(spoiled / "trajectory.csv")) + 1):
        set_cell(spoiled / "trajectory.csv", line, "coverage", "nan")
    assert export(clean)[0] == 0
    code, errors, _ = export(spoiled)
    assert code == 0, errors
    assert (spoiled / "mission.csv").read_bytes() == (clean / "mission.csv").read_bytes()
