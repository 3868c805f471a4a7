"""A real LocalCluster sweep (2 worker processes, 8 short cells): results.csv against the
cells' own summaries, a cell rerun in-process gives the same figures, resume, report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

pytest.importorskip("distributed")

from uavmission.api.plan import run_plan  # noqa: E402
from uavmission.api.sweep import run_sweep  # noqa: E402
from uavmission.cli import app  # noqa: E402
from uavmission.config.loader import load_mission, load_mission_text  # noqa: E402
from uavmission.sweep.results import read_csv  # noqa: E402
from uavmission.sweep.stats import mean_ci  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SWEEP = f"""\
name: local test
command: plan
missions: [{ROOT / "missions" / "coverage-example-1.yaml"}]
planners: [greedy, lawnmower]
grid:
  planner.lambda: [0.003, 0.012]
  start: [[1, 1], [9, 3]]
options: {{duration: 2}}
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, object]:
    base = tmp_path_factory.mktemp("sweep")
    sweep_file = base / "local.sweep.yaml"
    sweep_file.write_text(SWEEP, encoding="utf-8")
    events: list = []
    result = run_sweep(sweep_file, base / "out", workers=2, progress=events.append)
    return sweep_file, base / "out", (result, events)


def _cells(out: Path) -> dict[str, tuple[dict, dict]]:
    return {p.name: (json.loads((p / "cell.json").read_text()),
                     json.loads((p / "summary.json").read_text()))
            for p in sorted((out / "cells").iterdir())}


def test_results_csv_holds_every_cells_summary(swept) -> None:
    _, out, (result, events) = swept
    assert (result.total, result.completed, result.failed, result.pending) == (8, 8, 0, 0)
    assert [e.kind for e in events][0] == "started"
    assert sum(e.kind == "progress" for e in events) == 8
    rows = read_csv((out / "results.csv").read_text())
    cells = _cells(out)
    assert sorted(r["cell"] for r in rows) == sorted(cells)  # one row per cell, no more
    workers = set()
    for row in rows:
        record, summary = cells[row["cell"]]
        workers.add(record["worker"]["pid"])
        assert row["status"] == record["status"] == summary["status"] == "completed"
        assert row["planner"] == summary["planner"] == record["settings"]["planner"]
        assert row["coverage_final"] == summary["coverage_final"]
        assert row["coverage_at.T/2"] == summary["coverage_at"]["T/2"]
        assert row["solve_time_ms.p95"] == summary["solve_time_ms"]["p95"]
        assert row["settings.effective_lambda"] == row["planner.lambda"]
        assert json.loads(row["start"]) == summary["settings"]["start"][:2]
        # The run folder is an ordinary one: its mission.yaml is the overridden mission.
        folder = out / "cells" / row["cell"]
        mission = load_mission(folder / "mission.yaml").mission
        assert mission.planner.lambda_ == row["planner.lambda"]
        # The summary names the files in the cell folder (relative, or absolute there).
        assert folder / summary["files"]["summary"] == folder / "summary.json"
    assert len(workers) == 2  # both worker processes ran cells
    assert not list((out / "cells").glob(".tmp-*"))


def test_a_cell_equals_the_same_plan_run_directly(swept, tmp_path: Path) -> None:
    _, out, _ = swept
    folder = next(p for p in (out / "cells").iterdir() if "greedy" in p.name
                  and "start9-3" in p.name)
    record, summary = _cells(out)[folder.name]
    loaded = load_mission_text((folder / "mission.yaml").read_text(), file="m.yaml")
    direct = run_plan(loaded, tmp_path / "direct", planner_kind="greedy", duration=2,
                      start=(9.0, 3.0)).summary
    assert direct["coverage_final"] == summary["coverage_final"]
    assert direct["coverage_at"] == summary["coverage_at"]
    assert (tmp_path / "direct" / "trajectory.csv").read_text() == \
        (folder / "trajectory.csv").read_text()


def test_summary_md_means_over_starts(swept) -> None:
    _, out, _ = swept
    rows = read_csv((out / "results.csv").read_text())
    text = (out / "summary.md").read_text()
    group = [r["coverage_final"] for r in rows
             if r["planner"] == "lawnmower" and r["planner.lambda"] == 0.012]
    ci = mean_ci(group)
    assert len(group) == 2
    assert f"| coverage-example-1 | lawnmower | 0.012 | 2 | {ci.mean:.4g} [{ci.lo:.4g}, " \
           f"{ci.hi:.4g}] |" in text
    assert "### planner: lawnmower − greedy" in text


def test_same_sweep_again_runs_nothing(swept) -> None:
    sweep_file, out, _ = swept
    before = {name: rec for name, (rec, _) in _cells(out).items()}
    again = run_sweep(sweep_file, out, workers=2)
    assert (again.skipped, again.completed, again.resumed) == (8, 8, True)
    assert {name: rec for name, (rec, _) in _cells(out).items()} == before


def test_another_sweep_in_the_folder_needs_resume(swept, tmp_path: Path) -> None:
    sweep_file, out, _ = swept
    other = tmp_path / "other.sweep.yaml"
    other.write_text(SWEEP.replace("0.012", "0.024"), encoding="utf-8")
    result = CliRunner().invoke(app, ["sweep", str(other), "-o", str(out), "--dry-run"])
    assert result.exit_code == 2 and "holds another sweep" in result.stderr
    result = CliRunner().invoke(app, ["sweep", str(other), "-o", str(out), "--dry-run",
                                      "--resume"])
    assert result.exit_code == 0, result.stderr
    assert "8 cells, 4 complete, 4 to run" in result.output


def test_report_on_a_sweep_folder(swept, tmp_path: Path) -> None:
    _, out, _ = swept
    result = CliRunner().invoke(app, ["report", str(out), "-o", str(tmp_path / "r")])
    assert result.exit_code == 0, result.stderr
    names = sorted(p.name for p in (tmp_path / "r").iterdir())
    assert names == ["report.html", "sweep-coverage.png", "sweep-figures.png",
                     "sweep-solve-times.png"]
