"""Report figures of a fleet run (issue #18): every vehicle's path over the map, one
colour each, the fleet's coverage, and the closest approach between any two vehicles
against the separation they must keep.

They read ``/uav/<name>/pose`` of each vehicle and ``/fleet/metrics`` (the fleet's H_k and
its minimum pairwise distance at every sample); the vehicles and the separation come from
the log's ``fleet`` metadata.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from uavmission.recording.reader import RunLog
from uavmission.report.figures import (
    draw_zones,
    figure,
    fill_density,
    finish_map,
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


def vehicle_paths(run: RunLog) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each vehicle's logged (t, positions (n, 2)).

    Parameters
    ----------
    run : RunLog

    Returns
    -------
    dict
    """
    out = {}
    for name in fleet_info(run).get("vehicles", []):
        msgs = run.topic(f"/uav/{name}/pose")
        if msgs:
            t = np.array([m[0] for m in msgs])
            xy = np.array([[m[1]["pose"]["position"]["x"], m[1]["pose"]["position"]["y"]]
                           for m in msgs])
            out[str(name)] = (t, xy)
    return out


@figure("fleet_paths", "Every vehicle's path over the map", needs=(FLEET_METRICS,), order=11)
def fleet_paths_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    paths = vehicle_paths(run)
    if not paths:
        return None
    extent = map_extent(run)
    fig, ax = map_figure(extent)
    X, Y, H = map_density(run, extent)
    levels = fill_density(fig, ax, X, Y, H, "Blues")
    ax.contour(X, Y, H, levels=levels[1:], colors="steelblue", linewidths=0.4)
    draw_zones(ax, run)
    for i, (name, (_, xy)) in enumerate(paths.items()):
        colour = f"C{(i + 1) % 10}"  # C0 is the map's blue
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.5, label=f"vehicle {name}")
        ax.plot(*xy[0], "o", color=colour, ms=7, mec="k")
        ax.plot(*xy[-1], "s", color=colour, ms=7, mec="k")
    finish_map(fig, ax, extent)
    ax.set_title(f"Fleet paths (○ start, □ end)\n{run_title(run)}", fontsize=10)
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
    ax.plot(t, d, lw=1.4, label="closest pair")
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
