"""`uavmission mission new --area FIELD.geojson ... -o MISSION.yaml`: write a complete
mission file from geographic inputs (the logic is :mod:`uavmission.api.mission_new`)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from uavmission.cli._common import guarded, print_json
from uavmission.errors import InputError, Problem

CLI = "command line"


def _numbers(text: str | None, option: str, count: tuple[int, ...], what: str
             ) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        values = ()
    if len(values) not in count or not all(math.isfinite(v) for v in values):
        raise InputError(Problem(CLI, f"must be {what}, got {text!r}", option))
    return values


def _positive(value: float | None, option: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(Problem(CLI, f"must be a positive number, got {value:g}", option))


def run(area: Path, output: Path, no_fly: list[Path], map_source: Path | None,
        map_bounds: str | None, point_radius: float, lkp: str | None, elapsed: float | None,
        lkp_speed: str | None, max_components: int, radius: float, max_speed: float,
        max_accel: float, altitude: float, duration: float, name: str | None, force: bool,
        as_json: bool) -> int:
    from uavmission.api.mission_new import new_mission
    from uavmission.cli.validate import geo_json, geo_lines

    for value, option in ((point_radius, "--point-radius"), (elapsed, "--elapsed"),
                          (radius, "--radius"), (max_speed, "--max-speed"),
                          (max_accel, "--max-accel"), (altitude, "--altitude"),
                          (duration, "--duration")):
        _positive(value, option)
    bounds = _numbers(map_bounds, "--map-bounds", (4,), "WEST,SOUTH,EAST,NORTH in degrees")
    position = _numbers(lkp, "--lkp", (2,), "LAT,LON in degrees")
    speed = _numbers(lkp_speed, "--lkp-speed", (1, 2), "KMH or KMH,SD (km/h)")
    if speed is not None and len(speed) == 1:
        speed = (speed[0], max(0.5, 0.3 * speed[0]))  # sd: 30 % of the mean, ≥ 0.5 km/h
    result = new_mission(
        area, output, no_fly=no_fly, map_source=map_source,
        map_bounds=bounds,  # type: ignore[arg-type]
        point_radius=point_radius,
        lkp=position,  # type: ignore[arg-type]
        elapsed_min=elapsed,
        lkp_speed_kmh=speed,  # type: ignore[arg-type]
        max_components=max_components, radius=radius, max_speed=max_speed,
        max_accel=max_accel, altitude=altitude, duration=duration, name=name, force=force)
    if as_json:
        print_json({"mission": str(result.path), "figure": None if result.figure is None
                    else str(result.figure), "geo": geo_json(result.geo)})
        return 0
    typer.echo(f"wrote {result.path}")
    for line in geo_lines(result.geo):
        typer.echo(line)
    if result.figure is not None:
        typer.echo(f"  figure    {result.figure} (the map's input beside its fit)")
    typer.echo(f"next: uavmission validate {result.path}; uavmission plan {result.path} -o RUN")
    return 0


def register(app: typer.Typer) -> None:
    mission = typer.Typer(help="Write mission files.", no_args_is_help=True)
    app.add_typer(mission, name="mission")

    @mission.command("new")
    def new(
        area: Path = typer.Option(  # noqa: B008 (typer's declaration style)
            ..., "--area", help="The area: GeoJSON or KML with one polygon, or a QGC .plan "
            "(its inclusion fence); convex.", show_default=False),
        output: Path = typer.Option(  # noqa: B008
            ..., "-o", "--output", help="The mission file to write.", show_default=False),
        no_fly: list[Path] = typer.Option(  # noqa: B008
            [], "--no-fly", help="A file whose polygons are no-fly zones (a .plan: its "
            "exclusion fences); repeat for more."),
        map_source: Path | None = typer.Option(  # noqa: B008
            None, "--map", help="The map: a raster (.tif; .png/.npy with --map-bounds) or "
            "weighted points (.csv lon,lat[,weight][,radius_m]; GeoJSON points)."),
        map_bounds: str | None = typer.Option(
            None, "--map-bounds", help="WEST,SOUTH,EAST,NORTH (deg) of a .png/.npy raster."),
        point_radius: float = typer.Option(
            25.0, "--point-radius", help="1σ radius (m) of a point without radius_m."),
        lkp: str | None = typer.Option(
            None, "--lkp", help="Last known position LAT,LON (deg): a ring-shaped map."),
        elapsed: float | None = typer.Option(
            None, "--elapsed", help="Minutes since the last known position."),
        lkp_speed: str | None = typer.Option(
            None, "--lkp-speed", help="Speed KMH or KMH,SD (km/h; SD default 30 %)."),
        max_components: int = typer.Option(
            8, "--max-components", min=1, max=50, help="Cap on the fitted components."),
        radius: float = typer.Option(10.0, "--radius", help="Sensor footprint radius (m)."),
        max_speed: float = typer.Option(5.0, "--max-speed", help="Speed limit (m/s)."),
        max_accel: float = typer.Option(3.0, "--max-accel", help="Acceleration limit (m/s²)."),
        altitude: float = typer.Option(30.0, "--altitude", help="Flight altitude (m)."),
        duration: float = typer.Option(300.0, "--duration", help="Mission duration (s)."),
        name: str | None = typer.Option(None, "--name", help="The mission's name."),
        force: bool = typer.Option(False, "--force", help="Replace an existing file."),
        as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Write a complete, commented mission file from a field and a map."""
        code = guarded(lambda: run(area, output, no_fly, map_source, map_bounds,
                                   point_radius, lkp, elapsed, lkp_speed, max_components,
                                   radius, max_speed, max_accel, altitude, duration, name,
                                   force, as_json))
        if code:
            raise typer.Exit(code)
