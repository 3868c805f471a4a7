"""Figures and the HTML report, built from run logs (MCAP) only.

Extend the report with :func:`register_figure` (see :mod:`uavmission.report.figures`).
"""

from uavmission.report.figures import (
    BuiltFigure,
    FigureSpec,
    build_figures,
    figure,
    register_figure,
    registered_figures,
    unregister_figure,
)
from uavmission.report.summary import RunSummary, summarise

__all__ = [
    "BuiltFigure",
    "FigureSpec",
    "RunSummary",
    "build_figures",
    "figure",
    "register_figure",
    "registered_figures",
    "summarise",
    "unregister_figure",
]
