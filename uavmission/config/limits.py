"""The limits every input is checked against before any work starts, and why.

Two kinds:

- *range limits* (coordinates, lengths, speeds, covariances, seeds, wind ...): fixed,
  chosen from what the planner's numerics and the vehicle models can represent. They are
  checked by the mission model (``uavmission.config.model``), so ``validate`` and every
  command refuse a value outside them, naming the field, the value and the limit.
- *size limits* (steps, horizon, components, grid cells, NLP size ...): what this machine
  can set up in reasonable time and memory. Each can be raised for a bigger machine by an
  environment variable ``UAVMISSION_LIMIT_<NAME>`` (e.g. ``UAVMISSION_LIMIT_MAX_STEPS=
  500000``) or by passing a :class:`Limits` to the loader. Not from the mission file: a
  mission handed over by someone else must not be able to lift the guards that protect
  the machine running it.

:data:`LIMITS` lists every limit with its reason; the mission reference shows it as a
table (``uavmission.config.reference``). :func:`check_cli_limits` checks command-line
options against the same limits; :func:`estimate_setup` / :func:`check_setup_cost`
estimate the NLP's and the grids' size before they are built.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from uavmission.errors import InputError, Problem

if TYPE_CHECKING:
    from uavmission.config.model import Mission

# ----------------------------------------------------------------------------- ranges
# Coordinates (m, local ENU): float64 keeps 1e-10 m resolution at 1e6 m, the NLP's squared
# distances (≤ 4e12 m²) keep 1e-3 m² against r², and the flat-earth waypoint export is
# already off by metres 1000 km from its origin.
MAX_COORDINATE = 1e6
# Footprint radius (m): a 1 mm disc is smaller than any sensor's ground footprint; the
# overlap exponent γ/r² d² (2.18) then stays ≤ 1e6 γ per m².
MIN_FOOTPRINT_RADIUS = 1e-3
# Speeds (m/s) and accelerations (m/s²) of the planning model (2.26)–(2.28) and of a target:
# the fastest racing multirotors reach about 50 m/s and 10 g; beyond that the double
# integrator describes nothing that flies and v², a² in the NLP lose nothing yet.
MAX_SPEED = 100.0
MAX_ACCEL = 100.0
# Flight altitude (m above home): above 10 km no multirotor flies (air density).
MAX_ALTITUDE = 10_000.0
# |altitude of home| (m AMSL): the deepest and highest ground on Earth lie within ±9 km.
MAX_HOME_ALTITUDE = 10_000.0
# Sample time Ts (s): ≥ 1 ms (no NLP solves faster; the step count bounds the rest),
# ≤ 10 s (a ZOH double integrator holding one acceleration for longer is no plan).
MIN_SAMPLE_TIME = 1e-3
MAX_SAMPLE_TIME = 10.0
# Mission duration (s): one day is beyond any battery; the step limits below bind first.
MAX_DURATION = 86_400.0
# Map covariances: every standard deviation ≥ this × the footprint radius (a narrower
# component is a point mass to the coverage metric, whose cell is r/10, while its peak
# h_max ∝ 1/σ² — the NLP's normaliser — and its curvature 1/σ² wreck the solver) ...
MIN_SIGMA_PER_RADIUS = 1e-3
# ... ≤ MAX_COORDINATE, and a condition number λ_max/λ_min ≤ this (σ ratio 10⁴; a
# thinner needle is integrated on the grid with ≤ 64 sub-intervals per cell and no more).
MAX_MAP_CONDITION = 1e8
# Target covariances (4×4 over [x, y, vx, vy], and R_v 2×2): eigenvalues in
# [1e-12, MAX_COORDINATE²] (σ 1 µm … 1000 km) and condition ≤ 1e14 (float64 keeps
# 2 digits of the smallest eigenvalue in Cholesky and Kalman updates).
MIN_TARGET_VARIANCE = 1e-12
MAX_TARGET_CONDITION = 1e14
# Weights: positive and finite; any scale (they are normalised by the largest first, so
# even 1e308 + 1e308 sums without overflow), but the smallest must be ≥ this × the
# largest: below float64's ε it vanishes when added to the largest.
MIN_WEIGHT_RATIO = 1e-15
# ... and ≤ this: the bundled maps use 0.1 … 1; 1e12 leaves room for counts or densities
# in any unit while every sum and product of weights stays finite.
MAX_WEIGHT = 1e12
# Seeds: numpy's SeedSequence takes unsigned 64-bit integers.
MAX_SEED = 2**64 - 1
# Wind, gusts (m/s): hurricane force starts at 33 m/s; no multirotor flies in 50 m/s, and
# above it the plant leaves any flight envelope within a sample.
MAX_WIND_SPEED = 50.0
# Plant and controller loop rates (Hz): 10 kHz is 40× the default 250 Hz body-rate loop.
MAX_RATE_HZ = 10_000.0
# PX4 gains and dimensionless planner weights: PX4's own parameter ranges stop below 1e3
# (MC_*RATE_MAX at 1800 deg/s); 1e4 leaves room and keeps every product finite.
MAX_GAIN = 1e4
MAX_PLANNER_WEIGHT = 1e6
# γ of (2.18): the overlap exponent peaks at 4γ; e^200 · λ · slots stays far from overflow.
MAX_GAMMA = 50.0
# IPOPT iteration caps (count): 10,000 iterations are minutes of one solve.
MAX_ITERATIONS = 10_000
# Slot counts of the NLP's past positions and field bumps (count); the NLP size budget
# below usually binds first.
MAX_SLOTS = 10_000
# Polygon vertices (area, no-fly zones) and no-fly zones: the simplicity check compares
# every pair of edges (V² / 2) and each zone is a constraint row in every NLP stage.
MAX_POLYGON_VERTICES = 1000
MAX_NO_FLY_ZONES = 100
# Holes of the area (a wood, a pond): each is an obstacle the planners decompose into
# convex pieces and check every sample against.
MAX_AREA_HOLES = 50
# Geographic inputs (uavmission.geo): a polygon read from GeoJSON / KML / .plan or given
# as lon/lat covers at most this (km²): 100 km² is a 10 km square, beyond any multirotor
# battery (30 min at 15 m/s ≈ 27 km of track); a bigger one is a wrong file or a unit slip.
MAX_GEO_AREA_KM2 = 100.0
# ... and lies within this of the mission's origin (m): the local flat frame and its
# waypoint export are metres off beyond (see MAX_COORDINATE); 100 km also catches most
# lat/lon swaps, which land thousands of km away.
MAX_GEO_DISTANCE = 100_000.0
# A vector file (GeoJSON, KML, .plan) or points file is at most this (bytes): a field
# boundary is a few kB; 16 MiB is a country's outline.
MAX_GEO_FILE_BYTES = 16 * 2**20
# A probability raster has at most this many cells (8000²; 2000² fits in seconds) and
# the fit works on at most FIT_MAX_CELLS cells after block aggregation (bench_map_fit.py).
MAX_RASTER_CELLS = 64_000_000
FIT_MAX_CELLS = 16_384
# Weighted points / sightings in one file: each is an EM sample at every iteration.
MAX_MAP_POINTS = 100_000
# Gaussian components a fitted map may have (map.max_components); default 8.
MAX_FIT_COMPONENTS = 50
DEFAULT_FIT_COMPONENTS = 8
# Last known position: at most a week elapsed, at most 100 km/h (a vehicle, not a walker).
MAX_LKP_ELAPSED_MIN = 7 * 24 * 60.0
MAX_LKP_SPEED_KMH = 100.0

# YAML nodes in one mission or airframe file: PyYAML composes ~20,000 nodes a second; a
# mission with 200 components needs ~3,000. Longer files are refused at the first node
# too many, before the rest is parsed.
MAX_YAML_NODES = 30_000
# Rotors of an airframe: 16 is a coaxial octocopter.
MAX_ROTORS = 16
# Vehicles of a fleet: each solves its own NLP every sample with every other vehicle's
# horizon as parameters (a row per pair and stage), so the cost grows with n².
MAX_FLEET_VEHICLES = 8
# Export: a waypoint at least every sample (Ts) of the trajectory (finer only repeats
# the plan's own points); `--tolerance` > 0 and ≤ MAX_COORDINATE.
MIN_TOLERANCE = 1e-6

# Grid cells per footprint radius when ``map.cell_size`` is not given: the same rule as
# uavmission.api.problem (CELLS_PER_RADIUS) and uavmission.core.coverage.
DEFAULT_CELLS_PER_RADIUS = 10
# Hard ceiling of uavmission.core.coverage (it raises beyond); an override cannot pass it.
CORE_MAX_CELLS = 25_000_000
# Bytes per coverage-grid cell at peak: mass (float64), covered (bool), the accumulator
# and one component's temporary while the cell masses are integrated (float64 each).
GRID_BYTES_PER_CELL = 33

ENV_PREFIX = "UAVMISSION_LIMIT_"


def scaled_sum(values: Any) -> float:
    """Σ values computed as max · Σ (values / max): no intermediate overflow (fsum of two
    1e308 raises OverflowError); inf only if the sum itself exceeds the float range."""
    v = np.asarray(values, dtype=float).reshape(-1)
    top = float(np.max(np.abs(v))) if v.size else 0.0
    if top == 0.0 or not math.isfinite(top):
        return math.fsum(v) if math.isfinite(top) else top
    with np.errstate(over="ignore"):
        return float(top * math.fsum(v / top))


def normalise_weights(values: Any) -> Any:
    """Weights divided by their sum, shape (M,): divided by the largest first, so any
    positive finite scale normalises without overflow."""
    w = np.asarray(values, dtype=float).reshape(-1)
    w = w / np.max(w)
    return w / w.sum()


# ----------------------------------------------------------------------------- sizes
@dataclass(frozen=True)
class Limits:
    """The size limits (overridable). Defaults fit a 2-core laptop with a few GB free."""

    max_steps: int = 1_000_000
    max_plant_steps: int = 2_000_000
    max_horizon: int = 500
    max_map_components: int = 200
    max_target_components: int = 1000
    max_noise_components: int = 20
    max_grid_cells: int = 4_000_000
    max_grid_evaluations: int = 2_000_000_000
    max_nlp_terms: int = 10_000
    max_not_seen_elements: int = 20_000_000
    max_route_evaluations: int = 2_000_000_000
    max_waypoints: int = 2000

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """Defaults overridden by ``UAVMISSION_LIMIT_<NAME>`` variables; raises InputError
        naming the variable for a value that is not a positive whole number."""
        env = os.environ if environ is None else environ
        values: dict[str, int] = {}
        problems: list[Problem] = []
        for f in fields(cls):
            var = ENV_PREFIX + f.name.upper()
            text = env.get(var)
            if text is None:
                continue
            try:
                value = int(text.strip().replace("_", ""))
                if value < 1:
                    raise ValueError
            except ValueError:
                problems.append(Problem("environment", f"must be a positive whole number, "
                                        f"got {text[:40]!r}", var))
                continue
            if f.name == "max_grid_cells" and value > CORE_MAX_CELLS:
                problems.append(Problem("environment", f"{value} exceeds the coverage grid's "
                                        f"hard ceiling of {CORE_MAX_CELLS} cells", var))
                continue
            values[f.name] = value
        if problems:
            raise InputError(problems)
        return replace(cls(), **values)


DEFAULT_LIMITS = Limits()


def current_limits() -> Limits:
    """The limits in force: defaults with this process's environment overrides."""
    return Limits.from_env()


