"""Use case: build figures and report.html from run logs (``run.mcap`` only)."""

from __future__ import annotations

import io
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

from uavmission.errors import InputError, Problem
from uavmission.recording.reader import RunLog, read_run
from uavmission.report.figures import BuiltFigure, build_figures
from uavmission.report.html import EmbeddedFigure, RunDetails, png_markup, render, svg_markup
from uavmission.report.summary import RunSummary, summarise
from uavmission.util.atomic import atomic_path, atomic_write_text
from uavmission.util.run_folder import refuse_run_files

FORMATS = ("png", "svg", "pdf")
HTML_NAME = "report.html"

# Fixed metadata so identical logs give identical figure files (no dates, fixed SVG ids).
_SAVE_METADATA = {
    "png": {"Software": "uavmission"},
    "svg": {"Date": None, "Creator": "uavmission"},
    "pdf": {"CreationDate": None, "Creator": "uavmission", "Producer": "uavmission"},
}


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote.

    Parameters
    ----------
    outdir : pathlib.Path
        The report folder.
    html : pathlib.Path
        ``outdir/report.html``.
    figures : list of pathlib.Path
        Every figure file written, in the page's order.
    runs : list of RunSummary
        The summary-table row of each run, in the order given.
    """

    outdir: Path
    html: Path
    figures: list[Path]
    runs: list[RunSummary]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower() or "run"


MAX_NAME = 80  # characters of a figure's file name, extension included


def _file_name(built: BuiltFigure, runs: Sequence[RunLog], fmt: str) -> str:
    """``NAME.fmt`` (overlay or one run) or ``NAME-i-label-slug.fmt``, the slug cut so the
    name is at most ``MAX_NAME`` characters (the run index keeps names unique)."""
    if built.run_index is None or len(runs) == 1:
        return f"{built.spec.name}.{fmt}"
    run = runs[built.run_index]
    head, tail = f"{built.spec.name}-{built.run_index + 1}", f".{fmt}"
    room = MAX_NAME - len(head) - len(tail) - 1
    slug = _slug(run.label)[: max(room, 0)].rstrip("-")
    return f"{head}-{slug}{tail}" if slug else f"{head}{tail}"


def _render(fig: object, fmt: str) -> bytes:
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "uavmission", "svg.fonttype": "none"}):
        fig.savefig(buf, format=fmt, metadata=_SAVE_METADATA[fmt])  # type: ignore[attr-defined]
    return buf.getvalue()


def disambiguate_labels(logs: Sequence[RunLog]) -> None:
    """Runs sharing a label (same mission and planner) get their run folder's name added.

    Parameters
    ----------
    logs : sequence of RunLog
        The runs of one report; each duplicate's ``label_override`` is set in place.
    """
    labels = [log.label for log in logs]
    for log, label in zip(logs, labels, strict=True):
        if labels.count(label) > 1:
            where = log.path.parent.name if log.path.name == "run.mcap" else log.path.stem
            log.label_override = f"{label} ({where})"


def _write_figures(logs: Sequence[RunLog], out: Path, fmt: str,
                   say: Callable[[str], None]) -> tuple[list[EmbeddedFigure], list[Path]]:
    """Write one file per figure into ``out``; the page's figures and the files written."""
    embedded: list[EmbeddedFigure] = []
    written: list[Path] = []
    for built in build_figures(logs):
        name = _file_name(built, logs, fmt)
        say(f"figure {name}")
        data = _render(built.figure, fmt)
        with atomic_path(out / name) as tmp:
            tmp.write_bytes(data)
        written.append(out / name)
        caption = built.spec.title
        if built.run_index is not None and len(logs) > 1:
            caption += f" — {logs[built.run_index].label}"
        if fmt == "svg":
            markup = svg_markup(data.decode("utf-8"))
        else:
            png = data if fmt == "png" else _render(built.figure, "png")
            markup = png_markup(png, caption)
        embedded.append(EmbeddedFigure(caption, markup, name))
    return embedded, written


def _details(logs: Sequence[RunLog]) -> list[RunDetails]:
    """Each run's mission, versions and warning-or-worse events for the page."""
    return [
        RunDetails(
            label=log.label,
            source=str(log.path),
            mission_text=log.mission_text,
            versions=log.versions,
            events=[
                (e.t, e.level, e.message)
                for e in log.events
                if e.level in ("warning", "error", "fatal")
            ],  # fmt: skip
        )
        for log in logs
    ]


def _write_maps(logs: Sequence[RunLog], out: Path, say: Callable[[str], None]
                ) -> list[tuple[str, str]]:
    """One interactive map page per run with an origin: (link text, file name) each."""
    from uavmission.report.map_page import MAP_NAME, write_map_page

    links = []
    for i, log in enumerate(logs):
        name = MAP_NAME if len(logs) == 1 else f"map-{i + 1}.html"
        label = log.label
        if write_map_page(log, out, label, name) is not None:
            say(f"wrote {out / name}")
            links.append((f"map of {label} (OpenStreetMap)", name))
    return links


def build_report(
    runs: Sequence[str | os.PathLike[str]],
    outdir: str | os.PathLike[str],
    *,
    fmt: str = "png",
    salvage: bool = False,
    progress: Callable[[str], None] | None = None,
) -> ReportResult:
    """Read every run log, write one figure file per figure and ``report.html``.

    Every log is read (and checked) before anything is written; each file is written
    atomically, and identical logs give identical files.

    Parameters
    ----------
    runs : sequence of str or os.PathLike
        Each a run folder (its ``run.mcap``) or an ``.mcap`` file.
    outdir : str or os.PathLike
        The report folder (created if missing).
    fmt : {"png", "svg", "pdf"}
        The figure files' format (the page embeds PNG for ``"pdf"``).
    salvage : bool
        Report what a damaged or unfinished log (a killed run's ``run.mcap.partial``)
        holds instead of refusing it.
    progress : callable or None
        Called with a line of text per log read and per figure written.

    Returns
    -------
    ReportResult

    Raises
    ------
    InputError
        For an unknown format, no runs, a missing, corrupt, truncated or foreign log, or
        an ``outdir`` that is one of a run's own files.
    OSError
        When the folder or a file in it cannot be written.
    """
    if fmt not in FORMATS:
        raise InputError(Problem("--format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}"))
    if not runs:
        raise InputError(Problem("RUN", "give at least one run folder or .mcap file"))
    from uavmission.api.sweep import build_sweep_report, is_sweep_folder

    if len(runs) == 1 and is_sweep_folder(runs[0]):  # a study: its figures, not one run's
        return build_sweep_report(runs[0], outdir, fmt=fmt, progress=progress)
    say = progress or (lambda _msg: None)
    logs = []
    for path in runs:
        say(f"reading {path}")
        logs.append(read_run(path, salvage=salvage))
    disambiguate_labels(logs)
    out = Path(outdir)
    refuse_run_files(out, "--output")  # a report never replaces a run's own files
    out.mkdir(parents=True, exist_ok=True)

    summaries = [summarise(log) for log in logs]
    embedded, written = _write_figures(logs, out, fmt, say)
    missions = sorted({log.mission_name for log in logs})
    title = "uavmission report — " + ", ".join(missions)
    maps = _write_maps(logs, out, say)
    page = render(title, summaries, embedded, [str(log.path) for log in logs], _details(logs),
                  links=maps)
    html_path = out / HTML_NAME
    atomic_write_text(html_path, page)
    return ReportResult(out, html_path, written, summaries)
