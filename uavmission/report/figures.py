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
from uavmission.report.summary import violation_depths

Scope = Literal["per_run", "overlay"]
Builder = Callable[[Sequence[RunLog]], Figure | None]

PLUGIN_MODULES = ("uavmission.report.simulate", "uavmission.report.tracking",
                  "uavmission.report.fleet")

_FIGSIZE = (7.0, 5.5)
_DPI = 120
_RASTER = 240  # pixels per side for map and footprint rasters
DENSITY_LABEL = "map density h(p) (1/m²)"  # h is a mass per area: its unit is 1/m²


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
    """A constrained-layout figure and its (rows, cols) axes array.

    Parameters
    ----------
    rows, cols : int
        The axes grid.
    **kw
        ``figsize`` (inches), else passed to ``Figure.subplots``.

    Returns
    -------
    tuple
        The figure and its axes (always 2-D).
    """
    fig = Figure(figsize=kw.pop("figsize", _FIGSIZE), dpi=_DPI, layout="constrained")  # type: ignore[arg-type]
    axes = fig.subplots(rows, cols, squeeze=False, **kw)  # type: ignore[arg-type]
    return fig, axes


# Map figures: the axes is sized to the extent's aspect (1:1 metres), so a long thin path
# gets a wide short figure instead of a strip in a square one.
_MAP_SIDE = 5.4  # inches of the map's longer side
_MAP_MIN_RATIO = 0.3  # a thinner extent is widened on its short side
_MAP_EXTRA = (1.9, 1.5)  # inches around the map: labels, colour bar / title, legend


def fit_extent(extent: tuple[float, float, float, float],
               min_ratio: float = _MAP_MIN_RATIO) -> tuple[float, float, float, float]:
    """The extent widened on its short side (about its centre) so that short / long is at
    least ``min_ratio``.

    Parameters
    ----------
    extent : tuple of float
        (xmin, ymin, xmax, ymax) in metres.
    min_ratio : float
        Smallest allowed ratio of the short side to the long one.

    Returns
    -------
    tuple of float
        The (possibly) widened extent.
    """
    xmin, ymin, xmax, ymax = extent
    dx, dy = max(xmax - xmin, 1e-9), max(ymax - ymin, 1e-9)
    if dy < min_ratio * dx:
        c, half = 0.5 * (ymin + ymax), 0.5 * min_ratio * dx
        ymin, ymax = c - half, c + half
    elif dx < min_ratio * dy:
        c, half = 0.5 * (xmin + xmax), 0.5 * min_ratio * dy
        xmin, xmax = c - half, c + half
    return xmin, ymin, xmax, ymax


def map_figure(extent: tuple[float, float, float, float], *, colorbar: bool = True
               ) -> tuple[Figure, Axes]:
    """A one-axes figure whose size follows the extent's aspect ratio.

    Parameters
    ----------
    extent : tuple of float
        (xmin, ymin, xmax, ymax), already passed through :func:`fit_extent`.
    colorbar : bool
        Leave room for a colour bar at the right.

    Returns
    -------
    tuple
        The figure and its axes.
    """
    dx, dy = extent[2] - extent[0], extent[3] - extent[1]
    w, h = (_MAP_SIDE, _MAP_SIDE * dy / dx) if dx >= dy else (_MAP_SIDE * dx / dy, _MAP_SIDE)
    extra_w = _MAP_EXTRA[0] if colorbar else _MAP_EXTRA[0] - 1.0
    # never narrower than the legend below needs
    fig, axes = new_figure(figsize=(max(w + extra_w, 4.8), h + _MAP_EXTRA[1]))
    fig.set_layout_engine("compressed")  # the constrained layout made for 1:1 axes
    return fig, axes[0, 0]


def legend_below(fig: Figure, ax: Axes, fontsize: float = 8) -> None:
    """The axes' legend entries in one figure legend below everything (x label included),
    so it hides neither data nor labels.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (constrained layout).
    ax : matplotlib.axes.Axes
        The axes whose handles are shown.
    fontsize : float
        Legend font size.
    """
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return
    # as many columns as the widest entries allow (about 0.6 em per character at 8 pt)
    room = fig.get_size_inches()[0] - 0.4
    widths = sorted((0.55 + 0.062 * fontsize / 8 * len(lb) for lb in labels), reverse=True)
    ncol = 1
    while ncol < len(widths) and sum(widths[: ncol + 1]) <= room:
        ncol += 1
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=fontsize,
               frameon=False)