@dataclass(frozen=True)
class LimitInfo:
    """One row of the limits table: name, value, unit, what it applies to, why."""

    name: str
    value: str
    unit: str
    applies_to: str
    reason: str
    override: str = ""  # environment variable, "" if fixed


def _env(name: str) -> str:
    return ENV_PREFIX + name.upper()


_D = DEFAULT_LIMITS
LIMITS: tuple[LimitInfo, ...] = (
    LimitInfo("coordinate", f"|x| ≤ {MAX_COORDINATE:g}", "m",
              "area, no-fly zones, start, map means, target means and states, cell sizes, "
              "radii, `--start`",
              "float64 keeps 1e-10 m at 1e6 m and the NLP's squared distances stay exact "
              "to 1e-3 m²; the flat-earth waypoint export is metres off 1000 km out"),
    LimitInfo("footprint radius", f"{MIN_FOOTPRINT_RADIUS:g} … {MAX_COORDINATE:g}", "m",
              "`sensor.footprint_radius`",
              "no sensor sees a smaller disc; the grid limit below bounds r against the area"),
    LimitInfo("speed", f"0 < v ≤ {MAX_SPEED:g}", "m/s",
              "`vehicle.max_speed`, start and target velocities",
              "racing multirotors reach ~50 m/s; beyond, the double integrator (2.26) "
              "describes nothing that flies"),
    LimitInfo("acceleration", f"0 < a ≤ {MAX_ACCEL:g}", "m/s²",
              "`vehicle.max_accel`, `simulation.max_vertical_accel`, target inputs",
              "about 10 g, the most any multirotor gives"),
    LimitInfo("altitude", f"0 < z ≤ {MAX_ALTITUDE:g}; home |alt| ≤ {MAX_HOME_ALTITUDE:g}",
              "m", "`vehicle.altitude`, `origin.alt`", "no multirotor flies above 10 km"),
    LimitInfo("sample time", f"{MIN_SAMPLE_TIME:g} … {MAX_SAMPLE_TIME:g}", "s",
              "`planner.sample_time`",
              "no NLP is solved in under 1 ms; a ZOH acceleration held > 10 s is no plan"),
    LimitInfo("duration", f"≤ {MAX_DURATION:g}", "s",
              "`planner.duration`, `--duration`, gust start and duration, GPS bias τ",
              "one day, beyond any battery (the step limits bind first)"),
    LimitInfo("planner steps", f"duration / Ts ≤ {_D.max_steps}", "count",
              "`planner.duration`, `planner.sample_time`, `--duration`",
              "the run's arrays and log keep every step (~200 B: 1e6 steps ≈ 200 MB); the "
              "MPC solves an NLP (10–100 ms) per step",
              _env("max_steps")),
    LimitInfo("plant steps", f"duration × rate_hz ≤ {_D.max_plant_steps}", "count",
              "`simulation.rates.rate_hz` with the duration, checked by `simulate` only "
              "(a plan-only mission may be longer)",
              "the wind and GPS error series are precomputed at the plant rate "
              "(~100 B per step)", _env("max_plant_steps")),
    LimitInfo("horizon", f"N ≤ {_D.max_horizon}", "steps", "`planner.horizon`, `--horizon`",
              "the NLP grows with N² (pair penalties P^H); see the NLP size below",
              _env("max_horizon")),
    LimitInfo("NLP size", f"≤ {_D.max_nlp_terms} terms", "count",
              "horizon × (2 × map components + past slots + bumps + zones) + N(N−1)/2; "
              "tracking: 2 × N × (2 K + guidance slots)",
              "CasADi builds the exact Hessian when the solver is set up: measured here "
              "≈ 5.7e-5 s × terms^1.5 and ≈ 120 MB + 33 kB per term (N = 15: 1,000 terms, "
              "2 s; N = 60: 7,600 terms, 38 s, 370 MB); 10,000 terms ≈ 1 min",
              _env("max_nlp_terms")),
    LimitInfo("map components", f"≤ {_D.max_map_components}", "count", "`map.components`",
              "each one is an exp() in every NLP stage and a pass over the grid "
              "(100 components: 13 s of setup at N = 15)", _env("max_map_components")),
    LimitInfo("coverage-grid cells", f"≤ {_D.max_grid_cells} (hard ceiling "
              f"{CORE_MAX_CELLS})", "count",
              "area (or the map's 3σ box) padded by r, divided by `map.cell_size` "
              "(default r/10)",
              f"{GRID_BYTES_PER_CELL} B per cell at peak: 4 M cells ≈ 130 MB",
              _env("max_grid_cells")),
    LimitInfo("coverage-grid work", f"cells × Σ quadrature nodes ≤ {_D.max_grid_evaluations}",
              "count", "map components (correlated ones need up to 256 nodes per cell)",
              "the cell masses are integrated once at set-up, ~1e8 evaluations per second",
              _env("max_grid_evaluations")),
    LimitInfo("map covariance", f"σ ≥ {MIN_SIGMA_PER_RADIUS:g} r, σ ≤ {MAX_COORDINATE:g} m, "
              f"λ_max/λ_min ≤ {MAX_MAP_CONDITION:g}", "m",
              "`map.components[i].covariance`, `sigma`",
              "a narrower component is a point to the grid (cell r/10) while h_max ∝ 1/σ² "
              "normalises the NLP: 1e-300 made every solve fail"),
    LimitInfo("target covariance", f"eigenvalues {MIN_TARGET_VARIANCE:g} … "
              f"{MAX_COORDINATE**2:g}, condition ≤ {MAX_TARGET_CONDITION:g}", "m², m²/s²",
              "`target.prior`, `target.motion.noise` (upper bound only), "
              "`target.measurement_noise`",
              "Cholesky and Kalman updates keep 2 digits of the smallest eigenvalue"),
    LimitInfo("weights", f"0 < w ≤ {MAX_WEIGHT:g}, smallest ≥ {MIN_WEIGHT_RATIO:g} × largest",
              "—",
              "map, prior and noise component weights",
              "normalised by the largest first, so any scale sums without overflow; a "
              "smaller ratio vanishes in float64"),
    LimitInfo("target components", f"≤ {_D.max_target_components}", "count",
              "`target.reduction.max_components`, prior components",
              "Runnalls' reduction keeps M² pair costs (100,000 reached 9.4 GB)",
              _env("max_target_components")),
    LimitInfo("noise components", f"≤ {_D.max_noise_components}", "count",
              "`target.motion.noise`", "each prediction multiplies the belief's components "
              "by this", _env("max_noise_components")),
    LimitInfo("not-seen grid", f"components × cells ≤ {_D.max_not_seen_elements}", "count",
              "`target.reduction.max_components`, `target.not_seen.cell_size`, the prior's "
              "spread (at the start)",
              "every not-seen update holds a weight per component and cell (~50 B)",
              _env("max_not_seen_elements")),
    LimitInfo("route search", f"candidates × particles × samples ≤ "
              f"{_D.max_route_evaluations}", "count",
              "`target.search` (`spacings`, `radii`, `angles`, `datums`, `particles`, "
              "`lookahead`) with `planner: route`",
              "one plan compares every candidate route with every particle at every sample "
              "(the default, 576 × 1000 × 300 = 1.7e8, takes ≈ 1.3 s)",
              _env("max_route_evaluations")),
    LimitInfo("seed", "0 ≤ seed ≤ 2⁶⁴ − 1", "—", "`simulation.seed`, `--seed`",
              "numpy's SeedSequence takes unsigned 64-bit integers"),
    LimitInfo("wind", f"≤ {MAX_WIND_SPEED:g}", "m/s",
              "`simulation.wind.speed`, `w20`, gust amplitude and vertical, `--wind`",
              "hurricane force is 33 m/s; above 50 m/s the plant leaves any envelope"),
    LimitInfo("loop rates", f"≤ {MAX_RATE_HZ:g}", "Hz", "`simulation.rates`",
              "40× PX4's 250 Hz rate loop"),
    LimitInfo("gains and weights", f"PX4 gains ≤ {MAX_GAIN:g}; planner weights ≤ "
              f"{MAX_PLANNER_WEIGHT:g}; γ ≤ {MAX_GAMMA:g}", "—",
              "`simulation.controller`, `planner.*` weights, `planner.gamma`",
              "PX4's parameter ranges stop below 1e3; e^(4γ) stays finite"),
    LimitInfo("iterations, slots", f"≤ {MAX_ITERATIONS}; ≤ {MAX_SLOTS}", "count",
              "`planner.solver.*max_iter`, `planner.offline.max_iter`; `planner.past.slots`, "
              "`planner.terminal.bumps`", "minutes per solve; the NLP size binds first"),
    LimitInfo("export sampling", f"`--every` ≥ Ts; `--tolerance` {MIN_TOLERANCE:g} … "
              f"{MAX_COORDINATE:g}; ≤ {_D.max_waypoints} waypoints", "s, m, count",
              "`export-waypoints --every`, `--tolerance`",
              "finer than Ts repeats the plan's own points; PX4 stores at most 2,000 "
              "mission items", _env("max_waypoints")),
    LimitInfo("polygons, no-fly zones, holes", f"≤ {MAX_POLYGON_VERTICES} vertices; ≤ "
              f"{MAX_NO_FLY_ZONES} zones; ≤ {MAX_AREA_HOLES} holes", "count",
              "`area.polygon`, `area.holes`, `no_fly`, `no_fly[i].polygon`",
              "the simplicity check compares every pair of edges; each zone is a "
              "constraint row in every NLP stage"),
    LimitInfo("YAML nodes", f"≤ {MAX_YAML_NODES} per file", "count", "mission and airframe "
              "files", "PyYAML composes ~20,000 nodes a second; a mission with 200 "
              "components has ~3,000; a longer list or file is refused at its first node "
              "too many, before the rest is read"),
    LimitInfo("geographic inputs", f"polygon ≤ {MAX_GEO_AREA_KM2:g} km², within "
              f"{MAX_GEO_DISTANCE / 1000:g} km of the origin; file ≤ "
              f"{MAX_GEO_FILE_BYTES // 2**20} MiB; raster ≤ {MAX_RASTER_CELLS:g} cells; ≤ "
              f"{MAX_MAP_POINTS} points; ≤ {MAX_FIT_COMPONENTS} fitted components; "
              f"elapsed ≤ {MAX_LKP_ELAPSED_MIN:g} min, speed ≤ {MAX_LKP_SPEED_KMH:g} km/h",
              "km², km, count", "`area.file`, `area.lonlat`, `no_fly[i].file`, "
              "`map.raster`, `map.points`, `map.lkp`, `map.max_components`",
              "100 km² is beyond any multirotor battery and the flat local frame is metres "
              "off 100 km out (a lat/lon swap lands farther); the fit aggregates a raster "
              f"to ≤ {FIT_MAX_CELLS} cells (2000² in seconds, bench/bench_map_fit.py)"),
    LimitInfo("fleet vehicles", f"≤ {MAX_FLEET_VEHICLES}", "count", "`fleet.vehicles`",
              "each vehicle solves its own NLP every sample with a separation row per "
              "other vehicle and stage: the cost grows with the square of the count"),
    LimitInfo("airframe file", f"≤ 1 MiB, ≤ 32 levels, no aliases or tags, regular file, "
              f"≤ {MAX_ROTORS} rotors",
              "—", "`simulation.airframe`",
              "read like a mission file; inside the mission's folder or the bundled "
              "airframes unless `simulation.allow_any_airframe: true` / "
              "`--allow-any-airframe`"),
)


