"""Command-line interface (typer). Thin: parse, call ``uavmission.api``, report.

This package is the only place that prints or chooses exit codes:
0 ok, 1 runtime failure, 2 bad input (a mission file or an argument), 3 the output
could not be written (see :mod:`uavmission.errors`), 130 interrupted.  Shell completion:
``uavmission --install-completion`` (or ``--show-completion SHELL`` to print the script).
"""

from __future__ import annotations

import os

# Every matrix here is small (N ≤ 40 stages); waking BLAS worker threads for each costs more
# than it saves and shows up in the MPC's p95. Set before numpy loads; the user's wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import typer  # noqa: E402

from uavmission import __version__  # noqa: E402
from uavmission.cli import export as _export  # noqa: E402
from uavmission.cli import mission as _mission  # noqa: E402
from uavmission.cli import plan as _plan  # noqa: E402
from uavmission.cli import report as _report  # noqa: E402
from uavmission.cli import simulate as _simulate  # noqa: E402
from uavmission.cli import sweep as _sweep  # noqa: E402
from uavmission.cli import validate as _validate  # noqa: E402
from uavmission.cli._common import OneLineErrors  # noqa: E402

app = typer.Typer(
    name="uavmission",
    help="Plan UAV surveillance missions with model-predictive control.",
    no_args_is_help=True,
    add_completion=True,
    cls=OneLineErrors,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"uavmission {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Show the version and exit."
    ),
) -> None:
    """Plan, simulate, export and report UAV surveillance missions."""


for _module in (_validate, _mission, _plan, _simulate, _export, _report, _sweep):
    _module.register(app)


def main() -> None:
    app()
