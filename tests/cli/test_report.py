"""`uavmission report` through typer's CliRunner: output, one-line errors, exit codes."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from recording.synthetic import write_synthetic_run  # noqa: E402

LINE = re.compile(r"^error: (?P<file>[^:]+): (?P<rest>.+)$")


def invoke(*args: str):
    result = CliRunner().invoke(app, ["report", *args])
    assert "Traceback" not in result.output + result.stderr
    return result


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_run(tmp_path_factory.mktemp("run"), steps=25).path.parent


def test_report_writes_html_and_says_so(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    result = invoke(str(run_dir), "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert (out / "report.html").is_file() and (out / "coverage.png").is_file()
    assert f"wrote {out / 'report.html'}" in result.stdout
    assert "synthetic / mpc: completed, 25 steps" in result.stdout


@pytest.mark.parametrize("kind", ["truncated", "foreign", "missing"])
def test_bad_logs_exit_2_with_one_line(run_dir: Path, tmp_path: Path, kind: str) -> None:
    bad = tmp_path / "bad.mcap"
    if kind == "truncated":
        bad.write_bytes((run_dir / "run.mcap").read_bytes()[:-100])
    elif kind == "foreign":
        bad.write_bytes(b"PK\x03\x04 this is a zip, not a log")
    result = invoke(str(bad), "-o", str(tmp_path / "out"))
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    m = LINE.match(lines[0])
    assert m and m.group("file") == str(bad)
    assert not (tmp_path / "out" / "report.html").exists()


def test_bad_format_exit_2(run_dir: Path, tmp_path: Path) -> None:
    result = invoke(str(run_dir), "-o", str(tmp_path), "--format", "bmp")
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [
        "error: --format: must be one of png, svg, pdf, got 'bmp'"
    ]
