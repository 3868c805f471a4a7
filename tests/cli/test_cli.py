"""The command line as a whole: error types and exit codes, choice options, completion."""

from __future__ import annotations

import errno
import os
import re
import sys
import typing
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from uavmission.cli import app
from uavmission.cli import choices as cli_choices
from uavmission.cli._common import guarded
from uavmission.errors import InputError, OutputError, Problem, RunError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from recording.synthetic import write_synthetic_run  # noqa: E402


def _registries() -> dict[str, tuple[str, ...]]:
    """Every choice's allowed values, read from the module that defines them."""
    from uavmission.api.plan import MODES
    from uavmission.api.report import FORMATS
    from uavmission.api.simulate import COMMANDS, GPS, HEIGHT, PLANTS, TURBULENCE
    from uavmission.exporters import EXPORTERS, EndAction, Firmware
    from uavmission.planners import PLANNER_KINDS

    return {
        "MODES": tuple(MODES),
        "PLANNER_KINDS": tuple(PLANNER_KINDS),
        "PLANTS": tuple(PLANTS),
        "COMMANDS": tuple(COMMANDS),
        "GPS": tuple(GPS),
        "HEIGHT": tuple(HEIGHT),
        "TURBULENCE": tuple(TURBULENCE),
        "EXPORT_FORMATS": tuple(EXPORTERS),
        "END_ACTIONS": typing.get_args(EndAction),
        "FIRMWARES": typing.get_args(Firmware),
        "REPORT_FORMATS": tuple(FORMATS),
    }


# (command, option, registry name, the command's other required arguments)
CHOICE_OPTIONS = [
    ("plan", "--mode", "MODES", ["m.yaml", "-o", "out"]),
    ("plan", "--planner", "PLANNER_KINDS", ["m.yaml", "-o", "out"]),
    ("simulate", "--plant", "PLANTS", ["m.yaml", "-o", "out"]),
    ("simulate", "--command", "COMMANDS", ["m.yaml", "-o", "out"]),
    ("simulate", "--gps", "GPS", ["m.yaml", "-o", "out"]),
    ("simulate", "--height", "HEIGHT", ["m.yaml", "-o", "out"]),
    ("simulate", "--turbulence", "TURBULENCE", ["m.yaml", "-o", "out"]),
    ("export-waypoints", "--format", "EXPORT_FORMATS", ["run"]),
    ("export-waypoints", "--end", "END_ACTIONS", ["run"]),
    ("export-waypoints", "--firmware", "FIRMWARES", ["run"]),
    ("report", "--format", "REPORT_FORMATS", ["run", "-o", "out"]),
]


# ------------------------------------------------------------------ error types
def test_errors_refine_the_builtins_they_stand_for() -> None:
    problem = Problem("m.yaml", "must be > 0, got -1", "vehicle.max_speed", 3)
    with pytest.raises(ValueError, match=r"^m\.yaml:3: vehicle\.max_speed: must be > 0"):
        raise InputError(problem)
    with pytest.raises(RuntimeError, match="solver exploded"):
        raise RunError("solver exploded")
    with pytest.raises(RunError, match=r"^cannot write out/run\.mcap: No space left on device$"):
        raise OutputError("out/run.mcap", "No space left on device")
    assert InputError([problem, problem]).problems == [problem, problem]


def test_output_error_names_the_file_of_an_os_error() -> None:
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # a failed write() names no file
    assert str(OutputError.from_os_error(full, "run/summary.json")) == (
        f"cannot write run/summary.json: {os.strerror(errno.ENOSPC)}")
    assert str(OutputError.from_os_error(full)) == (
        f"cannot write the output: {os.strerror(errno.ENOSPC)}")
    ro = OSError(errno.EROFS, os.strerror(errno.EROFS), "run/trajectory.csv")
    assert OutputError.from_os_error(ro, "ignored").path == "run/trajectory.csv"
    # a failed rename names both files: the destination is the one the user chose
    moved = OSError(errno.EACCES, os.strerror(errno.EACCES), "run/.x.tmp", None, "run/x")
    assert OutputError.from_os_error(moved).path == "run/x"


@pytest.mark.parametrize(
    ("raised", "code", "line"),
    [
        (InputError(Problem("m.yaml", "bad", "a.b")), 2, "error: m.yaml: a.b: bad"),
        (RunError("solver exploded"), 1, "error: solver exploded"),
        (OutputError("out", "Read-only file system"), 3,
         "error: cannot write out: Read-only file system"),
        (OSError(errno.ENOSPC, "No space left on device", "out/run.mcap"), 3,
         "error: cannot write out/run.mcap: No space left on device"),
        (PermissionError(errno.EACCES, "Permission denied", "out"), 3,
         "error: cannot write out: Permission denied"),
    ],
)
def test_guarded_maps_each_error_to_its_exit_code_and_one_line(
    raised: Exception, code: int, line: str
) -> None:
    def boom() -> None:
        raise raised

    demo = typer.Typer()

    @demo.command()
    def go() -> None:
        guarded(boom)

    result = CliRunner().invoke(demo, [])
    assert result.exit_code == code
    assert result.stderr.splitlines() == [line]


