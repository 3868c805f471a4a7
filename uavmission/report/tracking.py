"""Report figures for search-and-track runs (thesis Fig. 3.5-3.7), from the log only.

The topics these figures read (the contract with the tracking simulation):

- ``/target/truth``: the true target, JSON ``{timestamp, x, y, vx, vy}``, one per step;
- ``/target/measurement``: a detection, JSON ``{timestamp, x, y}`` (only when detected);
- ``/target/belief``: foxglove.Grid of the belief's position density (first field, any
  numeric type), logged with :meth:`RunRecorder.log_grid` at a snapshot rate;
- ``/metrics`` extras per step: ``components`` (mixture size after reduction) and
  ``filter_time_ms`` (optional); ``solve_time_ms`` as for coverage runs.

A figure is drawn only when its topics are present, so coverage runs never show them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib import patheffects
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from uavmission.recording.reader import RunLog
from uavmission.report.figures import (
    draw_zones,
    figure,
    legend_below,
    legend_outside,
    new_figure,
    run_title,
)

BELIEF_LABEL = "belief density (1/m²)"
_OUTLINE = [patheffects.withStroke(linewidth=1.8, foreground="0.25")]  # white on white legend

TRUTH = "/target/truth"
MEASUREMENT = "/target/measurement"
BELIEF = "/target/belief"
MAX_SNAPSHOTS = 6


def target_track(run: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), positions (K, 2)) of the true target."""
    rows = run.topic(TRUTH)
    t = np.array([t for t, _ in rows], dtype=float)
    xy = np.array([[float(p["x"]), float(p["y"])] for _, p in rows], dtype=float).reshape(-1, 2)
    return t, xy


