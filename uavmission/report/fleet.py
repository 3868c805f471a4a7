"""Report figures of a fleet run (issue #18): every vehicle's path over the map, one
colour each (a flown run: the true path, and the estimate dotted), the union of each
vehicle's footprints with its own radius, the fleet's coverage, the closest approach
between any two vehicles against the separation they must keep, and for a flown run each
vehicle's navigation and tracking error.

They read ``/uav/<name>/pose`` (and ``/uav/<name>/estimate``, ``/uav/<name>/reference``)
of each vehicle and ``/fleet/metrics`` (the fleet's H_k and its minimum pairwise distance
between true positions at every sample); the vehicles, their footprint radii and the
separation come from the log's ``fleet`` metadata.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from scipy.spatial import cKDTree

from uavmission.recording.reader import RunLog
from uavmission.report.figures import (
    draw_zones,
    figure,
    fill_density,
    finish_map,
    fit_extent,
    legend_outside,
    map_density,
    map_extent,
    map_figure,
    new_figure,
    run_title,
)

FLEET_METRICS = "/fleet/metrics"


def fleet_info(run: RunLog) -> dict:
    """The log's ``fleet`` metadata: ``vehicles`` (names), ``separation`` (m).

    Parameters
    ----------
    run : RunLog

    Returns
    -------
    dict
        Empty for a single-vehicle run.
    """
    try:
        info = json.loads(run.settings.get("fleet", "{}"))
    except ValueError:
        return {}
    return info if isinstance(info, dict) else {}


def vehicle_paths(run: RunLog, topic: str = "pose") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each vehicle's logged (t, positions (n, 2)).

    Parameters
    ----------
    run : RunLog
    topic : str
        ``pose`` (the true path) or ``estimate`` (a flown vehicle's estimate).

    Returns
    -------
    dict
    """
    out = {}
    for name in fleet_info(run).get("vehicles", []):
        msgs = run.topic(f"/uav/{name}/{topic}")
        if msgs:
            t = np.array([m[0] for m in msgs])
            xy = np.array([[m[1]["pose"]["position"]["x"], m[1]["pose"]["position"]["y"]]
                           for m in msgs])
            out[str(name)] = (t, xy)
    return out


def vehicle_radii(run: RunLog) -> dict[str, float]:
    """Each vehicle's footprint radius (m): the ``fleet`` metadata's ``radii``, else (an
    older log) the mission's.

    Parameters
    ----------
    run : RunLog

    Returns
    -------
    dict
    """
    info = fleet_info(run)
    names = [str(n) for n in info.get("vehicles", [])]
    radii = info.get("radii")
    default = float(run.problem_json["radius"])
    if not isinstance(radii, list) or len(radii) != len(names):
        radii = [default] * len(names)
    return {n: float(r) for n, r in zip(names, radii, strict=True)}


def fleet_extent(run: RunLog, paths: dict[str, tuple[np.ndarray, np.ndarray]]
                 ) -> tuple[float, float, float, float]:
    """The map window holding the metric grid, the area and every vehicle's path.

    Parameters
    ----------
    run : RunLog
    paths : dict
        From :func:`vehicle_paths`.

    Returns
    -------
    tuple of float
    """
    xmin, ymin, xmax, ymax = map_extent(run)
    for _, xy in paths.values():
        if len(xy):
            xmin, ymin = min(xmin, float(xy[:, 0].min())), min(ymin, float(xy[:, 1].min()))
            xmax, ymax = max(xmax, float(xy[:, 0].max())), max(ymax, float(xy[:, 1].max()))
    return fit_extent((xmin, ymin, xmax, ymax))


def _colour(i: int) -> str:
    return f"C{(i + 1) % 10}"  # C0 is the map's blue


def _below_separation(run: RunLog) -> tuple[np.ndarray, float | None]:
    """Times of the samples whose closest pair was below the separation."""
    sep = fleet_info(run).get("separation")
    rows = run.topic(FLEET_METRICS)
    if not sep:
        return np.zeros(0), None
    t = [r[0] for r in rows if r[1].get("min_distance") is not None
         and r[1]["min_distance"] < float(sep) - 1e-9]
    return np.array(t, dtype=float), float(sep)


@figure("fleet_paths", "Every vehicle's path over the map", needs=(FLEET_METRICS,), order=11)
def fleet_paths_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    paths = vehicle_paths(run)
    if not paths:
        return None
    estimates = vehicle_paths(run, "estimate")
    extent = fleet_extent(run, paths)
    fig, ax = map_figure(extent)
    X, Y, H = map_density(run, extent)
    levels = fill_density(fig, ax, X, Y, H, "Blues")
    ax.contour(X, Y, H, levels=levels[1:], colors="steelblue", linewidths=0.4)
    draw_zones(ax, run)
    bad_t, sep = _below_separation(run)
    for i, (name, (t, xy)) in enumerate(paths.items()):
        colour = _colour(i)
        flown = " (true)" if name in estimates else ""
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.5, label=f"vehicle {name}{flown}")
        if name in estimates:
            e = estimates[name][1]
            ax.plot(e[:, 0], e[:, 1], ":", color=colour, lw=1.0,
                    label=f"vehicle {name} (estimate)")
        ax.plot(*xy[0], "o", color=colour, ms=7, mec="k")
        ax.plot(*xy[-1], "s", color=colour, ms=7, mec="k")
        if len(bad_t):
            hit = np.isin(np.round(t, 9), np.round(bad_t, 9))
            if hit.any():
                ax.plot(xy[hit, 0], xy[hit, 1], "rx", ms=6,
                        label=f"closer than {sep:g} m" if i == 0 else None)
    finish_map(fig, ax, extent)
    ax.set_title(f"Fleet paths (○ start, □ end)\n{run_title(run)}", fontsize=10)
    return fig


