"""From the cells' summaries to ``results.csv`` and ``summary.md``.

One row per cell: the cell's folder, status, error and wall time, its settings (mission,
planner or seed, every grid key), then every figure of its ``summary.json`` flattened
with dots (``solve_time_ms.median``, ``coverage_at.T/2``).  What a summary only echoes
(the planner configuration, file paths, package versions) is left out; a figure whose
name collides with a setting is prefixed ``summary.``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from uavmission.sweep.stats import LEVEL, MeanCI, mean_ci, paired_ci

FRONT = ("cell", "status", "error", "cell_wall_s", "cell_cpu_s", "worker_peak_rss_mb")
# Keys of summary.json that echo inputs or name files rather than measure the run.
SKIPPED = ("files", "versions", "mission_file", "settings.planner", "simulation", "target",
           "coverage_at_t")
# Figures summary.md tabulates when the cells have them, in this order.
HEADLINE = (
    "coverage_final", "coverage_mean", "coverage_at.T/2", "truth_in_region_fraction",
    "in_view_fraction", "first_detection_s", "solve_time_ms.median", "solve_time_ms.p95",
    "solver_failures", "cell_wall_s",
)
REPLICATION = ("seed", "start")  # settings a group averages over (and pairs on)

Row = dict[str, Any]


def flatten(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A summary as flat columns: ``{"a": {"b": 1}}`` → ``{"a.b": 1}``.

    Parameters
    ----------
    summary : Mapping
        A run's summary (nested).
    prefix : str
        The column prefix of this level (empty at the top).

    Returns
    -------
    dict
        Dotted column → value; lists become JSON text, skipped keys are dropped.
    """
    out: dict[str, Any] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if name in SKIPPED:
            continue
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, list | tuple):
            out[name] = json.dumps(value)
        else:
            out[name] = value
    return out


def cell_row(settings: Mapping[str, Any], cell: Mapping[str, Any],
             summary: Mapping[str, Any] | None) -> Row:
    """The results.csv row of one cell.

    Parameters
    ----------
    settings
        The cell's settings (``CellSpec.settings()``).
    cell
        Its ``cell.json`` record (name, status, error, wall_s, peak_rss_mb), or the
        driver's record for a cell that has none.
    summary
        Its ``summary.json``, None when the cell wrote none.

    Returns
    -------
    dict
        Column → value (lists as JSON text).
    """
    row: Row = {
        "cell": cell.get("cell"),
        "status": cell.get("status"),
        "error": cell.get("error"),
        "cell_wall_s": cell.get("wall_s"),
        "cell_cpu_s": cell.get("cpu_s"),
        "worker_peak_rss_mb": cell.get("peak_rss_mb"),
    }
    for key, value in settings.items():
        row[key] = json.dumps(value) if isinstance(value, list | tuple) else value
    for key, value in flatten(summary or {}).items():
        row[f"summary.{key}" if key in row else key] = value
    return row