def limits_markdown() -> str:
    """The limits table (markdown) for the mission reference."""
    lines = [
        "| limit | value | unit | applies to | why | override |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in LIMITS:
        cells = [row.name, row.value, row.unit, row.applies_to, row.reason,
                 f"`{row.override}`" if row.override else "fixed"]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def _g(x: float) -> str:
    return f"{x:.6g}"


def yaml_list_limits(limits: Limits) -> dict[tuple[str | int, ...], tuple[int, str]]:
    """The longest lists of a mission file by location, enforced while the YAML is read
    ("*" = any list index), each with the message naming the limit."""

    def rule(limit: int, what: str, env: str = "") -> tuple[int, str]:
        via = f" ({_env(env)})" if env else ""
        return limit, (f"more than the limit of {limit} {what}{via}; the rest of the file "
                       "was not read")

    return {
        ("map", "components"): rule(limits.max_map_components, "components",
                                    "max_map_components"),
        ("target", "prior", "components"): rule(limits.max_target_components, "components",
                                                "max_target_components"),
        ("target", "motion", "noise"): rule(limits.max_noise_components, "components",
                                            "max_noise_components"),
        ("area", "polygon"): rule(MAX_POLYGON_VERTICES, "vertices"),
        ("area", "holes"): rule(MAX_AREA_HOLES, "holes"),
        ("area", "holes", "*"): rule(MAX_POLYGON_VERTICES, "vertices"),
        ("no_fly",): rule(MAX_NO_FLY_ZONES, "zones"),
        ("no_fly", "*", "polygon"): rule(MAX_POLYGON_VERTICES, "vertices"),
        ("fleet", "vehicles"): rule(MAX_FLEET_VEHICLES, "vehicles"),
    }


AIRFRAME_LIST_LIMITS: dict[tuple[str | int, ...], tuple[int, str]] = {
    ("rotors",): (MAX_ROTORS, f"more than the limit of {MAX_ROTORS} rotors"),
}


# ----------------------------------------------------------------------------- CLI options
CLI_FILE = "command line"


def check_cli_limits(
    *,
    seed: int | None = None,
    duration: float | None = None,
    horizon: int | None = None,
    wind: float | None = None,
    sample_time: float | None = None,
    rate_hz: float | None = None,
    every: float | None = None,
    tolerance: float | None = None,
    start: tuple[float, float] | None = None,
    limits: Limits | None = None,
) -> None:
    """Check command-line option values against the same limits as the mission file.

    Parameters
    ----------
    seed, duration, horizon, wind, every, tolerance
        ``--seed``, ``--duration`` (s), ``--horizon`` (steps), ``--wind`` speed (m/s),
        ``export-waypoints --every`` (s) and ``--tolerance`` (m); None = not given.
    sample_time
        The mission's (or run's) Ts (s): with it ``--duration`` is checked as a step count
        and ``--every`` against Ts.
    rate_hz
        The plant rate of ``simulate`` (Hz): with it ``--duration`` is checked as plant steps.
    start
        ``--start X,Y`` (m): each coordinate within ±MAX_COORDINATE.
    limits
        The size limits (default: :func:`current_limits`).

    Raises
    ------
    InputError
        One problem per bad option, each naming the option, the value and the limit.
    """
    lim = limits or current_limits()
    problems: list[Problem] = []

    def bad(option: str, message: str) -> None:
        problems.append(Problem(CLI_FILE, message, option))

    if seed is not None and not (isinstance(seed, int) and 0 <= seed <= MAX_SEED):
        bad("--seed", f"must be a whole number from 0 to 2⁶⁴ − 1, got {seed}")
    if duration is not None:
        if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
            bad("--duration", f"must be a positive number of seconds, got {_g(duration)}")
        elif duration > MAX_DURATION:
            bad("--duration", f"{_g(duration)} s exceeds the limit of {_g(MAX_DURATION)} s")
        else:
            if sample_time:
                steps = round(duration / sample_time)
                if steps > lim.max_steps:
                    bad("--duration", f"{_g(duration)} s is {steps} steps of {_g(sample_time)} s"
                        f", more than the limit of {lim.max_steps} ({_env('max_steps')})")
            if rate_hz:
                plant = duration * rate_hz
                if plant > lim.max_plant_steps:
                    bad("--duration", f"{_g(duration)} s at the plant rate {_g(rate_hz)} Hz is "
                        f"{plant:.0f} plant steps, more than the limit of {lim.max_plant_steps}"
                        f" ({_env('max_plant_steps')})")
    if horizon is not None:
        if not isinstance(horizon, int) or horizon < 1:
            bad("--horizon", f"must be a positive number of steps, got {horizon}")
        elif horizon > lim.max_horizon:
            bad("--horizon", f"{horizon} steps exceeds the limit of {lim.max_horizon} "
                f"({_env('max_horizon')})")
    if wind is not None:
        if not (math.isfinite(wind) and wind >= 0):
            bad("--wind", f"the speed must be a finite number ≥ 0 m/s, got {_g(wind)}")
        elif wind > MAX_WIND_SPEED:
            bad("--wind", f"{_g(wind)} m/s exceeds the limit of {_g(MAX_WIND_SPEED)} m/s")
    if every is not None:
        if not (math.isfinite(every) and every > 0):
            bad("--every", f"must be a positive number of seconds, got {_g(every)}")
        elif sample_time and every < sample_time * (1 - 1e-9):
            bad("--every", f"{_g(every)} s is shorter than the trajectory's sample time "
                f"{_g(sample_time)} s")
        elif every > MAX_DURATION:
            bad("--every", f"{_g(every)} s exceeds the limit of {_g(MAX_DURATION)} s")
    if tolerance is not None and not (
        math.isfinite(tolerance) and MIN_TOLERANCE <= tolerance <= MAX_COORDINATE
    ):
        bad("--tolerance", f"must be {_g(MIN_TOLERANCE)} … {_g(MAX_COORDINATE)} m, "
            f"got {_g(tolerance)}")
    if start is not None and not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE
                                     for v in start):
        bad("--start", f"each coordinate must be finite and within ±{_g(MAX_COORDINATE)} m, "
            f"got {', '.join(_g(v) for v in start)}")
    if problems:
        raise InputError(problems)


