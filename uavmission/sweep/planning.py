"""Before any cell runs: every cell's options checked, and how long the cells should take."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import yaml

from uavmission.config.loader import LoadedMission, load_mission_text
from uavmission.errors import InputError, Problem
from uavmission.sweep.config import CellSpec, SweepPlan
from uavmission.sweep.folder import CELL_RECORD, CELLS_DIR, SUMMARY, read_json
from uavmission.sweep.outcome import PlannedCell

# Rough cost per step and per cell for --dry-run before any cell has run (this machine,
# 2 cores; measured cells replace them): the MPC builds its NLP once (≈ 2 s) and solves in
# ≈ 30 ms; the baselines are cheap; a simulation adds the plant's inner loop.
_STEP_S = {"mpc": 0.03, "greedy": 0.003, "lawnmower": 0.001}
_SETUP_S = {"mpc": 2.0, "greedy": 0.2, "lawnmower": 0.2}
_SIMULATE_STEP_S = 0.02

CheckCell = Callable[[CellSpec, LoadedMission], None]
"""The use case's own option checks of a cell (raises InputError)."""


def check_cells(plan: SweepPlan, check: CheckCell) -> None:
    """Check every distinct cell with ``check``; InputError naming the sweep file's lines.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    check : callable
        ``check(spec, loaded_mission)``: raises InputError for options the command rejects.
    """
    problems: list[Problem] = []
    checked: set[tuple[str, str, str | None]] = set()
    for spec in plan.cells:
        key = (spec.mission_text, json.dumps(spec.options), spec.planner)
        if key in checked:
            continue
        checked.add(key)
        loaded = load_mission_text(spec.mission_text, file=spec.mission_file,
                                   path=Path(spec.mission_file))
        try:
            check(spec, loaded)
        except InputError as exc:
            for p in exc.problems:
                problem = _at_sweep_line(plan, spec, p)
                if problem not in problems:
                    problems.append(problem)
    if problems:
        raise InputError(problems)


def _at_sweep_line(plan: SweepPlan, spec: CellSpec, p: Problem) -> Problem:
    """A use case's problem restated at the sweep file's line of the option it is about."""
    name = p.path.removeprefix("--").split(".")[0]
    where = next(((line, place) for k, line, place in spec.lines
                  if k == name or k.endswith("." + name)), None)
    line, place = where if where else (None, p.path or "")
    return Problem(plan.file, f"{Path(spec.mission_file).name}: {p.message}", place, line)


def estimate_cell(spec: CellSpec, measured: dict[tuple[str, str], float]) -> float:
    """Seconds one cell should take: measured s/step of finished cells, else the table.

    Parameters
    ----------
    spec : CellSpec
        The cell.
    measured : dict
        Seconds per step by (command, planner) (:func:`measured_rates`).

    Returns
    -------
    float
        The estimate in seconds.
    """
    try:
        data = yaml.safe_load(spec.mission_text) or {}
    except yaml.YAMLError:
        data = {}
    planner = data.get("planner") or {}
    T = float(spec.option_dict.get("duration") or planner.get("duration", 30.0))
    Ts = float(planner.get("sample_time", 0.1))
    steps = max(1, round(T / Ts))
    kind = spec.planner or str(planner.get("kind", "mpc"))
    if (spec.command, kind) in measured:
        return measured[(spec.command, kind)] * steps
    step = _STEP_S.get(kind, 0.03) + (_SIMULATE_STEP_S if spec.command == "simulate" else 0)
    return _SETUP_S.get(kind, 1.0) + step * steps


def measured_rates(outdir: Path, plan: SweepPlan) -> dict[tuple[str, str], float]:
    """Seconds per step by (command, planner) of the complete cells in ``outdir``.

    Parameters
    ----------
    outdir : Path
        The sweep folder.
    plan : SweepPlan
        The sweep.

    Returns
    -------
    dict
        (command, planner) → mean wall seconds per step.
    """
    sums: dict[tuple[str, str], list[float]] = {}
    for spec in plan.cells:
        folder = outdir / CELLS_DIR / spec.name
        record, summary = read_json(folder / CELL_RECORD), read_json(folder / SUMMARY)
        if record and summary and record.get("status") == "completed":
            steps = summary.get("steps") or 0
            if steps:
                key = (spec.command, str(summary.get("planner", spec.planner)))
                sums.setdefault(key, []).append(float(record["wall_s"]) / steps)
    return {k: sum(v) / len(v) for k, v in sums.items()}


def planned_cells(plan: SweepPlan, outdir: Path, complete: set[str]) -> list[PlannedCell]:
    """Every cell of ``plan``, whether it is complete, and its estimated time.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    outdir : Path
        The sweep folder.
    complete : set of str
        Names of the cells already complete there.

    Returns
    -------
    list of PlannedCell
        In the sweep's order.
    """
    measured = measured_rates(outdir, plan) if complete else {}
    return [PlannedCell(c, c.name in complete, 0.0 if c.name in complete else
                        estimate_cell(c, measured)) for c in plan.cells]
