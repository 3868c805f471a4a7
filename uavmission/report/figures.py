"""Report figures built from run logs only, and the registry other features extend.

A figure is a :class:`FigureSpec`: a builder plus the topics every run must have for it.
``per_run`` figures are drawn once for each run; ``overlay`` figures get all runs at once
and draw them in one axes with a legend.  Later features (simulate, tracking) add figures
with :func:`register_figure` from their own module, listed in ``PLUGIN_MODULES`` so the
report imports it when it exists; a figure whose topics a run lacks is silently skipped.

Figures are ``matplotlib.figure.Figure`` objects (no pyplot, hence no global state and no
display); they render with the Agg canvas.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from scipy.spatial import cKDTree

from uavmission.core.bound import coverage_bound
from uavmission.recording.reader import RunLog
from uavmission.recording.recorder import TOPIC_METRICS

Scope = Literal["per_run", "overlay"]
Builder = Callable[[Sequence[RunLog]], Figure | None]

PLUGIN_MODULES = ("uavmission.report.simulate", "uavmission.report.tracking")

_FIGSIZE = (7.0, 5.5)
_DPI = 120
_RASTER = 240  # pixels per side for map and footprint rasters


@dataclass(frozen=True)
class FigureSpec:
    """One report figure.  ``build`` gets [run] (per_run) or every run (overlay) and may
    return None when it has nothing to draw."""

    name: str  # file stem, e.g. "trajectory"
    title: str  # caption in report.html
    build: Builder
    scope: Scope = "per_run"
    needs: tuple[str, ...] = (TOPIC_METRICS,)
    order: int = 100

    def applies_to(self, run: RunLog) -> bool:
        return run.has(*self.needs)


_REGISTRY: dict[str, FigureSpec] = {}


def register_figure(spec: FigureSpec) -> FigureSpec:
    """Add (or replace, by name) a figure; returns it, so it can decorate a builder."""
    _REGISTRY[spec.name] = spec
    return spec


def unregister_figure(name: str) -> None:
    """Remove a figure by name (no error if absent)."""
    _REGISTRY.pop(name, None)


def figure(
    name: str,
    title: str,
    *,
    scope: Scope = "per_run",
    needs: tuple[str, ...] = (TOPIC_METRICS,),
    order: int = 100,
) -> Callable[[Builder], Builder]:
    """Decorator form of :func:`register_figure`."""

    def wrap(build: Builder) -> Builder:
        register_figure(FigureSpec(name, title, build, scope, needs, order))
        return build

    return wrap


def registered_figures() -> list[FigureSpec]:
    """Every registered figure (built-in and plug-ins), in report order."""
    for module in PLUGIN_MODULES:
        if importlib.util.find_spec(module) is not None:
            importlib.import_module(module)
    return sorted(_REGISTRY.values(), key=lambda s: (s.order, s.name))


# ---------------------------------------------------------------------- drawing helpers
def new_figure(rows: int = 1, cols: int = 1, **kw: object) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=kw.pop("figsize", _FIGSIZE), dpi=_DPI, layout="constrained")  # type: ignore[arg-type]
    axes = fig.subplots(rows, cols, squeeze=False, **kw)  # type: ignore[arg-type]
    return fig, axes


def map_extent(run: RunLog) -> tuple[float, float, float, float]:
    """Plot window: the metric grid's bounds widened to hold the path and the area."""
    xmin, ymin, xmax, ymax = (float(b) for b in run.problem_json["bounds"])
    pts = [run.trajectory.positions]
    if run.problem_json.get("area") is not None:
        pts.append(np.array(run.problem_json["area"], dtype=float))
    allp = np.vstack([p for p in pts if len(p)]) if any(len(p) for p in pts) else None
    if allp is not None:
        xmin, ymin = min(xmin, allp[:, 0].min()), min(ymin, allp[:, 1].min())
        xmax, ymax = max(xmax, allp[:, 0].max()), max(ymax, allp[:, 1].max())
    pad = 0.03 * max(xmax - xmin, ymax - ymin)
    return xmin - pad, ymin - pad, xmax + pad, ymax + pad


def map_density(run: RunLog, extent: tuple[float, float, float, float], n: int = _RASTER):
    """The map h (2.1) sampled on an n x n raster of the extent: (X, Y, H)."""
    xs = np.linspace(extent[0], extent[2], n)
    ys = np.linspace(extent[1], extent[3], n)
    X, Y = np.meshgrid(xs, ys)
    H = run.mixture.pdf(np.stack([X, Y], axis=-1))
    return X, Y, H