def check_waypoint_count(count: int, option: str = "--every", limits: Limits | None = None
                         ) -> None:
    """Refuse an export of more than ``max_waypoints`` waypoints, naming ``option``.

    Parameters
    ----------
    count
        Waypoints the selection produced.
    option
        The option that sets their number (``--every`` or ``--tolerance``).
    limits
        The size limits (default: :func:`current_limits`).

    Raises
    ------
    InputError
        When ``count`` exceeds the limit: says to raise ``--every`` / ``--tolerance``.
    """
    lim = limits or current_limits()
    if count > lim.max_waypoints:
        raise InputError(Problem(CLI_FILE, f"gives {count} waypoints, more than the limit of "
                                 f"{lim.max_waypoints} ({_env('max_waypoints')}); raise "
                                 f"{option}", option))


# ----------------------------------------------------------------------------- set-up cost
@dataclass(frozen=True)
class SetupEstimate:
    """What setting a mission up will cost, computed before any of it is built."""

    steps: int  # planner steps, round(T / Ts)
    grid_shape: tuple[int, int]  # (ny, nx) of the coverage grid (2.20)
    grid_cells: int
    grid_bytes: int
    grid_evaluations: int  # cells × quadrature nodes of the cell-mass integration
    nlp_terms: int  # exp()-terms of the NLP's objective (0: no NLP)
    nlp_bytes: int  # estimated peak memory of building its solver
    nlp_seconds: float  # estimated set-up time on the reference machine
    not_seen_elements: int = 0  # components × not-seen grid cells (search and track)
    route_evaluations: int = 0  # candidates × particles × samples of one route plan

    def problems(self, limits: Limits, file: str, *, horizon_field: str = "planner.horizon",
                 duration_field: str = "planner.duration") -> list[Problem]:
        """One problem per exceeded budget, each naming the estimate and what lowers it."""
        out: list[Problem] = []
        if self.grid_cells > limits.max_grid_cells:
            ny, nx = self.grid_shape
            out.append(Problem(file, f"the coverage grid would have {nx} × {ny} = "
                               f"{self.grid_cells:.4g} cells (≈ {self.grid_bytes / 2**20:.0f} MB),"
                               f" more than the limit of {limits.max_grid_cells} "
                               f"({_env('max_grid_cells')}); raise map.cell_size or "
                               "sensor.footprint_radius, or shrink the area", "map.cell_size"))
        elif self.grid_evaluations > limits.max_grid_evaluations:
            out.append(Problem(file, f"integrating the map over the coverage grid takes "
                               f"{self.grid_evaluations:.3g} evaluations, more than the limit "
                               f"of {limits.max_grid_evaluations:.3g} "
                               f"({_env('max_grid_evaluations')}); use fewer or less "
                               "elongated map components or a larger map.cell_size",
                               "map.components"))
        if self.nlp_terms > limits.max_nlp_terms:
            out.append(Problem(file, f"the MPC's NLP would have {self.nlp_terms} terms "
                               f"(≈ {self.nlp_bytes / 2**20:.0f} MB and "
                               f"{self.nlp_seconds:.0f} s to set up), more than the limit of "
                               f"{limits.max_nlp_terms} ({_env('max_nlp_terms')}); lower "
                               f"{horizon_field}, planner.past.slots (or use past.mode: "
                               "bounded), the number of map components or target.mpc."
                               "components", horizon_field))
        if self.not_seen_elements > limits.max_not_seen_elements:
            out.append(Problem(file, f"a not-seen update would hold {self.not_seen_elements:.3g}"
                               f" component-cell weights, more than the limit of "
                               f"{limits.max_not_seen_elements:.3g} "
                               f"({_env('max_not_seen_elements')}); lower "
                               "target.reduction.max_components or raise "
                               "target.not_seen.cell_size", "target.reduction.max_components"))
        if self.route_evaluations > limits.max_route_evaluations:
            out.append(Problem(file, f"one route-search plan would make "
                               f"{self.route_evaluations:.3g} candidate-particle-sample "
                               f"comparisons, more than the limit of "
                               f"{limits.max_route_evaluations:.3g} "
                               f"({_env('max_route_evaluations')}); lower target.search."
                               "particles, lookahead or the candidate counts",
                               "target.search.particles"))
        return out


