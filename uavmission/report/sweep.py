"""Figures of a study (a sweep folder): coverage curves with bands, box plots of the
headline figures per group, and the distribution of solve times.

Input is the sweep's results rows (:mod:`uavmission.sweep.results`) and a function giving
a cell's coverage curve H(t); nothing here reads files.  The band around a group's mean
curve is the pointwise 95 % t interval over its cells (the same interval as summary.md).
"""

from __future__ import annotations

import html
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from uavmission.report.html import png_markup
from uavmission.sweep.results import Row, Study, group_keys, groups, headline
from uavmission.sweep.stats import mean_ci

Curve = Callable[[str], tuple[list[float], list[float]] | None]
MAX_GROUPS = 24  # beyond this a legend or a box plot is unreadable; the rest are left out


def _label(keys: Sequence[str], values: Sequence[Any]) -> str:
    parts = []
    for k, v in zip(keys, values, strict=True):
        shown = f"{v:g}" if isinstance(v, float) else str(v)
        parts.append(shown if k in ("mission", "planner") else f"{k.split('.')[-1]}={shown}")
    return " · ".join(parts) or "all cells"


def _band(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...] | None:
    """Mean and pointwise 95 % t interval of curves on the shortest common time base."""
    if not curves:
        return None
    n = min(len(t) for t, _ in curves)
    if n < 2:
        return None
    t = curves[0][0][:n]
    stack = np.array([h[:n] for _, h in curves])
    cis = [mean_ci(stack[:, j]) for j in range(n)]
    return (t, np.array([c.mean for c in cis]), np.array([c.lo for c in cis]),
            np.array([c.hi for c in cis]))


def coverage_figure(rows: Sequence[Row], study: Study, curve: Curve) -> Figure | None:
    """H(t) per group: the mean over its cells with the 95 % band."""
    keys = group_keys(study)
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    drawn = 0
    for g, members in list(groups(rows, keys).items())[:MAX_GROUPS]:
        curves = []
        for r in members:
            c = curve(str(r.get("cell")))
            if c is not None:
                curves.append((np.asarray(c[0]), np.asarray(c[1])))
        band = _band(curves)
        if band is None:
            continue
        t, mean, lo, hi = band
        (line,) = ax.plot(t, mean, label=f"{_label(keys, g)} (n={len(curves)})")
        # H is a fraction of the map's mass: the band is drawn within [0, 1].
        ax.fill_between(t, np.clip(lo, 0, 1), np.clip(hi, 0, 1), color=line.get_color(),
                        alpha=0.2, linewidth=0)
        drawn += 1
    if not drawn:
        return None
    ax.set_xlabel("t (s)")
    ax.set_ylabel("coverage H(t) (fraction of the map's mass)")
    ax.set_title("Coverage over time: group mean and 95 % t band")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def box_figure(rows: Sequence[Row], study: Study, metrics: Sequence[str]) -> Figure | None:
    """A box plot per headline figure, one box per group (whiskers 1.5 IQR)."""
    keys = group_keys(study)
    grouped = list(groups(rows, keys).items())[:MAX_GROUPS]
    metrics = [m for m in metrics if m != "cell_wall_s"][:6] or list(metrics[:1])
    if not grouped or not metrics:
        return None
    fig = Figure(figsize=(max(6, 1.0 + 0.7 * len(grouped)), 2.6 * len(metrics) + 1),
                 layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(metrics), 1, sharex=True))
    labels = [_label(keys, g) for g, _ in grouped]
    for ax, m in zip(axes, metrics, strict=True):
        data = [[float(r[m]) for r in members if isinstance(r.get(m), int | float)
                 and np.isfinite(float(r[m]))] for _, members in grouped]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=labels)
        ax.set_ylabel(m, fontsize="small")
        ax.grid(alpha=0.3, axis="y")
    for tick in axes[-1].get_xticklabels():
        tick.set(rotation=30, ha="right", fontsize="small")
    fig.suptitle("Headline figures per group (over seeds and starts)")
    return fig


def solve_time_figure(rows: Sequence[Row], study: Study) -> Figure | None:
    """Per group, the distribution over cells of the median and p95 solve time."""
    keys = group_keys(study)
    grouped = list(groups(rows, keys).items())[:MAX_GROUPS]
    cols = [c for c in ("solve_time_ms.median", "solve_time_ms.p95")
            if any(isinstance(r.get(c), float) for _, ms in grouped for r in ms)]
    if not grouped or not cols:
        return None
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    positions = np.arange(len(grouped))
    width = 0.8 / len(cols)
    for i, c in enumerate(cols):
        data = [[float(r[c]) for r in ms if isinstance(r.get(c), int | float)
                 and np.isfinite(float(r[c])) and float(r[c]) > 0] or [np.nan]
                for _, ms in grouped]
        parts = ax.violinplot(data, positions=positions + (i - (len(cols) - 1) / 2) * width,
                              widths=width * 0.9, showmedians=True)
        parts["bodies"][0].set_label(c.split(".")[-1])
    ax.set_yscale("log")
    ax.set_xticks(positions, [_label(keys, g) for g, _ in grouped], rotation=30,
                  ha="right", fontsize="small")
    ax.set_ylabel("solve time per step (ms), per cell")
    ax.set_title("Solve times: distribution over the cells of each group")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize="small")
    return fig


def build_sweep_figures(rows: Sequence[Row], study: Study, curve: Curve
                        ) -> Iterator[tuple[str, str, Figure]]:
    """(file stem, title, figure) of every study figure the rows allow."""
    metrics = headline(rows)
    for name, title, make in (
        ("sweep-coverage", "Coverage over time per group", lambda: coverage_figure(
            rows, study, curve)),
        ("sweep-figures", "Headline figures per group", lambda: box_figure(
            rows, study, metrics)),
        ("sweep-solve-times", "Solve time distributions", lambda: solve_time_figure(
            rows, study)),
    ):
        fig = make()
        if fig is not None:
            yield name, title, fig


def sweep_html(name: str, summary_md: str, figures: Sequence[tuple[str, bytes]]) -> str:
    """A self-contained page: the figures (PNG bytes) and summary.md as text."""
    body = "\n".join(f"<figure>{png_markup(data, title)}<figcaption>{html.escape(title)}"
                     f"</figcaption></figure>" for title, data in figures)
    return (
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
        f"<title>uavmission sweep — {html.escape(name)}</title>"
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "img{max-width:100%}pre{white-space:pre-wrap;font-size:12px}</style></head><body>"
        f"<h1>Sweep {html.escape(name)}</h1>\n{body}\n"
        f"<h2>summary.md</h2><pre>{html.escape(summary_md)}</pre></body></html>\n"
    )