def uav_distance(run: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """(t, |p_uav - p_target|) at the steps where both are logged (matched by time)."""
    traj = run.trajectory
    tt, target = target_track(run)
    if not len(tt) or not len(traj):
        return np.zeros(0), np.zeros(0)
    idx = np.clip(np.searchsorted(tt, traj.t - 1e-9), 0, len(tt) - 1)
    same = np.abs(tt[idx] - traj.t) < 1e-6
    d = np.hypot(*(traj.positions[same] - target[idx[same]]).T)
    return traj.t[same], d


def first_detection(run: RunLog) -> float | None:
    rows = run.topic(MEASUREMENT)
    return rows[0][0] if rows else None


def _snapshot_indices(n: int, k: int = MAX_SNAPSHOTS) -> list[int]:
    return sorted(set(np.linspace(0, n - 1, min(n, k)).round().astype(int).tolist()))


def story_indices(times: np.ndarray, detection: float | None, k: int = MAX_SNAPSHOTS
                  ) -> list[int]:
    """Snapshots that tell the story: about half spread over the search (before the first
    detection), the snapshot at the detection, the rest spread over the tracking. Without a
    detection (or one at the start) the snapshots are spread evenly."""
    n = len(times)
    if detection is None or n <= k or detection <= times[0]:
        return _snapshot_indices(n, k)
    det = int(np.searchsorted(times, detection - 1e-9))
    if det >= n:
        return _snapshot_indices(n, k)
    n_search = max(1, (k - 1) // 2)
    search = np.linspace(0, max(det - 1, 0), n_search).round().astype(int)
    track = np.linspace(det, n - 1, k - n_search).round().astype(int)
    return sorted(set(search.tolist()) | set(track.tolist()))


@figure(
    "belief_snapshots",
    "Belief snapshots with UAV and target (cf. thesis Fig. 3.5)",
    needs=("/metrics", BELIEF, TRUTH),
    order=60,
)
def belief_snapshots_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    grids = run.grid_fields(BELIEF)
    if not grids:
        return None
    det = first_detection(run)
    picks = story_indices(np.array([g[0] for g in grids]), det)
    after = [i for i in picks if det is not None and grids[i][0] >= det - 1e-9]
    first_after = after[0] if after else -1
    cols = min(3, len(picks))
    rows = int(np.ceil(len(picks) / cols))
    fig, axes = new_figure(rows, cols, figsize=(max(3.9 * cols, 5.0), 3.3 * rows + 1.0))
    traj = run.trajectory
    tt, target = target_track(run)
    r = float(run.problem_json["radius"])
    for ax in axes.ravel()[len(picks) :]:
        ax.set_visible(False)
    for i, (ax, gi) in enumerate(zip(axes.ravel(), picks, strict=False)):
        t, fields, corner, cell = grids[gi]
        dens = next(iter(fields.values()))
        ny, nx = dens.shape
        ext = (corner[0], corner[0] + nx * cell, corner[1], corner[1] + ny * cell)
        im = ax.imshow(dens, origin="lower", extent=ext, cmap="viridis", interpolation="nearest")
        # each snapshot its own scale: the belief sharpens by orders of magnitude once seen
        cb = fig.colorbar(im, ax=ax, shrink=0.9, pad=0.02)
        cb.ax.tick_params(labelsize=6)
        if i % cols == cols - 1 or i == len(picks) - 1:
            cb.set_label(BELIEF_LABEL, fontsize=7)
        k = int(np.clip(np.searchsorted(traj.t, t + 1e-9) - 1, 0, max(len(traj) - 1, 0)))
        if len(traj):
            pos = traj.positions[: k + 1]
            ax.plot(pos[:, 0], pos[:, 1], "-", color="white", lw=0.8, label="UAV path",
                    path_effects=_OUTLINE)
            ax.add_patch(Circle(tuple(pos[-1]), r, fill=False, ec="orange", lw=1.2,
                                label="footprint"))
            ax.plot(*pos[-1], "o", ms=4, color="orange", label="UAV")
        if len(tt):
            j = int(np.clip(np.searchsorted(tt, t + 1e-9) - 1, 0, len(tt) - 1))
            ax.plot(*target[j], "*", ms=10, mfc="red", mec="white", mew=0.6,
                    ls="none", label="true target")
        draw_zones(ax, run)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        phase = ("searching" if det is None or t < det - 1e-9
                 else "first detection" if gi == first_after else "after detection")
        ax.set_title(f"t = {t:.1f} s — {phase}", fontsize=9)
        ax.tick_params(labelsize=7)
        if i + cols >= len(picks):  # no snapshot below it
            ax.set_xlabel("x east (m)", fontsize=8)
        if i % cols == 0:
            ax.set_ylabel("y north (m)", fontsize=8)
    legend_below(fig, axes[0, 0])
    fig.set_layout_engine("compressed")  # 1:1 panels packed without gaps
    fig.suptitle(f"Belief (position density), UAV and target\n{run_title(run)}", fontsize=10)
    return fig


@figure(
    "target_distance",
    "UAV and target paths, distance against time (cf. thesis Fig. 3.6)",
    needs=("/metrics", TRUTH),
    order=61,
)
def target_distance_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    tt, target = target_track(run)
    t, d = uav_distance(run)
    if not len(tt):
        return None
    fig, axes = new_figure(1, 2, figsize=(11.0, 4.6))
    ax0, ax1 = axes[0, 0], axes[0, 1]
    pos = run.trajectory.positions
    ax0.plot(pos[:, 0], pos[:, 1], "-", color="tab:orange", lw=1.2, label="UAV")
    ax0.plot(target[:, 0], target[:, 1], "-", color="tab:red", lw=1.2, label="target")
    ax0.plot(*pos[0], "o", mfc="limegreen", mec="k", label="UAV start")
    ax0.plot(*target[0], "*", ms=10, mfc="red", mec="k", label="target start")
    meas = run.topic(MEASUREMENT)
    if meas:
        m = np.array([[p["x"], p["y"]] for _, p in meas], dtype=float)
        ax0.plot(m[:, 0], m[:, 1], ".", ms=2, color="k", alpha=0.5, label="measurements")
    draw_zones(ax0, run)
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel("x east (m)")
    ax0.set_ylabel("y north (m)")
    ax0.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3,
               frameon=False)  # below the x label, off the paths
    ax0.set_title("Paths")
    r = float(run.problem_json["radius"])
    ax1.plot(t, d, lw=1.0, label="distance UAV–target")
    ax1.axhline(r, color="tab:orange", ls="--", lw=1.0, label=f"footprint radius r = {r:g} m")
    det = first_detection(run)
    if det is not None:
        ax1.axvline(det, color="k", ls=":", lw=1.0, label=f"first detection {det:.1f} s")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("distance (m)")
    ax1.set_ylim(bottom=0)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
               frameon=False)
    ax1.set_title("Distance")
    fig.suptitle(run_title(run), fontsize=10)
    return fig


@figure(
    "components_time",
    "Solve time and number of mixture components against time (cf. thesis Fig. 3.7)",
    needs=("/metrics", TRUTH),
    order=62,
)
def components_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    comps = run.metric("components")
    if not np.isfinite(comps).any():
        return None
    t = run.trajectory.t
    fig, axes = new_figure(2, 1, sharex=True, figsize=(7.0, 5.0))
    ax0, ax1 = axes[0, 0], axes[1, 0]
    for key, label in (("solve_time_ms", "MPC solve"), ("filter_time_ms", "filter update")):
        v = run.metric(key)
        if np.isfinite(v).any():
            ax0.plot(t, v, lw=0.8, label=f"{label} (median {np.nanmedian(v):.3g} ms)")
    ax0.set_ylabel("time per step (ms)")
    ax0.grid(alpha=0.3)
    legend_outside(ax0)
    ax1.step(t, comps, where="post", color="tab:purple", lw=1.0)
    ax1.set_ylabel("components")
    ax1.set_xlabel("time (s)")
    ax1.set_ylim(bottom=0)
    ax1.grid(alpha=0.3)
    ax0.set_title(f"Computation and belief size\n{run_title(run)}", fontsize=10)
    return fig