# Measured on the reference machine (2 shared cores): build_nlp + nlpsol of the coverage MPC
# at N = 15, 30, 60 and M = 4, 100 fit t ≈ 5.7e-5 s · terms^1.5 and RSS ≈ 120 MB + 33 kB/term.
_NLP_SECONDS_PER_TERM15 = 5.7e-5
_NLP_BASE_BYTES = 120 * 2**20
_NLP_BYTES_PER_TERM = 33 * 2**10
# A map component costs about two slot terms (a quadratic form and an exp against one).
_TERMS_PER_COMPONENT = 2


def grid_shape(bounds: tuple[float, float, float, float], cell_size: float) -> tuple[int, int]:
    """(ny, nx) of the coverage grid over ``bounds`` as uavmission.core.coverage tiles it
    (may be astronomically large: nothing is allocated)."""
    xmin, ymin, xmax, ymax = bounds
    nx = max(1, math.ceil((xmax - xmin) / cell_size - 1e-9))
    ny = max(1, math.ceil((ymax - ymin) / cell_size - 1e-9))
    return ny, nx


def coverage_bounds(mission: Mission, start: tuple[float, float] | None = None
                    ) -> tuple[float, float, float, float]:
    """The coverage grid's bounds as uavmission.api.problem sets them: the area's box padded
    by r, or every component's 3σ box and the start padded by r."""
    r = float(mission.sensor.footprint_radius)
    if mission.area is not None:
        xmin, ymin, xmax, ymax = mission.area.bounds()
        return xmin - r, ymin - r, xmax + r, ymax + r
    means = [c.mean for c in mission.map.components]
    covs = [c.covariance_matrix() for c in mission.map.components]
    sx = [3.0 * math.sqrt(c[0, 0]) for c in covs]
    sy = [3.0 * math.sqrt(c[1, 1]) for c in covs]
    px, py = start if start is not None else mission.start.position
    xmin = min([m[0] - s for m, s in zip(means, sx, strict=True)] + [px])
    xmax = max([m[0] + s for m, s in zip(means, sx, strict=True)] + [px])
    ymin = min([m[1] - s for m, s in zip(means, sy, strict=True)] + [py])
    ymax = max([m[1] + s for m, s in zip(means, sy, strict=True)] + [py])
    return xmin - r, ymin - r, xmax + r, ymax + r


