"""The README's sample ``plan`` output is what the code prints for the README's first command.

The first fresh-machine command plans ``missions/coverage-example-4.yaml`` (300 MPC steps, a
few seconds); this test runs that exact command line and compares the summary table the
README shows with the one the CLI prints, row by row: every label and every coverage, count
and status figure must agree. Timing rows (solve time, wall time) are compared by label
only, and the rows naming the written files (their paths depend on where the run goes) are
left out of the README.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uavmission.cli import app

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
TIMING_LABELS = ("solve time", "wall time")
ROW = re.compile(r"^  (?P<label>\S.*?)  +(?P<value>\S.*)$")


def fenced_blocks(text: str, language: str) -> list[str]:
    """Bodies of the ```language fenced blocks of ``text``, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```$", text, flags=re.M | re.S)


def first_command_args() -> list[str]:
    """The arguments of the ``uavmission`` call in the README's first shell block."""
    first = fenced_blocks(README.read_text("utf-8"), "sh")[0].strip()
    command = first.split("&&")[-1].strip()
    words = shlex.split(command)
    assert words[0].endswith("/uavmission") and words[1] == "plan", command
    return words[1:]


def readme_sample_rows() -> list[tuple[str, str]]:
    text = README.read_text("utf-8")
    after = text[text.index("`plan` prints a summary") :]
    return table_rows(fenced_blocks(after, "text")[0])


def table_rows(text: str) -> list[tuple[str, str]]:
    rows = []
    for line in text.splitlines():
        match = ROW.match(line)
        assert match, f"not a summary row: {line!r}"
        rows.append((match["label"], match["value"]))
    return rows


def is_timing(label: str) -> bool:
    return label.startswith(TIMING_LABELS)


@pytest.fixture(scope="module")
def printed(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[tuple[str, str]], dict]:
    args = first_command_args()
    out = tmp_path_factory.mktemp("readme") / "x"
    args[args.index("-o") + 1] = str(out)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(REPO)  # the command names the mission relative to the checkout
        result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output + result.stderr
    summary = json.loads((out / "summary.json").read_text("utf-8"))
    return table_rows(result.stdout.rstrip("\n")), summary


def test_first_command_is_the_plan_of_coverage_example_4() -> None:
    args = first_command_args()
    assert args[:2] == ["plan", "missions/coverage-example-4.yaml"]
    assert (REPO / args[1]).is_file()


def test_readme_sample_is_what_plan_prints(printed) -> None:
    rows, summary = printed
    files = summary["files"]
    shown = [(label, value) for label, value in rows
             if not (label in files and value.endswith(str(files[label])))]
    expected = readme_sample_rows()
    assert [label for label, _ in expected] == [label for label, _ in shown]
    for (label, want), (_, got) in zip(expected, shown, strict=True):
        if not is_timing(label):
            assert got == want, f"README row {label!r}: shows {want!r}, plan prints {got!r}"


def test_readme_sample_figures_are_the_summary_json(printed) -> None:
    """The figures the README shows are the run's own, not only its terminal output."""
    _, summary = printed
    sample = dict(readme_sample_rows())
    at = summary["coverage_at"]
    for key in ("T/4", "T/2", "3T/4", "T"):
        [label] = [lbl for lbl in sample if lbl.startswith(f"coverage H({key} ")]
        assert float(sample[label]) == pytest.approx(at[key], abs=5e-5)
    assert float(sample["coverage mean over T"]) == pytest.approx(summary["coverage_mean"],
                                                                  abs=5e-5)
    assert sample["steps"] == f"{summary['steps']} of {summary['planned_steps']}"


def test_readme_library_snippet_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """The "Using the library" snippet runs as shown and its comments are true."""
    import numpy as np

    from uavmission.core.mixture import GaussianMixture

    text = README.read_text("utf-8")
    [snippet] = fenced_blocks(text[text.index("## Using the library") :], "python")[:1]
    monkeypatch.chdir(REPO)  # the snippet names the mission relative to the checkout
    scope: dict = {}
    exec(compile(snippet, "README.md", "exec"), scope)  # noqa: S102 - the README's own code
    assert isinstance(scope["mixture"], GaussianMixture)
    assert scope["mixture"].total_weight == pytest.approx(1.0)
    assert scope["x0"].shape == (4,)
    from uavmission.core.geometry import polygon_signed_area

    assert polygon_signed_area(np.asarray(scope["area"])) > 0  # counter-clockwise
