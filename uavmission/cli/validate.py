"""`uavmission validate MISSION...`: check mission files, print a summary of each.

A folder stands for every ``*.yaml`` / ``*.yml`` file in it (not its sub-folders), in
sorted order.  Exit 0 when every file is valid, 2 otherwise; problems go to stderr, one
line each, as ``error: FILE:LINE: field.path: message``.  With ``--json`` the results are
one JSON document on stdout instead of the summaries (the problems still go to stderr).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import typer

from uavmission.cli._common import EXIT_BAD_INPUT, err, guarded, print_json
from uavmission.errors import Problem

MISSION_SUFFIXES = (".yaml", ".yml")


def _g(x: float) -> str:
    return f"{x:.4g}"


def _xy(v: tuple[float, ...]) -> str:
    return "[" + ", ".join(_g(a) for a in v) + "]"


def _table(rows: list[list[str]], right: set[int]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for r in rows:
        cells = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ]
        lines.append("    " + "  ".join(cells).rstrip())
    return lines


def format_summary(path: Path, summary: object, notes: list[str], geo: object = None) -> str:
    """The human-readable summary block of one valid mission."""
    from uavmission.config.summary import MissionSummary

    if not isinstance(summary, MissionSummary):
        raise TypeError(f"expected a MissionSummary, got {type(summary).__name__}")
    s = summary
    p = s.planner
    area = "none (unbounded)"
    if s.area is not None:
        b = s.area.bounds
        area = (
            f"{s.area.kind}, {s.area.vertices} vertices"
            + (f", {s.area.holes} hole(s)" if s.area.holes else "")
            + f", [{_g(b[0])}, {_g(b[1])}] to "
            f"[{_g(b[2])}, {_g(b[3])}] m, {_g(s.area.area_m2)} m² ({s.area.area_m2 / 1e4:.4g} ha)"
        )
    origin = "none (no waypoint export)"
    if s.origin is not None:
        origin = f"lat {s.origin[0]:.6f}°, lon {s.origin[1]:.6f}°, alt {_g(s.origin[2])} m AMSL"
    lines = [
        f"{path}: ok — {s.name}",
        f"  vehicle   max speed {_g(s.max_speed)} m/s, max accel {_g(s.max_accel)} m/s², "
        f"altitude {_g(s.altitude)} m",
        f"  sensor    footprint radius r = {_g(s.footprint_radius)} m",
        f"  start     position {_xy(s.start[:2])} m, velocity {_xy(s.start[2:])} m/s",
        f"  area      {area}",
        f"  no-fly    {'; '.join(s.no_fly) if s.no_fly else 'none'}",
        f"  planner   {p.kind}, Ts {_g(p.sample_time)} s, N {p.horizon} "
        f"({_g(p.horizon_time)} s ahead), T {_g(p.duration)} s ({p.steps} steps), "
        f"λ {_g(p.lambda_)}, γ {_g(p.gamma)}",
        f"  origin    {origin}",
        *([f"  target    {s.target}"] if s.target else []),
        *([f"  fleet     {s.fleet}"] if getattr(s, "fleet", None) else []),
        f"  map       {len(s.components)} component(s), weights sum to {_g(s.weight_sum)} "
        "as written, normalised to 1:",
    ]
    rows = [
        ["#", "weight", "normalised", "mean [x, y] (m)", "σ major (m)", "σ minor (m)", "angle (°)"]
    ]
    for i, c in enumerate(s.components):
        rows.append(
            [
                str(i),
                _g(c.weight),
                f"{c.weight_normalised:.4f}",
                _xy(c.mean),
                _g(c.sigma_major),
                _g(c.sigma_minor),
                _g(c.angle_deg),
            ]
        )
    lines += _table(rows, right={0, 1, 2, 4, 5, 6})
    lines += geo_lines(geo)
    lines += [f"  note: {n}" for n in notes]
    return "\n".join(lines)


def geo_lines(geo: object) -> list[str]:
    """Where the geographic sections came from: the area's file and size, the no-fly
    zones read, the map's fit and its quality."""
    if geo is None:
        return []
    from uavmission.geo.resolve import GeoResolution

    if not isinstance(geo, GeoResolution):
        raise TypeError(f"expected a GeoResolution, got {type(geo).__name__}")
    out = []
    if geo.area is not None:
        src = f"{geo.area.file} ({geo.area.feature})" if geo.area.file else "lon/lat ring"
        shape = "" if geo.area.convex else ", non-convex"
        if geo.area.holes:
            shape += f", {geo.area.holes} hole(s) removed"
        out.append(f"  geo area  from {src}: {geo.area.area_m2:,.0f} m² "
                   f"({geo.area.area_m2 / 1e4:.4g} ha{shape})")
    out += [f"  geo zone  {z}" for z in geo.no_fly]
    if geo.map_fit is not None:
        out.append(f"  map fit   {geo.map_fit.describe()}")
    return out