def draw_zones(ax: Axes, run: RunLog) -> None:
    """The area's boundary and the no-fly zones (hatched red)."""
    p = run.problem_json
    if p.get("area") is not None:
        ax.add_patch(
            Polygon(np.array(p["area"]), closed=True, fill=False, ec="k", lw=1.5, label="area")
        )
    style = {"fc": (0.85, 0.1, 0.1, 0.25), "ec": "firebrick", "hatch": "//", "lw": 1.2}
    first = True
    for cx, cy, r in p.get("no_fly_circles", []):
        ax.add_patch(Circle((cx, cy), r, label="no-fly" if first else None, **style))
        first = False
    for poly in p.get("no_fly_polygons", []):
        ax.add_patch(Polygon(np.array(poly), closed=True, label="no-fly" if first else None,
                             **style))  # fmt: skip
        first = False


def draw_path(ax: Axes, run: RunLog, color: str = "tab:orange") -> None:
    pos = run.trajectory.positions
    if not len(pos):
        return
    ax.plot(pos[:, 0], pos[:, 1], "-", color=color, lw=1.6, label="path")
    ax.plot(*pos[0], "o", ms=9, mfc="limegreen", mec="k", label="start", zorder=5)
    ax.plot(*pos[-1], "s", ms=8, mfc="red", mec="k", label="end", zorder=5)


