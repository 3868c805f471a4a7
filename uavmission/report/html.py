"""One self-contained report.html: summary table and every figure inlined (no external files).

PNG figures are inlined as base64 data URIs, SVG figures as inline ``<svg>`` markup.  PDF
cannot be shown inline by every browser, so with ``--format pdf`` the page inlines a PNG
rendering and links the PDF files beside it.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from uavmission.report.summary import RunSummary

_CSS = """
body { font-family: system-ui, -apple-system, Segoe UI, Roboto, sans-serif; margin: 2em;
       color: #222; max-width: 1100px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; } h3 { font-size: 1em; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: right; vertical-align: top; }
th { background: #f2f2f2; } td.text { text-align: left; }
figure { margin: 1em 0 2em 0; } figcaption { font-weight: 600; margin-bottom: 0.4em; }
figure img, figure svg { max-width: 100%; height: auto; }
.bad { color: #b00020; font-weight: 600; } .note { color: #666; font-size: 0.85em; }
"""


@dataclass(frozen=True)
class EmbeddedFigure:
    caption: str
    markup: str  # <img ...> or <svg ...>
    link: str | None = None  # relative file name of the written figure


def png_markup(data: bytes, alt: str) -> str:
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="{uri}">'


def svg_markup(svg_text: str) -> str:
    """The ``<svg>`` element of an SVG document (XML prolog and DOCTYPE dropped)."""
    start = svg_text.find("<svg")
    if start < 0:
        raise ValueError("not an SVG document")
    return re.sub(r"\s+$", "", svg_text[start:])


def _fmt(x: float, digits: int = 3) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"


def _coverage(h: float, total: float) -> str:
    if math.isnan(h):
        return "—"
    pct = f" ({100 * h / total:.1f}%)" if total > 0 else ""
    return f"{h:.4f}{pct}"


def _violations(r: RunSummary) -> str:
    """The violating samples of the true path, with the worst distance past a boundary."""
    cell = str(r.violations)
    if r.violations and not math.isnan(r.violation_worst_m):
        cell += f" (worst {r.violation_worst_m:.2f} m)"
    return cell


def _settings_cell(settings: dict[str, str]) -> str:
    """Plain ``key = value`` lines; JSON-object values fold into a <details> block."""
    plain, nested = [], []
    for key, value in sorted(settings.items()):
        try:
            parsed = json.loads(value)
        except ValueError:
            parsed = None
        if isinstance(parsed, dict):
            pretty = json.dumps(parsed, indent=1, sort_keys=True)
            nested.append(
                f"<details><summary>{html.escape(key)}</summary>"
                f'<pre style="text-align:left">{html.escape(pretty)}</pre></details>'
            )
        else:
            plain.append(f"{html.escape(key)} = {html.escape(value)}")
    return "<br>".join(plain) + "".join(nested)


def summary_table(rows: Sequence[RunSummary]) -> str:
    head = (
        "<tr><th>mission</th><th>planner</th><th>settings</th><th>status</th><th>steps</th>"
        "<th>H(T/4)</th><th>H(T/2)</th><th>H(T)</th>"
        "<th>solve median (ms)</th><th>solve p95 (ms)</th><th>solve max (ms)</th>"
        "<th>solver failures</th><th>limit fallbacks</th>"
        "<th>flown outside area / in no-fly (worst)</th><th>wall time (s)</th></tr>"
    )
    body = []
    for r in rows:
        settings = _settings_cell(r.settings)
        status = html.escape(r.status)
        if r.status != "completed":
            status = f'<span class="bad">{status}</span><br>{html.escape(r.stop_reason)}'
        cells = [
            f'<td class="text">{html.escape(r.mission)}</td>',
            f'<td class="text">{html.escape(r.planner)}</td>',
            f'<td class="text">{settings or "—"}</td>',
            f'<td class="text">{status}</td>',
            f"<td>{r.steps} of {r.planned_steps}</td>",
            *(
                f"<td>{_coverage(r.coverage_at[k], r.coverage_total)}</td>"
                for k in ("T/4", "T/2", "T")
            ),  # fmt: skip
            f"<td>{_fmt(r.solve_ms_median)}</td>",
            f"<td>{_fmt(r.solve_ms_p95)}</td>",
            f"<td>{_fmt(r.solve_ms_max)}</td>",
            f"<td{' class=bad' if r.solver_failures else ''}>{r.solver_failures}</td>",
            f"<td{' class=bad' if r.limit_fallbacks else ''}>"
            f"{'—' if r.limit_fallbacks is None else r.limit_fallbacks}</td>",
            f"<td{' class=bad' if r.violations else ''}>{_violations(r)}</td>",
            f"<td>{_fmt(r.wall_s)}</td>",
        ]
        body.append("<tr>" + "".join(cells) + "</tr>")
    return "<table>\n" + head + "\n" + "\n".join(body) + "\n</table>"


@dataclass(frozen=True)
class RunDetails:
    """Per-run facts shown below the figures: where it came from and how to reproduce it."""

    label: str
    source: str
    mission_text: str
    versions: dict[str, str]
    events: list[tuple[float, str, str]]  # (t, level, message), warnings and errors


_MAX_EVENTS = 200


def _details_section(d: RunDetails) -> str:
    versions = ", ".join(f"{html.escape(k)} {html.escape(v)}" for k, v in d.versions.items())
    parts = [
        f"<h3>{html.escape(d.label)}</h3>",
        f'<p class="note">log: {html.escape(d.source)}<br>versions: {versions or "—"}</p>',
    ]
    if d.events:
        shown = d.events[:_MAX_EVENTS]
        rows = "".join(
            f'<tr><td>{t:.2f}</td><td class="text">{html.escape(level)}</td>'
            f'<td class="text">{html.escape(message)}</td></tr>'
            for t, level, message in shown
        )
        more = len(d.events) - len(shown)
        tail = f'<p class="note">… and {more} more in the log</p>' if more > 0 else ""
        parts.append(
            f"<details><summary>{len(d.events)} warning/error event(s)</summary><table>"
            f"<tr><th>t (s)</th><th>level</th><th>message</th></tr>{rows}</table>{tail}"
            "</details>"
        )
    parts.append(
        "<details><summary>mission file (as run)</summary>"
        f"<pre>{html.escape(d.mission_text)}</pre></details>"
    )
    return "\n".join(parts)


def render(
    title: str,
    rows: Sequence[RunSummary],
    figures: Sequence[EmbeddedFigure],
    sources: Sequence[str],
    details: Sequence[RunDetails] = (),
    links: Sequence[tuple[str, str]] = (),
) -> str:
    """The report page; ``links`` are (text, file) of pages beside it (the map pages)."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        '<p class="note">Built only from the run logs: '
        + ", ".join(html.escape(s) for s in sources)
        + ". H is the coverage metric (2.20): map mass inside the union of footprints; "
        "T is the mission duration.</p>",
        "<h2>Summary</h2>",
        summary_table(rows),
        *([("<p>" + " · ".join(f'<a href="{html.escape(f)}">{html.escape(t)}</a>'
                              for t, f in links) + "</p>")] if links else []),
        "<h2>Figures</h2>",
    ]
    for f in figures:
        link = f' <a href="{html.escape(f.link)}">(file)</a>' if f.link else ""
        parts.append(
            f"<figure><figcaption>{html.escape(f.caption)}{link}</figcaption>{f.markup}</figure>"
        )
    if details:
        parts.append("<h2>Runs</h2>")
        parts.extend(_details_section(d) for d in details)
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