def _quadrature_nodes(cov: Any, cell: float) -> int:
    """Nodes per cell of uavmission.core.coverage's cell-mass integral of one component."""
    if cov[0, 1] == 0.0:
        return 1
    sxx, sxy, syy = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    sx = math.sqrt(sxx)
    slope = sxy / sxx
    s_cond = math.sqrt(max(syy - sxy * slope, 0.0))
    # min(σx, σ_{y|x} / |slope|) without dividing by a (possibly subnormal) slope.
    scale = sx if sx * abs(slope) <= s_cond else s_cond / abs(slope)
    if not scale > 0:
        return 4 * 64
    return 4 * min(64, max(1, math.ceil(2.0 * cell / scale)))


def _stage_slots(mission: Mission, horizon: int) -> int:
    """Past-position slots summed over the stages (as CoverageMPC.reset allots them)."""
    p = mission.planner
    if p.past.mode == "reference":
        return horizon * (_steps(p.duration, p.sample_time) + 2)  # every stage sees all
    r = float(mission.sensor.footprint_radius)
    slots = int(p.past.slots)
    cull = (2.0 + p.past.cull_margin) * r
    density = slots / (0.5 * 4.0 * 1.5**2 + cull / r) ** 2
    total = 0
    for j in range(1, horizon + 1):
        t = p.sample_time * j
        area = (0.5 * float(mission.vehicle.max_accel) * t * t + cull) ** 2 / r**2
        total += int(min(slots, max(4, math.ceil(density * area))))
    return total


def _steps(duration: float, sample_time: float) -> int:
    return int(round(duration / sample_time))


def _route_evaluations(mission: Mission) -> int:
    """Candidates × particles × samples of one route-search plan (0 without one)."""
    target = mission.target
    search = getattr(target, "search", None)
    if target is None or search is None or search.planner != "route":
        return 0
    # The belief grows components as it is updated, so every datum counts (a bound).
    candidates = (len(search.spacings) * len(search.radii) * 2 * int(search.angles)
                  * int(search.datums))
    samples = max(1, int(round(float(search.lookahead) / float(mission.planner.sample_time))))
    return int(candidates * int(search.particles) * samples)


def _not_seen_elements(mission: Mission) -> int:
    """Components × not-seen grid cells at the start (3.33)–(3.34) (the belief's spread
    then changes with the flight; this bounds the first updates)."""
    target = mission.target
    if target is None:
        return 0
    from scipy.stats import chi2

    r = float(mission.sensor.footprint_radius)
    ns = target.not_seen
    from uavmission.estimators import DEFAULT_NOT_SEEN_CELL_RADII

    s = float(ns.cell_size) if ns.cell_size else DEFAULT_NOT_SEEN_CELL_RADII * r
    k2 = float(chi2.ppf(ns.confidence, df=2))
    xs, ys = [], []
    for c in target.prior.components:
        cov = c.cov()
        hx, hy = math.sqrt(k2 * cov[0, 0]), math.sqrt(k2 * cov[1, 1])
        xs += [c.mean[0] - hx, c.mean[0] + hx]
        ys += [c.mean[1] - hy, c.mean[1] + hy]
    rho = 0.5 * s
    sigma = math.sqrt(rho * rho / (-2.0 * math.log1p(-ns.inscribed_mass)))
    margin = math.ceil(3.0 * sigma / s - 1e-9)
    cells = (math.ceil((max(xs) - min(xs)) / s) + 2 + 2 * margin) * (
        math.ceil((max(ys) - min(ys)) / s) + 2 + 2 * margin)
    parents = max(len(target.prior.components), int(target.reduction.max_components))
    return int(min(parents * cells, 2**62))