def columns(rows: Iterable[Row]) -> list[str]:
    """Every column of ``rows`` in first-seen order.

    Parameters
    ----------
    rows : iterable of dict
        Results rows.

    Returns
    -------
    list of str
        The column names.
    """
    seen: dict[str, None] = {}
    for row in rows:
        for key in row:
            seen.setdefault(key, None)
    return list(seen)


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def csv_text(rows: Sequence[Row]) -> str:
    """results.csv's text (None and nan as empty fields, booleans as true/false).

    Parameters
    ----------
    rows : sequence of dict
        Results rows.

    Returns
    -------
    str
        The CSV text with a header of every column.
    """
    cols = columns(rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    for row in rows:
        writer.writerow([_cell_text(row.get(c)) for c in cols])
    return buf.getvalue()


def parse_field(text: str) -> Any:
    """A results.csv field back as a value.

    Parameters
    ----------
    text : str
        The field.

    Returns
    -------
    object
        None for "", float for a number, bool for true/false, else the text.
    """
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def read_csv(text: str) -> list[Row]:
    """Rows of a results.csv text, fields parsed with :func:`parse_field`.

    Parameters
    ----------
    text : str
        The CSV text.

    Returns
    -------
    list of dict
        One row per line after the header.
    """
    reader = csv.DictReader(io.StringIO(text))
    return [{k: parse_field(v) for k, v in row.items()} for row in reader]


def parquet_bytes(rows: Sequence[Row]) -> bytes | None:
    """results.parquet's bytes.

    Parameters
    ----------
    rows : sequence of dict
        Results rows.

    Returns
    -------
    bytes or None
        The Parquet file; None when pyarrow is not installed.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = columns(rows)
    data: dict[str, list[Any]] = {}
    for c in cols:
        values = [row.get(c) for row in rows]
        present = [v for v in values if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            data[c] = values
        elif present and all(isinstance(v, int | float) and not isinstance(v, bool)
                             for v in present):
            data[c] = [None if v is None else float(v) for v in values]
        else:
            data[c] = [None if v is None else _cell_text(v) for v in values]
    buf = io.BytesIO()
    pq.write_table(pa.table(data), buf)
    return buf.getvalue()


# ----------------------------------------------------------------------------- summary.md
@dataclass(frozen=True)
class Study:
    """What summary.md needs to know about the sweep besides the rows.

    Parameters
    ----------
    name : str
        The sweep's name.
    command : str
        ``plan`` or ``simulate``.
    setting_keys : list of str
        Mission, planner or seed, the grid keys — in column order.
    levels : dict
        Setting → its values in the sweep file's order.
    """

    name: str
    command: str
    setting_keys: list[str]  # mission, planner|seed, grid keys — in column order
    levels: dict[str, list[Any]]  # setting → its values in the sweep file's order


def headline(rows: Sequence[Row]) -> list[str]:
    """The headline figures some completed cell has.

    Parameters
    ----------
    rows : sequence of dict
        Results rows.

    Returns
    -------
    list of str
        Columns of ``HEADLINE``, in its order.
    """
    done = [r for r in rows if r.get("status") == "completed"]
    return [m for m in HEADLINE if any(_finite(r.get(m)) for r in done)]


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    return float(v) if _finite(v) else None


def _fmt(ci: MeanCI) -> str:
    if ci.n == 0:
        return "—"
    if ci.n == 1:
        return f"{ci.mean:.4g}"
    return f"{ci.mean:.4g} [{ci.lo:.4g}, {ci.hi:.4g}]"


def group_keys(study: Study) -> list[str]:
    """Settings that define a group: all but the replications (seed, start).

    Parameters
    ----------
    study : Study
        The sweep's settings.

    Returns
    -------
    list of str
        The group's setting keys.
    """
    return [k for k in study.setting_keys if k not in REPLICATION]


def groups(rows: Sequence[Row], keys: Sequence[str]) -> dict[tuple[Any, ...], list[Row]]:
    """Completed rows by their values of ``keys`` (first-seen order).

    Parameters
    ----------
    rows : sequence of dict
        Results rows.
    keys : sequence of str
        The settings that define a group.

    Returns
    -------
    dict
        Tuple of the ``keys`` values → the group's completed rows.
    """
    out: dict[tuple[Any, ...], list[Row]] = {}
    for row in rows:
        if row.get("status") == "completed":
            out.setdefault(tuple(row.get(k) for k in keys), []).append(row)
    return out


def comparisons(study: Study) -> list[tuple[str, Any, Any]]:
    """Each level of every setting with ≥ 2 levels (not a replication) against the first.

    Parameters
    ----------
    study : Study
        The sweep's settings.

    Returns
    -------
    list of tuple
        (setting, level, reference level).
    """
    out = []
    for key in group_keys(study):
        levels = study.levels.get(key, [])
        if key != "mission" and len(levels) >= 2:
            out += [(key, level, levels[0]) for level in levels[1:]]
    return out


def paired(rows: Sequence[Row], study: Study, key: str, level: Any, reference: Any,
           metric: str) -> dict[tuple[Any, ...], MeanCI]:
    """Per group (without ``key``), the paired t interval of ``metric`` at ``level``
    minus at ``reference``, pairs matched on every other setting (start and seed too).

    Parameters
    ----------
    rows : sequence of dict
        Results rows.
    study : Study
        The sweep's settings.
    key : str
        The setting compared.
    level, reference : object
        Its two levels (``level`` − ``reference``).
    metric : str
        The results column.

    Returns
    -------
    dict
        Group (the values of the other group keys) → :class:`MeanCI` of the differences.
    """
    others = [k for k in study.setting_keys if k != key]
    gkeys = [k for k in group_keys(study) if k != key]
    by_match: dict[tuple[Any, ...], dict[Any, Row]] = {}
    for row in rows:
        if row.get("status") == "completed":
            by_match.setdefault(tuple(row.get(k) for k in others), {})[row.get(key)] = row
    a: dict[tuple[Any, ...], list[float | None]] = {}
    b: dict[tuple[Any, ...], list[float | None]] = {}
    for match, at in by_match.items():
        if level in at and reference in at:
            g = tuple(match[others.index(k)] for k in gkeys)
            a.setdefault(g, []).append(_num(at[level].get(metric)))
            b.setdefault(g, []).append(_num(at[reference].get(metric)))
    return {g: paired_ci(a[g], b[g]) for g in a}


def _table(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return lines


def _show(v: Any) -> str:
    return "—" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))


def summary_markdown(rows: Sequence[Row], study: Study) -> str:
    """summary.md: counts, per-group means with 95 % t intervals, paired differences.

    Parameters
    ----------
    rows : sequence of dict
        Results rows.
    study : Study
        The sweep's settings.

    Returns
    -------
    str
        The Markdown text.
    """
    status = {s: sum(1 for r in rows if r.get("status") == s)
              for s in ("completed", "failed", "pending")}
    metrics = headline(rows)
    gkeys = group_keys(study)
    over = [k for k in REPLICATION if k in study.setting_keys]
    pct = f"{LEVEL:.0%}".replace("%", " %")
    out = [
        f"# Sweep `{study.name}` ({study.command})",
        "",
        f"{len(rows)} cells: {status['completed']} completed, {status['failed']} failed, "
        f"{status['pending']} not run.  Each entry is the mean over the completed cells of "
        f"a group{' (over ' + ' and '.join(over) + ')' if over else ''} with its {pct} "
        "confidence interval in brackets: Student t, mean ± t(0.975, n−1)·s/√n; a single "
        "cell shows its value alone.",
        "",
        "## Groups",
        "",
    ]
    grouped = groups(rows, gkeys)
    if not grouped or not metrics:
        out.append("No completed cells.")
    else:
        body = []
        for g, members in grouped.items():
            body.append([_show(v) for v in g] + [str(len(members))] +
                        [_fmt(mean_ci([_num(r.get(m)) for r in members])) for m in metrics])
        out += _table([*gkeys, "n", *metrics], body)
    failed = [r for r in rows if r.get("status") == "failed"]
    if failed:
        out += ["", "## Failed cells", ""]
        out += [f"- `{r.get('cell')}`: {r.get('error') or 'no error recorded'}" for r in failed]
    comps = comparisons(study)
    if comps and metrics:
        out += ["", "## Paired differences", ""]
        out.append("Each level of a setting against the first one listed, the cells paired "
                   "one to one on every other setting; the mean difference with its "
                   f"{pct} paired t interval.")
        for key, level, reference in comps:
            gk = [k for k in gkeys if k != key]
            per_metric = {m: paired(rows, study, key, level, reference, m) for m in metrics}
            gs = list(next(iter(per_metric.values())).keys())
            on = ", ".join(k for k in study.setting_keys if k != key)
            out += ["", f"### {key}: {_show(level)} − {_show(reference)} (paired on {on})", ""]
            if not gs:
                out.append("No completed pairs.")
                continue
            body = [[_show(v) for v in g] + [str(per_metric[metrics[0]][g].n)] +
                    [_fmt(per_metric[m][g]) for m in metrics] for g in gs]
            out += _table([*gk, "pairs", *(f"Δ {m}" for m in metrics)], body)
    return "\n".join(out) + "\n"
