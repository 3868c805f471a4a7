"""Report figures for ``simulate`` runs: planned vs flown path, tracking error, attitude, motors.

They read the topics ``simulate`` adds to the log (``/uav/reference``, ``/uav/attitude``,
``/uav/motors``, ``/wind``) and are skipped for runs without them (e.g. ``plan`` runs).
Imported by :func:`uavmission.report.figures.registered_figures` through PLUGIN_MODULES.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from uavmission.recording.reader import RunLog
from uavmission.report.figures import (
    density_levels,
    draw_violations,
    draw_zones,
    figure,
    finish_map,
    legend_outside,
    map_density,
    map_extent,
    map_figure,
    new_figure,
    run_title,
)

REFERENCE = "/uav/reference"
ATTITUDE = "/uav/attitude"
MOTORS = "/uav/motors"
WIND = "/wind"


def series(run: RunLog, topic: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, values) of one numeric field of a topic; values NaN where missing or null."""
    rows = run.topic(topic)
    t = np.array([t for t, _ in rows], dtype=float)
    v = np.array([np.nan if p.get(key) is None else float(p[key]) for _, p in rows], dtype=float)
    return t, v


def _vectors(run: RunLog, topic: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, (K, n)) of a list-valued field; rows of unequal length are dropped."""
    rows = [(t, p.get(key) or []) for t, p in run.topic(topic)]
    n = max((len(v) for _, v in rows), default=0)
    rows = [(t, v) for t, v in rows if len(v) == n]
    if not n or not rows:
        return np.zeros(0), np.zeros((0, 0))
    return np.array([t for t, _ in rows], dtype=float), np.array(
        [[np.nan if x is None else float(x) for x in v] for _, v in rows], dtype=float
    )


@figure(
    "planned_vs_flown",
    "Planned (reference) and flown path",
    needs=("/metrics", REFERENCE),
    order=15,
)
def planned_vs_flown_figure(runs: Sequence[RunLog]) -> Figure:
    (run,) = runs
    extent = map_extent(run)
    fig, ax = map_figure(extent, colorbar=False)
    X, Y, H = map_density(run, extent)
    ax.contour(X, Y, H, levels=density_levels(H)[1:], colors="lightsteelblue", linewidths=0.6)
    draw_zones(ax, run)
    _, rx = series(run, REFERENCE, "x")
    _, ry = series(run, REFERENCE, "y")
    ax.plot(rx, ry, "--", color="tab:blue", lw=1.4, label="planned (reference)")
    pos = run.trajectory.positions
    ax.plot(pos[:, 0], pos[:, 1], "-", color="tab:orange", lw=1.2, label="flown (true)")
    ax.plot(*pos[0], "o", ms=9, mfc="limegreen", mec="k", label="start", zorder=5)
    ax.plot(*pos[-1], "s", ms=8, mfc="red", mec="k", label="end", zorder=5)
    draw_violations(ax, run)
    finish_map(fig, ax, extent)
    ax.set_title(f"Planned vs flown\n{run_title(run)}", fontsize=10)
    return fig


@figure("tracking_error", "Tracking error (and wind) against time", needs=(REFERENCE,), order=35)
def tracking_error_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    t, err = series(run, REFERENCE, "error_m")
    ok = np.isfinite(err)
    if not ok.any():
        return None
    has_wind = run.has(WIND)
    fig, axes = new_figure(2 if has_wind else 1, 1, sharex=True)
    ax = axes[0, 0]
    rms = float(np.sqrt(np.mean(err[ok] ** 2)))
    ax.plot(t, err, lw=1.0, label="horizontal error |p − p_ref|")
    ax.axhline(rms, color="tab:red", ls="--", lw=1.0, label=f"RMS {rms:.3g} m")
    ax.axhline(float(np.max(err[ok])), color="gray", ls=":", lw=1.0,
               label=f"max {np.max(err[ok]):.3g} m")  # fmt: skip
    ax.set_ylabel("tracking error (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"Tracking error\n{run_title(run)}", fontsize=10)
    if has_wind:
        tw, wx = series(run, WIND, "x")
        _, wy = series(run, WIND, "y")
        axw = axes[1, 0]
        axw.plot(tw, np.hypot(wx, wy), color="tab:green", lw=0.8, label="horizontal wind speed")
        axw.set_ylabel("wind (m/s)")
        axw.set_ylim(bottom=0)
        axw.grid(alpha=0.3)
        legend_outside(axw)
        axw.set_xlabel("time (s)")
    else:
        ax.set_xlabel("time (s)")
    return fig


@figure("attitude", "Attitude against time", needs=(ATTITUDE,), order=36)
def attitude_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    fig, axes = new_figure(2, 1, sharex=True)
    ax0, ax1 = axes[0, 0], axes[1, 0]
    drawn = False
    for key, label in (("roll_deg", "roll"), ("pitch_deg", "pitch")):
        t, v = series(run, ATTITUDE, key)
        if np.isfinite(v).any():
            ax0.plot(t, v, lw=0.9, label=label)
            drawn = True
    t, tilt = series(run, ATTITUDE, "tilt_deg")
    if np.isfinite(tilt).any():
        ax0.plot(t, tilt, lw=0.9, color="k", alpha=0.6, label="tilt")
        drawn = True
    t, yaw = series(run, ATTITUDE, "yaw_deg")
    if np.isfinite(yaw).any():
        ax1.plot(t, yaw, lw=0.9, color="tab:purple", label="yaw")
        drawn = True
    if not drawn:
        return None
    ax0.set_ylabel("angle (°)")
    ax0.grid(alpha=0.3)
    legend_outside(ax0)
    ax1.set_ylabel("yaw (°)")
    ax1.set_xlabel("time (s)")
    ax1.grid(alpha=0.3)
    ax0.set_title(f"Attitude\n{run_title(run)}", fontsize=10)
    return fig


@figure("motors", "Motor commands against time", needs=(MOTORS,), order=37)
def motors_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    t, cmd = _vectors(run, MOTORS, "commands")
    if not cmd.size:
        return None  # e.g. the double integrator has no motors
    fig, axes = new_figure(figsize=(7.0, 4.5))
    ax = axes[0, 0]
    for i in range(cmd.shape[1]):
        ax.plot(t, cmd[:, i], lw=0.8, label=f"motor {i + 1}")
    rows = run.topic(MOTORS)
    sat = np.array([bool(p.get("saturated")) for _, p in rows if len(p.get("commands") or [])
                    == cmd.shape[1]])  # fmt: skip
    if sat.any():
        ax.fill_between(t, 0, 1, where=sat, transform=ax.get_xaxis_transform(), color="red",
                        alpha=0.15, step="post",
                        label=f"saturated ({100 * sat.mean():.1f}% of steps)")  # fmt: skip
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rotor-speed command (rad/s)")
    ax.grid(alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"Motor commands\n{run_title(run)}", fontsize=10)
    return fig


# Where the altitudes are in the log: the /metrics row first (where the true, estimated and
# commanded z of trajectory.csv are logged when present), then the topics that carry them.
_ALTITUDES = (
    ("z", "true z", (("/metrics", "z"), ("/uav/pose", "pose.position.z"))),
    ("est_z", "estimate est_z", (("/metrics", "est_z"), ("/uav/estimate", "z"),
                                 ("/uav/reference", "est_z"))),
    ("ref_z", "commanded ref_z", (("/metrics", "ref_z"), (REFERENCE, "z"))),
)


def _field(payload: dict, path: str) -> float:
    v: object = payload
    for key in path.split("."):
        if not isinstance(v, dict) or v.get(key) is None:
            return np.nan
        v = v[key]
    try:
        return float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return np.nan


def altitude_series(run: RunLog) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The altitudes the log holds: ``{"z", "est_z", "ref_z"} -> (t, values (m))``.

    Each is read from the first place that has it (see ``_ALTITUDES``); an altitude the
    log does not hold anywhere is left out, so the figure works with logs written before
    and after ``est_z`` and ``ref_z`` were logged.

    Parameters
    ----------
    run : RunLog
        The decoded run log.

    Returns
    -------
    dict
        Name -> (times (s), altitudes (m)), only for names with at least one finite value.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, _, places in _ALTITUDES:
        for topic, path in places:
            rows = run.topic(topic)
            v = np.array([_field(p, path) for _, p in rows], dtype=float)
            if np.isfinite(v).any():
                out[name] = (np.array([t for t, _ in rows], dtype=float), v)
                break
    return out


def _mission_altitude(run: RunLog) -> float:
    try:
        return float(run.run_info.get("altitude_m", "nan"))
    except ValueError:
        return np.nan


@figure("altitude", "Altitude against time: true, estimated and commanded",
        needs=("/metrics", MOTORS), order=34)
def altitude_figure(runs: Sequence[RunLog]) -> Figure | None:
    (run,) = runs
    if not _vectors(run, MOTORS, "commands")[1].size:
        return None  # flown without rotors (the double integrator): its altitude is fixed
    alts = altitude_series(run)
    if "z" not in alts:
        return None
    fig, axes = new_figure(figsize=(7.0, 4.2))
    ax = axes[0, 0]
    styles = {"z": {"color": "tab:blue", "lw": 1.4},
              "est_z": {"color": "tab:orange", "lw": 0.9},
              "ref_z": {"color": "tab:green", "lw": 1.0, "ls": "--"}}
    for name, label, _ in _ALTITUDES:
        if name in alts:
            ax.plot(*alts[name], label=label, **styles[name])
    alt = _mission_altitude(run)
    if np.isfinite(alt):
        ax.axhline(alt, color="gray", ls=":", lw=1.0, label=f"mission altitude {alt:g} m")
    ax.axhline(0.0, color="saddlebrown", lw=1.0, label="0 m (home)")
    top = max([float(np.nanmax(v)) for _, v in alts.values()] + [alt if np.isfinite(alt) else 0])
    ax.set_ylim(min(0.0, *[float(np.nanmin(v)) for _, v in alts.values()]) - 0.05 * top,
                1.1 * top if top > 0 else 1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("altitude above home (m)")
    ax.grid(alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"Altitude\n{run_title(run)}", fontsize=10)
    return fig