@figure("fleet_footprints", "Every vehicle's footprints (its own radius) over the map",
        needs=(FLEET_METRICS,), order=21)
def fleet_footprints_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    paths = vehicle_paths(run)
    if not paths:
        return None
    radii = vehicle_radii(run)
    extent = fleet_extent(run, paths)
    fig, ax = map_figure(extent)
    X, Y, H = map_density(run, extent)
    fill_density(fig, ax, X, Y, H, "Greys")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    for i, (name, (_, xy)) in enumerate(paths.items()):
        if not len(xy):
            continue
        colour = _colour(i)
        r = radii.get(name, float(run.problem_json["radius"]))
        dist = cKDTree(xy).query(pts)[0].reshape(X.shape)
        if np.any(dist < r):
            ax.contourf(X, Y, dist, levels=[0.0, r], colors=[colour], alpha=0.35)
            ax.contour(X, Y, dist, levels=[r], colors=[colour], linewidths=0.9)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=0.8,
                label=f"vehicle {name} (r = {r:g} m)")
    draw_zones(ax, run)
    finish_map(fig, ax, extent)
    rows = run.topic(FLEET_METRICS)
    final = f", H_T = {rows[-1][1]['coverage']:.3f}" if rows else ""
    ax.set_title(f"Covered by each vehicle{final}\n{run_title(run)}", fontsize=10)
    return fig


@figure("fleet_separation", "Closest approach between two vehicles against time",
        needs=(FLEET_METRICS,), order=41)
def fleet_separation_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    rows = run.topic(FLEET_METRICS)
    t = np.array([r[0] for r in rows])
    d = np.array([np.nan if r[1].get("min_distance") is None else r[1]["min_distance"]
                  for r in rows], dtype=float)
    if not np.isfinite(d).any():
        return None  # a fleet of one
    fig, axes = new_figure(2, 1, figsize=(7.0, 5.5))
    ax, cov = axes[0, 0], axes[1, 0]
    flown = bool(vehicle_paths(run, "estimate"))
    ax.plot(t, d, lw=1.4, label="closest pair (true)" if flown else "closest pair")
    sep = fleet_info(run).get("separation")
    if sep:
        ax.axhline(float(sep), color="red", ls="--", lw=1.0, label=f"separation {sep:g} m")
        bad = d < float(sep) - 1e-9
        if bad.any():
            ax.plot(t[bad], d[bad], "rx", ms=5, label="below the separation")
    ax.set_ylabel("distance (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"Separation and coverage\n{run_title(run)}", fontsize=10)
    h = np.array([r[1].get("coverage", np.nan) for r in rows], dtype=float)
    cov.plot(t, h, lw=1.4, color="C2", label="fleet coverage H_k")
    cov.set_xlabel("time (s)")
    cov.set_ylabel("coverage H_k")
    cov.set_ylim(bottom=0)
    cov.grid(alpha=0.3)
    legend_outside(cov)
    return fig


@figure("fleet_errors", "Each vehicle's navigation and tracking error against time",
        needs=(FLEET_METRICS,), order=42)
def fleet_errors_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    names = [str(n) for n in fleet_info(run).get("vehicles", [])]
    flown = [n for n in names if run.topic(f"/uav/{n}/reference")]
    if not flown:
        return None  # a plan run: nothing departs from its plan
    fig, axes = new_figure(2, 1, sharex=True, figsize=(7.0, 5.5))
    nav, trk = axes[0, 0], axes[1, 0]
    for name in flown:
        colour = _colour(names.index(name))
        m = run.topic(f"/uav/{name}/metrics")
        nav.plot([r[0] for r in m], [np.nan if r[1].get("navigation_error_m") is None
                                     else r[1]["navigation_error_m"] for r in m],
                 color=colour, lw=1.2, label=f"vehicle {name}")
        ref = run.topic(f"/uav/{name}/reference")
        trk.plot([r[0] for r in ref], [r[1]["error_m"] for r in ref], color=colour, lw=1.2,
                 label=f"vehicle {name}")
    nav.set_ylabel("navigation error (m)")
    nav.set_ylim(bottom=0)
    nav.grid(alpha=0.3)
    legend_outside(nav)
    nav.set_title(f"Navigation error (estimate − truth) and tracking error (truth − "
                  f"reference)\n{run_title(run)}", fontsize=10)
    trk.set_ylabel("tracking error (m)")
    trk.set_xlabel("time (s)")
    trk.set_ylim(bottom=0)
    trk.grid(alpha=0.3)
    legend_outside(trk)
    return fig
