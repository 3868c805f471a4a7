"""One cell in this process (what a worker runs): the folder appears whole or not at all,
a failure is recorded and replaced by a later success, a finished cell is not run twice."""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import pytest

from uavmission.api.sweep import (
    collect_rows,
    plan_sweep,
    run_cell,
    sweep_study,
    write_results,
)
from uavmission.sweep.results import parquet_bytes, read_csv

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def plan(tmp_path: Path):
    path = tmp_path / "one.sweep.yaml"
    path.write_text(f"""\
name: one
command: plan
missions: [{ROOT / "missions" / "coverage-example-1.yaml"}]
planners: [greedy]
options: {{duration: 0.5, horizon: 5}}
""", encoding="utf-8")
    return plan_sweep(path)


def test_failed_cell_is_recorded_then_replaced(plan, tmp_path: Path) -> None:
    cells = tmp_path / "out" / "cells"
    good = plan.cells[0]
    broken = dataclasses.replace(good, mission_text="name: [unclosed\n")
    record = run_cell(broken, str(cells))
    assert record["status"] == "failed" and "invalid YAML" in record["error"]
    folder = cells / good.name
    assert json.loads((folder / "cell.json").read_text())["status"] == "failed"
    rows = collect_rows(plan, tmp_path / "out")
    assert rows[0]["status"] == "failed" and "invalid YAML" in rows[0]["error"]
    _, _, md = write_results(tmp_path / "out", rows, sweep_study(plan))
    assert f"`{good.name}`: " in md.read_text()

    record = run_cell(good, str(cells))  # the rerun replaces the failed folder
    assert record["status"] == "completed"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 5
    # The summary names the files in the cell folder (relative, or absolute there).
    assert folder / summary["files"]["trajectory"] == folder / "trajectory.csv"
    assert sorted(p.name for p in cells.iterdir()) == [good.name]  # no temporary left

    again = run_cell(good, str(cells))  # complete: returned, not run again
    assert again == record
    assert json.loads((folder / "cell.json").read_text()) == record


def test_parquet_matches_csv(plan, tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    run_cell(plan.cells[0], str(tmp_path / "out" / "cells"))
    rows = collect_rows(plan, tmp_path / "out")
    data = parquet_bytes(rows)
    table = pq.read_table(io.BytesIO(data)).to_pylist()
    back = read_csv((write_results(tmp_path / "out", rows, sweep_study(plan))[0]).read_text())
    assert table[0]["coverage_final"] == back[0]["coverage_final"]


def test_without_dask_a_one_line_error_and_nothing_written(plan, tmp_path: Path,
                                                           monkeypatch) -> None:
    import sys

    from uavmission.api.sweep import DASK_MISSING, run_sweep
    from uavmission.errors import RunError

    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if absent
    with pytest.raises(RunError) as err:
        run_sweep(plan.file, tmp_path / "out")
    assert str(err.value) == DASK_MISSING
    assert not (tmp_path / "out").exists()