def legend_outside(ax: Axes, fontsize: float = 8) -> None:
    """The axes' legend to the right of it (outside the data), for time series.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    fontsize : float
        Legend font size.
    """
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=fontsize, frameon=False)


def map_extent(run: RunLog) -> tuple[float, float, float, float]:
    """Plot window: the metric grid's bounds widened to hold the path and the area, and on
    its short side to an aspect of at least 0.3 (see :func:`fit_extent`).

    Parameters
    ----------
    run : RunLog
        The run.

    Returns
    -------
    tuple of float
        (xmin, ymin, xmax, ymax) in metres.
    """
    xmin, ymin, xmax, ymax = (float(b) for b in run.problem_json["bounds"])
    pts = [run.trajectory.positions]
    if run.problem_json.get("area") is not None:
        pts.append(np.array(run.problem_json["area"], dtype=float))
    allp = np.vstack([p for p in pts if len(p)]) if any(len(p) for p in pts) else None
    if allp is not None:
        xmin, ymin = min(xmin, allp[:, 0].min()), min(ymin, allp[:, 1].min())
        xmax, ymax = max(xmax, allp[:, 0].max()), max(ymax, allp[:, 1].max())
    pad = 0.03 * max(xmax - xmin, ymax - ymin)
    return fit_extent((xmin - pad, ymin - pad, xmax + pad, ymax + pad))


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
    hole = {"fc": (0.35, 0.55, 0.2, 0.35), "ec": "darkgreen", "hatch": "xx", "lw": 1.2}
    for k, poly in enumerate(p.get("holes", [])):
        ax.add_patch(Polygon(np.array(poly), closed=True, label="hole" if k == 0 else None,
                             **hole))  # fmt: skip


def draw_path(ax: Axes, run: RunLog, color: str = "tab:orange") -> None:
    """The logged (true) path with its start and end markers.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The map axes.
    run : RunLog
        The run.
    color : str
        The path's colour.
    """
    pos = run.trajectory.positions
    if not len(pos):
        return
    ax.plot(pos[:, 0], pos[:, 1], "-", color=color, lw=1.6, label="path")
    ax.plot(*pos[0], "o", ms=9, mfc="limegreen", mec="k", label="start", zorder=5)
    ax.plot(*pos[-1], "s", ms=8, mfc="red", mec="k", label="end", zorder=5)