def estimate_setup(
    mission: Mission,
    *,
    horizon: int | None = None,
    duration: float | None = None,
    planner_kind: str | None = None,
    mode: str = "receding",
) -> SetupEstimate:
    """Estimate the NLP's and the grids' size for ``mission`` with the given overrides.

    Parameters
    ----------
    mission
        A validated mission.
    horizon, duration, planner_kind, mode
        The command's overrides (``--horizon``, ``--duration``, ``--planner``, ``--mode``).

    Returns
    -------
    SetupEstimate
        Steps, coverage-grid cells and bytes, NLP terms, bytes and seconds.
    """
    p = mission.planner
    N = int(p.horizon if horizon is None else horizon)
    T = float(p.duration if duration is None else duration)
    Ts = float(p.sample_time)
    kind = p.kind if planner_kind is None else planner_kind
    steps = _steps(T, Ts)
    r = float(mission.sensor.footprint_radius)
    cell = float(mission.map.cell_size) if mission.map.cell_size else r / DEFAULT_CELLS_PER_RADIUS
    ny, nx = grid_shape(coverage_bounds(mission), cell)
    cells = nx * ny
    nodes = sum(_quadrature_nodes(c.covariance_matrix(), cell) for c in mission.map.components)
    M = len(mission.map.components)
    terms = 0
    if mission.target is not None:
        mpc = mission.target.mpc
        guidance = 8 if mpc.guidance_weight > 0 else 0
        terms = 2 * N * (2 * int(mpc.components) + 2 * guidance)
    elif kind == "mpc":
        extended = p.formulation == "extended"
        bumps = int(p.terminal.bumps) if extended else 0
        zones = len(mission.no_fly) + (len(mission.area.vertices()) + len(mission.area.holes)
                                       if mission.area else 0)
        terms = (N * (_TERMS_PER_COMPONENT * M + bumps + zones) + _stage_slots(mission, N)
                 + N * (N - 1) // 2)
        if mode == "offline":
            band = int(p.offline.band)
            # The whole-mission NLP: every stage, its banded pairs (and about as many near
            # pairs) and the map.
            terms = max(terms, steps * (_TERMS_PER_COMPONENT * M + 2 * band + zones))
    return SetupEstimate(
        steps=steps,
        grid_shape=(ny, nx),
        grid_cells=cells,
        grid_bytes=cells * GRID_BYTES_PER_CELL,
        grid_evaluations=cells * nodes,
        nlp_terms=terms,
        nlp_bytes=(_NLP_BASE_BYTES + terms * _NLP_BYTES_PER_TERM) if terms else 0,
        nlp_seconds=_NLP_SECONDS_PER_TERM15 * terms**1.5,
        not_seen_elements=_not_seen_elements(mission),
        route_evaluations=_route_evaluations(mission),
    )


def check_setup_cost(
    mission: Mission,
    *,
    horizon: int | None = None,
    duration: float | None = None,
    planner_kind: str | None = None,
    mode: str = "receding",
    limits: Limits | None = None,
    file: str = CLI_FILE,
) -> SetupEstimate:
    """:func:`estimate_setup`, refused above the budgets before anything is built.

    Parameters
    ----------
    mission
        A validated mission (its own settings already passed these checks at load).
    horizon, duration, planner_kind, mode
        The command's overrides; problems about the horizon then name ``--horizon``.
    limits
        The size limits (default: :func:`current_limits`).
    file
        Names the source in the problems (the command line by default).

    Returns
    -------
    SetupEstimate
        The estimate, when within every budget.

    Raises
    ------
    InputError
        Naming the estimate, the limit and the option that lowers it.
    """
    lim = limits or current_limits()
    est = estimate_setup(mission, horizon=horizon, duration=duration,
                         planner_kind=planner_kind, mode=mode)
    problems = est.problems(lim, file,
                            horizon_field="--horizon" if horizon is not None else
                            "planner.horizon")
    if est.steps > lim.max_steps:
        problems.append(Problem(file, f"{est.steps} planner steps, more than the limit of "
                                f"{lim.max_steps} ({_env('max_steps')}); shorten "
                                f"{'--duration' if duration is not None else 'planner.duration'}",
                                "--duration" if duration is not None else "planner.duration"))
    if problems:
        raise InputError(problems)
    return est


# ----------------------------------------------------------------------------- mission checks
Item = tuple[str, str]  # (field path, message), as FieldProblemError takes them

# Planner fields with their own limits (the generic MAX_PLANNER_WEIGHT bound skips them).
_PLANNER_OWN = {"sample_time", "duration", "horizon", "gamma", "solver.ipopt_options",
                "solver.max_iter", "solver.first_max_iter", "offline.max_iter", "past.slots",
                "terminal.bumps", "offline.band"}


def _numbers(value: Any, path: str) -> list[tuple[str, float]]:
    """(dotted path, number) of every int/float inside a dumped model."""
    if isinstance(value, bool):
        return []
    if isinstance(value, int | float):
        return [(path, float(value))]
    if isinstance(value, dict):
        return [x for k, v in value.items() for x in _numbers(v, f"{path}.{k}" if path else k)]
    if isinstance(value, list | tuple):
        return [x for i, v in enumerate(value) for x in _numbers(v, f"{path}[{i}]")]
    return []


def _weight_ratio(weights: list[float], path: str) -> list[Item]:
    top = max(weights)
    return [(f"{path}[{i}].weight", f"weight {_g(w)} is below {MIN_WEIGHT_RATIO:g} × the "
             f"largest weight {_g(top)} (it would vanish in rounding; drop the component)")
            for i, w in enumerate(weights) if w < MIN_WEIGHT_RATIO * top]


def _eig(c: Any) -> tuple[float, float]:
    e = np.linalg.eigvalsh(0.5 * (np.asarray(c, float) + np.asarray(c, float).T))
    return float(e[0]), float(e[-1])


def _planner_items(mission: Mission, limits: Limits) -> list[Item]:
    p = mission.planner
    items: list[Item] = []
    if not MIN_SAMPLE_TIME <= p.sample_time <= MAX_SAMPLE_TIME:
        items.append(("planner.sample_time", f"{_g(p.sample_time)} s is outside the sample-time "
                      f"limits {_g(MIN_SAMPLE_TIME)} … {_g(MAX_SAMPLE_TIME)} s"))
    if p.duration > MAX_DURATION:
        items.append(("planner.duration", f"{_g(p.duration)} s exceeds the duration limit of "
                      f"{_g(MAX_DURATION)} s"))
    elif not items and _steps(p.duration, p.sample_time) > limits.max_steps:
        items.append(("planner.duration", f"{_g(p.duration)} s is "
                      f"{_steps(p.duration, p.sample_time)} steps of {_g(p.sample_time)} s, "
                      f"more than the limit of {limits.max_steps} ({_env('max_steps')})"))
    if p.horizon > limits.max_horizon:
        items.append(("planner.horizon", f"{p.horizon} steps exceeds the horizon limit of "
                      f"{limits.max_horizon} ({_env('max_horizon')})"))
    if p.gamma > MAX_GAMMA:
        items.append(("planner.gamma", f"{_g(p.gamma)} exceeds the limit of {_g(MAX_GAMMA)} "
                      "(the overlap penalty peaks at e^(4γ))"))
    numbers = _numbers(p.model_dump(by_alias=True), "")
    by_path = dict(numbers)
    for name in ("solver.max_iter", "solver.first_max_iter", "offline.max_iter"):
        v = by_path[name]
        if v > MAX_ITERATIONS:
            items.append((f"planner.{name}", f"{v:.0f} exceeds the iteration limit of "
                          f"{MAX_ITERATIONS}"))
    for name, v in (("past.slots", p.past.slots), ("terminal.bumps", p.terminal.bumps),
                    ("offline.band", p.offline.band)):
        if v > MAX_SLOTS:
            items.append((f"planner.{name}", f"{v} exceeds the slot limit of {MAX_SLOTS}"))
    for path, v in numbers:
        if any(path == own or path.startswith(own + ".") for own in _PLANNER_OWN):
            continue
        if abs(v) > MAX_PLANNER_WEIGHT:
            items.append((f"planner.{path}", f"{_g(v)} exceeds the limit of "
                          f"{_g(MAX_PLANNER_WEIGHT)} for planner weights and scales"))
    return items


def _map_items(mission: Mission, limits: Limits) -> list[Item]:
    comps = mission.map.components
    items: list[Item] = []
    if len(comps) > limits.max_map_components:
        items.append(("map.components", f"{len(comps)} components, more than the limit of "
                      f"{limits.max_map_components} ({_env('max_map_components')})"))
        return items
    items += _weight_ratio([c.weight for c in comps], "map.components")
    r = float(mission.sensor.footprint_radius)
    floor = MIN_SIGMA_PER_RADIUS * r
    for i, c in enumerate(comps):
        where = f"map.components[{i}].{'covariance' if c.covariance is not None else 'sigma'}"
        lo, hi = _eig(c.covariance_matrix())
        s_lo, s_hi = math.sqrt(max(lo, 0.0)), math.sqrt(max(hi, 0.0))
        if s_lo < floor:
            items.append((where, f"smallest standard deviation {_g(s_lo)} m is below "
                          f"{MIN_SIGMA_PER_RADIUS:g} × the footprint radius ({_g(floor)} m)"))
        elif s_hi > MAX_COORDINATE:
            items.append((where, f"largest standard deviation {_g(s_hi)} m exceeds the "
                          f"coordinate limit {_g(MAX_COORDINATE)} m"))
        elif hi / lo > MAX_MAP_CONDITION:
            items.append((where, f"condition number {_g(hi / lo)} (eigenvalue ratio) exceeds "
                          f"the limit of {_g(MAX_MAP_CONDITION)}"))
    return items


def _target_cov_item(c: Any, where: str, *, semidefinite: bool = False) -> list[Item]:
    lo, hi = _eig(c)
    top = MAX_COORDINATE**2
    if hi > top:
        return [(where, f"largest eigenvalue {_g(hi)} exceeds the limit of {_g(top)}")]
    if semidefinite:
        return []
    if lo < MIN_TARGET_VARIANCE:
        return [(where, f"smallest eigenvalue {_g(lo)} is below the limit of "
                 f"{_g(MIN_TARGET_VARIANCE)}")]
    if hi / lo > MAX_TARGET_CONDITION:
        return [(where, f"condition number {_g(hi / lo)} exceeds the limit of "
                 f"{_g(MAX_TARGET_CONDITION)}")]
    return []


def _state_items(state: Any, where: str) -> list[Item]:
    items: list[Item] = []
    for k, v in enumerate(state):
        bound, unit = (MAX_COORDINATE, "m") if k < 2 else (MAX_SPEED, "m/s")
        if abs(v) > bound:
            items.append((f"{where}[{k}]", f"{_g(v)} {unit} is outside the "
                          f"{'coordinate' if k < 2 else 'speed'} limit ±{_g(bound)} {unit}"))
    return items


def _target_items(mission: Mission, limits: Limits) -> list[Item]:
    t = mission.target
    if t is None:
        return []
    items: list[Item] = []
    prior = t.prior.components
    noise = t.motion.noise
    cap = limits.max_target_components
    if t.reduction.max_components > cap:
        items.append(("target.reduction.max_components", f"{t.reduction.max_components} "
                      f"exceeds the limit of {cap} components ({_env('max_target_components')})"))
    if len(prior) > cap:
        items.append(("target.prior.components", f"{len(prior)} components, more than the "
                      f"limit of {cap} ({_env('max_target_components')})"))
    if len(noise) > limits.max_noise_components:
        items.append(("target.motion.noise", f"{len(noise)} components, more than the limit "
                      f"of {limits.max_noise_components} ({_env('max_noise_components')})"))
    if items:
        return items
    items += _weight_ratio([c.weight for c in prior], "target.prior.components")
    items += _weight_ratio([c.weight for c in noise], "target.motion.noise")
    for i, c in enumerate(prior):
        field = "covariance" if c.covariance is not None else "diag"
        items += _target_cov_item(c.cov(), f"target.prior.components[{i}].{field}")
        items += _state_items(c.mean, f"target.prior.components[{i}].mean")
    for i, c in enumerate(noise):
        field = "covariance" if c.covariance is not None else "diag"
        items += _target_cov_item(c.cov(), f"target.motion.noise[{i}].{field}",
                                  semidefinite=True)
        items += _state_items(c.mean, f"target.motion.noise[{i}].mean")
        for k, a in enumerate(c.input or ()):
            if abs(a) > MAX_ACCEL:
                items.append((f"target.motion.noise[{i}].input[{k}]", f"{_g(a)} m/s² is outside "
                              f"the acceleration limit ±{_g(MAX_ACCEL)} m/s²"))
    items += _target_cov_item(t.measurement_cov(), "target.measurement_noise")
    if t.truth.state is not None:
        items += _state_items(t.truth.state, "target.truth.state")
    cell = t.not_seen.cell_size
    if cell is not None and not MIN_FOOTPRINT_RADIUS <= cell <= MAX_COORDINATE:
        items.append(("target.not_seen.cell_size", f"{_g(cell)} m is outside the length "
                      f"limits {_g(MIN_FOOTPRINT_RADIUS)} … {_g(MAX_COORDINATE)} m"))
    if t.mpc.components > MAX_SLOTS:
        items.append(("target.mpc.components", f"{t.mpc.components} exceeds the slot limit "
                      f"of {MAX_SLOTS}"))
    for path, v in _numbers(t.mpc.model_dump(), "target.mpc"):
        if path != "target.mpc.components" and abs(v) > MAX_PLANNER_WEIGHT:
            items.append((path, f"{_g(v)} exceeds the limit of {_g(MAX_PLANNER_WEIGHT)} for "
                          "planner weights and scales"))
    return items


def check_simulate_cost(mission: Mission, *, duration: float | None = None,
                        limits: Limits | None = None, file: str = CLI_FILE) -> int:
    """Refuse a ``simulate`` run whose plant steps (duration × ``simulation.rates.rate_hz``)
    exceed the limit: the wind and GPS error series are precomputed at the plant rate.

    Parameters
    ----------
    mission
        A validated mission.
    duration
        ``--duration`` (s); None: ``planner.duration``.
    limits
        The size limits (default: :func:`current_limits`).
    file
        Names the source in the problem.

    Returns
    -------
    int
        The number of plant steps, when within the limit.

    Raises
    ------
    InputError
        Naming ``--duration`` (or ``simulation.rates.rate_hz``), the count and the limit.
    """
    lim = limits or current_limits()
    T = float(mission.planner.duration if duration is None else duration)
    rate = float(mission.simulation.rates.rate_hz)
    plant = T * rate
    if plant > lim.max_plant_steps:
        field = "--duration" if duration is not None else "simulation.rates.rate_hz"
        raise InputError(Problem(file, f"{_g(T)} s at the plant rate {_g(rate)} Hz is "
                                 f"{plant:.0f} plant steps, more than the limit of "
                                 f"{lim.max_plant_steps} ({_env('max_plant_steps')}); shorten "
                                 "the duration or lower simulation.rates.rate_hz", field))
    return int(math.ceil(plant))


def _geometry_items(mission: Mission) -> list[Item]:
    items: list[Item] = []
    if len(mission.no_fly) > MAX_NO_FLY_ZONES:
        items.append(("no_fly", f"{len(mission.no_fly)} zones, more than the limit of "
                      f"{MAX_NO_FLY_ZONES}"))
    return items


def mission_limit_items(mission: Mission, limits: Limits | None = None) -> list[Item]:
    """Every limit ``mission`` exceeds, as (field path, message); [] if none.

    Parameters
    ----------
    mission
        A mission whose fields passed their own checks (the range limits on coordinates,
        speeds, ... are field validators of the model).
    limits
        The size limits (default: :func:`current_limits`).

    Returns
    -------
    list of (str, str)
        Field path (``planner.horizon``, ``map.cell_size`` ...) and message naming the value
        and the limit, ready for ``FieldProblemError``.
    """
    lim = limits or current_limits()
    items = (_geometry_items(mission) + _planner_items(mission, lim) + _map_items(mission, lim)
             + _target_items(mission, lim))
    if items:
        return items  # the estimate needs values within the ranges above
    est = estimate_setup(mission)
    return [(p.path, p.message) for p in est.problems(lim, "")]
