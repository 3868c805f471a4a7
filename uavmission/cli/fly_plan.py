"""The lines ``simulate --from-plan`` adds under the summary table: how much of the
planned coverage the flown mission file reached."""

from __future__ import annotations

from typing import Any


def _num(v: Any, fmt: str = ".4f") -> str:
    return "—" if v is None else format(float(v), fmt)


def format_from_plan(summary: dict[str, Any]) -> str:
    """The ``from_plan`` block of a summary as aligned lines (empty without one).

    Parameters
    ----------
    summary : dict
        summary.json's content.

    Returns
    -------
    str
    """
    fp = summary.get("from_plan")
    if not fp:
        return ""
    planned = fp.get("planned") or {}
    ratio = fp.get("ratio") or {}
    done = fp.get("completed_s")
    rows = [
        ("mission file", fp["file"]),
        ("waypoints reached", f"{fp['reached']} of {fp['waypoints']}"
         + ("" if done is None else f" (all by {done:.1f} s)")),
        ("planned H(T) / mean coverage", f"{_num(planned.get('coverage_final'))} / "
                                         f"{_num(planned.get('coverage_mean'))}"
         + ("" if planned else "  (unknown: give --plan-run DIR)")),
        ("flown / planned H(T)", _num(ratio.get("coverage_final"), ".3f")),
        ("flown / planned mean coverage", _num(ratio.get("coverage_mean"), ".3f")),
    ]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)