def _finish_map(ax: Axes, extent: tuple[float, float, float, float]) -> None:
    ax.set_xlim(extent[0], extent[2])
    ax.set_ylim(extent[1], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    # Below the axes, so it never hides the path or the zones.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=6, fontsize=8, frameon=False)


def path_distance(run: RunLog, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Distance from each raster point to the nearest visited position (inf if none).

    The union of footprints (2.3) is where this is below r; contouring the distance
    field at r gives a smooth outline where a boolean mask would be jagged.
    """
    pos = run.trajectory.positions
    if not len(pos):
        return np.full(X.shape, np.inf)
    dist, _ = cKDTree(pos).query(np.column_stack([X.ravel(), Y.ravel()]))
    return dist.reshape(X.shape)


def density_levels(H: np.ndarray, n: int = 12, span: float = 1e-3) -> np.ndarray:
    """Contour levels spaced geometrically from ``span``·max to max.

    Linear levels hide broad components next to a sharp peak (example 3's narrow
    component is ~20× denser than the others), so every component gets its rings.
    """
    top = float(np.nanmax(H)) if H.size else 0.0
    if not np.isfinite(top) or top <= 0.0:
        return np.array([0.0, 1.0])
    return np.concatenate([[0.0], np.geomspace(span * top, top, n)])


def fill_density(fig: Figure, ax, X: np.ndarray, Y: np.ndarray, H: np.ndarray,
                 cmap: str) -> np.ndarray:
    """Filled contours of the map density on geometric levels, with a colour bar; returns
    the levels (one colour band per level, so low levels are not all the palest)."""
    levels = density_levels(H)
    cs = ax.contourf(X, Y, H, levels=levels, cmap=cmap, norm=BoundaryNorm(levels, ncolors=256))
    fig.colorbar(cs, ax=ax, label="map density h(p)", shrink=0.85)
    return levels


def run_title(run: RunLog) -> str:
    return f"{run.label}" + ("" if run.status == "completed" else f" ({run.status})")


# ---------------------------------------------------------------------- built-in figures
@figure("trajectory", "Trajectory over the map", order=10)
def trajectory_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    fig, axes = new_figure()
    ax = axes[0, 0]
    extent = map_extent(run)
    X, Y, H = map_density(run, extent)
    levels = fill_density(fig, ax, X, Y, H, "Blues")
    ax.contour(X, Y, H, levels=levels[1:], colors="steelblue", linewidths=0.4)
    draw_zones(ax, run)
    draw_path(ax, run)
    _finish_map(ax, extent)
    ax.set_title(f"Trajectory\n{run_title(run)}", fontsize=10)
    return fig


@figure("footprints", "Union of footprints (what was covered) over the map", order=20)
def footprints_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    fig, axes = new_figure()
    ax = axes[0, 0]
    extent = map_extent(run)
    X, Y, H = map_density(run, extent)
    fill_density(fig, ax, X, Y, H, "Greys")
    dist = path_distance(run, X, Y)
    r = float(run.problem_json["radius"])
    if np.any(dist < r):
        ax.contourf(X, Y, dist, levels=[0.0, r], colors=["orange"], alpha=0.45)
        ax.contour(X, Y, dist, levels=[r], colors="darkorange", linewidths=1.0)
        ax.plot([], [], "s", color="orange", alpha=0.6, ms=10, label="covered (union of discs)")
    draw_zones(ax, run)
    draw_path(ax, run, color="saddlebrown")
    _finish_map(ax, extent)
    h = run.trajectory.coverage
    final = f", H_T = {h[-1]:.3f}" if len(h) and np.isfinite(h[-1]) else ""
    ax.set_title(f"Covered area{final}\n{run_title(run)}", fontsize=10)
    return fig


@figure("position_accel", "Position and acceleration against time", order=30)
def position_accel_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    traj = run.trajectory
    fig, axes = new_figure(2, 1, sharex=True)
    ax0, ax1 = axes[0, 0], axes[1, 0]
    ax0.plot(traj.t, traj.states[:, 0], label="x")
    ax0.plot(traj.t, traj.states[:, 1], label="y")
    ax0.set_ylabel("position (m)")
    ax0.legend(loc="best", fontsize=8)
    ax0.grid(alpha=0.3)
    ax1.step(traj.t, traj.controls[:, 0], where="post", label="a_x")
    ax1.step(traj.t, traj.controls[:, 1], where="post", label="a_y")
    a_max = float(run.problem_json.get("max_accel", np.nan))
    if np.isfinite(a_max):
        for sign in (1, -1):
            ax1.axhline(sign * a_max, color="gray", ls="--", lw=0.8)
        ax1.plot([], [], "--", color="gray", lw=0.8, label="±a_max")
    ax1.set_ylabel("acceleration (m/s²)")
    ax1.set_xlabel("time (s)")
    ax1.legend(loc="best", fontsize=8)
    ax1.grid(alpha=0.3)
    ax0.set_title(f"Position and acceleration\n{run_title(run)}", fontsize=10)
    return fig


def _coverage_bound(run: RunLog) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, H_bound) of the run's problem (rebuilt from the log), or None if the log has no
    problem or it cannot be rebuilt (an older log)."""
    try:
        return coverage_bound(run.problem)
    except (KeyError, TypeError, ValueError):
        return None


@figure("coverage", "Coverage H_k against time, with the physical upper bound (dashed)",
        scope="overlay", order=40)
def coverage_figure(runs: Sequence[RunLog]) -> Figure | None:
    fig, axes = new_figure(figsize=(7.0, 4.5))
    ax = axes[0, 0]
    drawn = False
    bounds = []
    for run in runs:
        traj = run.trajectory
        if np.isfinite(traj.coverage).any():
            line, = ax.plot(traj.t, traj.coverage, lw=1.6, label=run.label)
            drawn = True
            bound = _coverage_bound(run)
            if bound is not None:
                bounds.append((bound, line.get_color(), run.label))
    if not drawn:
        return None
    same = len(bounds) > 1 and all(
        len(b[0][1]) == len(bounds[0][0][1]) and np.allclose(b[0][1], bounds[0][0][1])
        for b in bounds)
    if same:  # the runs share the problem: one bound for all
        ax.plot(*bounds[0][0], color="gray", ls="--", lw=1.0, label="physical upper bound")
    else:
        for bound, color, label in bounds:
            ax.plot(*bound, color=color, ls="--", lw=1.0, label=f"{label}: upper bound")
    totals = {round(float(np.sum(r.mixture.weights)), 12) for r in runs}
    if len(totals) == 1:  # one line only when every run shares the map's total mass
        ax.axhline(totals.pop(), color="gray", ls=":", lw=0.8, label="total map mass")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("coverage H_k")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Coverage")
    return fig


@figure("solve_time", "Solve time per step with its mean", scope="overlay", order=50)
def solve_time_figure(runs: Sequence[RunLog]) -> Figure | None:
    fig, axes = new_figure(figsize=(7.0, 4.5))
    ax = axes[0, 0]
    drawn = False
    for k, run in enumerate(runs):
        ms = run.metric("solve_time_ms")
        ok = np.isfinite(ms)
        if not ok.any():
            continue
        color = f"C{k % 10}"
        t = run.trajectory.t
        mean = float(np.mean(ms[ok]))
        ax.plot(t[ok], ms[ok], ".-", ms=3, lw=0.6, color=color, label=f"{run.label}")
        failed = np.array([row.get("success") is False for row in run.metrics]) & ok
        if failed.any():
            ax.plot(t[failed], ms[failed], "x", ms=7, mew=1.5, color=color,
                    label=f"solver fallback ({int(failed.sum())})")  # fmt: skip
        ax.axhline(mean, color=color, ls="--", lw=1.2, label=f"mean {mean:.3g} ms")
        drawn = True
    if not drawn:
        return None
    positive = [m for r in runs for m in r.metric("solve_time_ms") if np.isfinite(m) and m > 0]
    if positive and max(positive) / min(positive) > 100:
        ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("solve time (ms)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Solve time per step")
    return fig


# ---------------------------------------------------------------------- building
@dataclass(frozen=True)
class BuiltFigure:
    spec: FigureSpec
    figure: Figure
    run_index: int | None  # None for an overlay


def build_figures(runs: Sequence[RunLog]) -> list[BuiltFigure]:
    """Every applicable figure for these runs, in report order."""
    out: list[BuiltFigure] = []
    for spec in registered_figures():
        if spec.scope == "overlay":
            usable = [r for r in runs if spec.applies_to(r)]
            fig = spec.build(usable) if usable else None
            if fig is not None:
                out.append(BuiltFigure(spec, fig, None))
            continue
        for i, run in enumerate(runs):
            if spec.applies_to(run):
                fig = spec.build([run])
                if fig is not None:
                    out.append(BuiltFigure(spec, fig, i))
    return out