def geo_json(geo: object) -> dict[str, Any] | None:
    """The ``--json`` entry of :func:`geo_lines` (None without geographic sections)."""
    from uavmission.geo.resolve import GeoResolution

    if not isinstance(geo, GeoResolution):
        return None
    fit = geo.map_fit
    return {
        "origin": [geo.origin.lat, geo.origin.lon, geo.origin.alt],
        "origin_chosen": geo.origin_chosen,
        "area": None if geo.area is None else {
            "file": geo.area.file, "feature": geo.area.feature,
            "area_m2": geo.area.area_m2, "area_ha": geo.area.area_m2 / 1e4,
            "holes": geo.area.holes, "convex": geo.area.convex},
        "no_fly": list(geo.no_fly),
        "map_fit": None if fit is None else {
            "source": fit.source, "components": fit.n_components,
            "max_components": fit.max_components, "l1": fit.quality.l1,
            "mass_outside": fit.quality.mass_outside, "clipped": fit.quality.clipped,
            "bic": list(fit.bic)},
        "sources": [str(p) for p in geo.sources],
    }


def expand(paths: list[Path]) -> tuple[list[Path], list[Problem]]:
    """Each file as given; each folder as its ``*.yaml`` / ``*.yml`` files, sorted.

    Returns the files to validate and a problem for each folder that holds none.
    """
    files: list[Path] = []
    problems: list[Problem] = []
    for path in paths:
        if not path.is_dir():
            files.append(path)  # missing or odd paths: the loader says what is wrong
            continue
        found = sorted(p for p in path.iterdir()
                       if p.suffix.lower() in MISSION_SUFFIXES and p.is_file())
        if not found:
            problems.append(Problem(str(path), "folder holds no mission files "
                                               f"({', '.join('*' + s for s in MISSION_SUFFIXES)})"))
        files += found
    return files, problems


def _jsonable(value: Any) -> Any:
    """Plain JSON values: tuples as lists, non-finite floats as null."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _problem_json(problem: Problem) -> dict[str, Any]:
    return {"file": problem.file, "line": problem.line, "path": problem.path,
            "message": problem.message, "text": str(problem)}


def results_json(results: list[Any], folder_problems: list[Problem]) -> dict[str, Any]:
    """The ``--json`` document: one entry per file, with its summary or its problems."""
    entries = [
        {
            "path": str(r.path),
            "ok": r.ok,
            "problems": [_problem_json(p) for p in r.problems],
            "notes": list(r.notes),
            "summary": None if r.summary is None else _jsonable(dataclasses.asdict(r.summary)),
            "geo": _jsonable(geo_json(r.geo)),
        }
        for r in results
    ]
    return {
        "files": entries,
        "valid": sum(r.ok for r in results),
        "invalid": sum(not r.ok for r in results),
        "problems": [_problem_json(p) for p in folder_problems],  # folders without missions
    }


def run(missions: list[Path], quiet: bool, as_json: bool = False) -> int:
    from uavmission.api.validate import validate_missions

    files, folder_problems = expand(missions)
    results = validate_missions(files)
    if as_json:
        print_json(results_json(results, folder_problems))
    for r in results:
        if r.ok and not (quiet or as_json):
            typer.echo(format_summary(r.path, r.summary, r.notes, r.geo))
            typer.echo("")
    bad = [r for r in results if not r.ok]
    for r in bad:
        for problem in r.problems:
            err(f"error: {problem}")
    for problem in folder_problems:
        err(f"error: {problem}")
    if bad and len(results) > 1:
        err(f"{len(bad)} of {len(results)} mission files have problems")
    return EXIT_BAD_INPUT if bad or folder_problems else 0


def register(app: typer.Typer) -> None:
    @app.command()
    def validate(
        missions: list[Path] = typer.Argument(  # noqa: B008 (typer's declaration style)
            ..., metavar="MISSION",
            help="Mission YAML files, or folders (every *.yaml / *.yml in each).",
            show_default=False,
        ),
        as_json: bool = typer.Option(
            False, "--json",
            help="Print the results (each file's summary or problems) as JSON on stdout.",
        ),
        quiet: bool = typer.Option(
            False, "--quiet", "-q", help="Print only problems, no summaries."
        ),
    ) -> None:
        """Validate mission files and print a summary of each (exit 2 if any is invalid)."""
        code = guarded(lambda: run(missions, quiet, as_json))
        if code:
            raise typer.Exit(code)