def finish_map(fig: Figure, ax: Axes, extent: tuple[float, float, float, float]) -> None:
    """Limits, 1:1 aspect, axis labels and the legend below the figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure from :func:`map_figure`.
    ax : matplotlib.axes.Axes
        Its map axes.
    extent : tuple of float
        (xmin, ymin, xmax, ymax) in metres.
    """
    ax.set_xlim(extent[0], extent[2])
    ax.set_ylim(extent[1], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    legend_below(fig, ax)  # below the x label: it hides neither the path nor the zones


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
    fig.colorbar(cs, ax=ax, label=DENSITY_LABEL)
    return levels


def draw_violations(ax: Axes, run: RunLog) -> None:
    """Red markers on the logged (true) positions outside the area or inside a no-fly zone
    (the samples the summary table counts).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The map axes.
    run : RunLog
        The run.
    """
    depth = violation_depths(run)
    bad = np.isfinite(depth)
    if bad.any():
        pos = run.trajectory.positions[bad]
        ax.plot(pos[:, 0], pos[:, 1], "o", ms=3.5, mfc="red", mec="darkred", mew=0.5,
                ls="none", zorder=6,
                label=f"violation ({int(bad.sum())}, worst {float(np.max(depth[bad])):.2f} m)")


def run_title(run: RunLog) -> str:
    """The run's label, with its status when it did not complete.

    Parameters
    ----------
    run : RunLog
        The run.

    Returns
    -------
    str
    """
    return f"{run.label}" + ("" if run.status == "completed" else f" ({run.status})")


def _short_mission(name: str) -> str:
    """A mission name up to its first dash clause: "Coverage example 4 — four ..." ->
    "Coverage example 4"."""
    for sep in (" — ", " – ", " - ", ": "):
        if sep in name:
            return name.split(sep, 1)[0]
    return name


def legend_labels(runs: Sequence[RunLog]) -> list[str]:
    """Legend labels of an overlay's runs: what tells them apart, not the mission name
    when they share it (the title names it, see :func:`overlay_title`).

    One mission: planner (and command mode), plus the run folder when the report had to
    tell two such runs apart. Several missions: each label starts with the mission's name
    cut at its first dash clause ("Coverage example 4 / mpc").

    Parameters
    ----------
    runs : sequence of RunLog
        The overlay's runs.

    Returns
    -------
    list of str
        One label per run, in order.
    """
    missions = {run.mission_name for run in runs}
    shorts = {_short_mission(m) for m in missions}
    out = []
    for run in runs:
        label, name = run.label, run.mission_name
        if name and label.startswith(name + " / "):
            rest = label[len(name) + 3:]
            if len(missions) == 1:
                label = rest
            elif len(shorts) == len(missions):
                label = f"{_short_mission(name)} / {rest}"
        out.append(label)
    return out


def overlay_title(what: str, runs: Sequence[RunLog]) -> str:
    """``what`` over the shared mission's name (second line) when the runs share one.

    Parameters
    ----------
    what : str
        The figure's subject.
    runs : sequence of RunLog
        The overlay's runs.

    Returns
    -------
    str
    """
    missions = {run.mission_name for run in runs}
    if len(missions) == 1 and (name := missions.pop()):
        return f"{what}\n{name}"
    return what


# ---------------------------------------------------------------------- built-in figures
@figure("trajectory", "Trajectory over the map", order=10)
def trajectory_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    extent = map_extent(run)
    fig, ax = map_figure(extent)
    X, Y, H = map_density(run, extent)
    levels = fill_density(fig, ax, X, Y, H, "Blues")
    ax.contour(X, Y, H, levels=levels[1:], colors="steelblue", linewidths=0.4)
    draw_zones(ax, run)
    draw_path(ax, run)
    draw_violations(ax, run)
    finish_map(fig, ax, extent)
    ax.set_title(f"Trajectory\n{run_title(run)}", fontsize=10)
    return fig


@figure("footprints", "Union of footprints (what was covered) over the map", order=20)
def footprints_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    extent = map_extent(run)
    fig, ax = map_figure(extent)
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
    finish_map(fig, ax, extent)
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
    legend_outside(ax0)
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
    legend_outside(ax1)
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
    for run, label in zip(runs, legend_labels(runs), strict=True):
        traj = run.trajectory
        if np.isfinite(traj.coverage).any():
            line, = ax.plot(traj.t, traj.coverage, lw=1.6, label=label)
            drawn = True
            bound = _coverage_bound(run)
            if bound is not None:
                bounds.append((bound, line.get_color(), label))
    if not drawn:
        return None
    same = len(bounds) > 1 and all(
        len(b[0][1]) == len(bounds[0][0][1]) and np.allclose(b[0][1], bounds[0][0][1])
        for b in bounds)
    if same or len(bounds) == 1:  # the runs share the problem: one bound for all
        ax.plot(*bounds[0][0], color="gray" if same else bounds[0][1], ls="--", lw=1.0,
                label="physical upper bound")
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
    legend_outside(ax)
    ax.set_title(overlay_title("Coverage", runs), fontsize=10)
    return fig


@figure("solve_time", "Solve time per step with its mean", scope="overlay", order=50)
def solve_time_figure(runs: Sequence[RunLog]) -> Figure | None:
    fig, axes = new_figure(figsize=(7.0, 4.5))
    ax = axes[0, 0]
    drawn = False
    labels = legend_labels(runs)
    for k, run in enumerate(runs):
        ms = run.metric("solve_time_ms")
        ok = np.isfinite(ms)
        if not ok.any():
            continue
        color = f"C{k % 10}"
        t = run.trajectory.t
        mean = float(np.mean(ms[ok]))
        ax.plot(t[ok], ms[ok], ".-", ms=3, lw=0.6, color=color, label=labels[k])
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
    legend_outside(ax)
    ax.set_title(overlay_title("Solve time per step", runs), fontsize=10)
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