def test_an_output_folder_that_cannot_be_created_exits_3_naming_it(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "run", steps=5).path.parent
    blocked = tmp_path / "file" / "report"  # its parent is a file: mkdir fails (ENOTDIR)
    (tmp_path / "file").write_text("in the way")
    result = CliRunner().invoke(app, ["report", str(run), "-o", str(blocked)])
    assert result.exit_code == 3, result.output
    assert result.stderr.splitlines() == [
        f"error: cannot write {blocked}: {os.strerror(errno.ENOTDIR)}"]


# ------------------------------------------------------------------ choices
def test_the_choices_are_the_registries() -> None:
    """cli/choices.py copies the registries (importing them would slow every start):
    the copies must be exactly the registries, in their order."""
    for name, values in _registries().items():
        assert getattr(cli_choices, name) == values, name


@pytest.mark.parametrize(("command", "option", "registry", "rest"), CHOICE_OPTIONS)
def test_help_lists_the_allowed_values(command, option, registry, rest) -> None:
    allowed = _registries()[registry]
    result = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0
    [line] = [ln for ln in result.stdout.splitlines() if f" {option} " in ln]
    # <a|b|c> for one value, <list[a|b|c]> for a repeatable option
    assert re.search(r"[<\[]" + re.escape("|".join(allowed)) + r"[>\]]", line), line
    assert "<str>" not in line


@pytest.mark.parametrize(("command", "option", "registry", "rest"), CHOICE_OPTIONS)
def test_a_wrong_choice_is_one_line_and_exit_2(command, option, registry, rest, tmp_path,
                                               monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    allowed = _registries()[registry]
    result = CliRunner().invoke(app, [command, *rest, option, "nope"], prog_name="uavmission")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.splitlines() == [
        f"error: command line: {option}: 'nope' is not one of "
        f"{', '.join(repr(v) for v in allowed)} (see 'uavmission {command} --help')"]
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan", "m.yaml", "-o", "out", "--bogus"], "No such option: --bogus"),
        (["plan", "m.yaml"], "Missing option '-o' / '--output'"),
        (["plan", "m.yaml", "-o", "out", "--horizon", "abc"], "--horizon: "),
        (["frobnicate"], "No such command 'frobnicate'"),
    ],
)
def test_other_usage_errors_are_one_line_and_exit_2(args, message) -> None:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    [line] = result.stderr.splitlines()
    assert line.startswith("error: command line: ") and message in line


# ------------------------------------------------------------------ completion
@pytest.fixture
def bash_shell(monkeypatch: pytest.MonkeyPatch) -> None:
    """typer detects the user's shell from the parent processes (shellingham) and ignores a
    shell named after the flag; a test cannot rely on what runs it, so the shell is bash."""
    import typer._completion_shared
    import typer.completion

    monkeypatch.setattr(typer.completion, "_get_shell_name", lambda: "bash")
    monkeypatch.setattr(typer._completion_shared, "_get_shell_name", lambda: "bash")


def test_show_completion_prints_a_bash_script(bash_shell: None) -> None:
    result = CliRunner().invoke(app, ["--show-completion", "bash"], prog_name="uavmission")
    assert result.exit_code == 0, result.output
    assert "_UAVMISSION_COMPLETE=complete_bash" in result.stdout
    assert "complete -o default -F _uavmission_completion uavmission" in result.stdout


def test_install_completion_writes_the_script_and_sources_it(tmp_path: Path,
                                                           bash_shell: None) -> None:
    result = CliRunner().invoke(app, ["--install-completion", "bash"], prog_name="uavmission",
                                env={"HOME": str(tmp_path)})
    assert result.exit_code == 0, result.output
    script = tmp_path / ".bash_completions" / "uavmission.sh"
    assert "_uavmission_completion" in script.read_text()
    assert str(script) in (tmp_path / ".bashrc").read_text()


def test_completion_offers_a_choice_option_s_values() -> None:
    """What the shell gets when the user presses TAB after ``simulate --plant``."""
    from uavmission.api.simulate import PLANTS

    env = {"_UAVMISSION_COMPLETE": "complete_bash",
           "COMP_WORDS": "uavmission simulate --plant ", "COMP_CWORD": "3"}
    result = CliRunner().invoke(app, [], prog_name="uavmission", env=env)
    assert result.exit_code == 0
    assert result.stdout.split() == list(PLANTS)
