"""The run folder writer: one run per folder, locked, moved into place at the end."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from uavmission.errors import InputError, OutputError, RunError
from uavmission.recording import read_run
from uavmission.util.run_folder import (
    RunFolder,
    is_run_folder,
    leftover_runs,
    refuse_run_files,
)

REPO = Path(__file__).resolve().parents[2]
SUMMARY = {"mission": "m", "steps": 3, "planned_steps": 3, "files": {}}
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> content)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _write_run(run: RunFolder, label: str) -> None:
    run.write_text("summary.json", json.dumps({**SUMMARY, "mission": label}))
    run.write_text("trajectory.csv", f"t,x,y\n0.0,{label},0\n")
    run.write_text("mission.yaml", f"name: {label}\n")


def _previous_run(outdir: Path) -> dict[str, bytes]:
    with RunFolder(outdir) as run:
        _write_run(run, "old")
    (outdir / "report").mkdir()
    (outdir / "report" / "index.html").write_text("<html>old report</html>")
    (outdir / "mission.plan").write_text('{"old": "export"}')
    return _tree(outdir)


def _child(code: str) -> subprocess.Popen[str]:
    """A Python process running ``code`` with this tree's package; its stdout is a pipe."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _siblings(outdir: Path) -> list[str]:
    return sorted(p.name for p in outdir.parent.iterdir() if p.name != outdir.name)


def test_a_run_is_written_aside_and_moved_into_place(tmp_path):
    outdir = tmp_path / "runs" / "ex1"  # parents are created
    with RunFolder(outdir) as run:
        assert run.path.parent == outdir.parent and run.path.name.startswith(
            f".ex1.run-{os.getpid()}-")
        assert not outdir.exists()  # nothing in place until the run closes
        _write_run(run, "new")
        assert (outdir.parent / ".ex1.lock").read_text().strip() == str(os.getpid())
    assert sorted(_tree(outdir)) == ["mission.yaml", "summary.json", "trajectory.csv"]
    assert is_run_folder(outdir)
    assert _siblings(outdir) == []  # no temporary folder, no lock file left
    assert oct(outdir.stat().st_mode & 0o777) == oct(0o777 & ~_umask())
    assert run.close() == outdir.resolve()  # idempotent


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_rerun_replaces_the_whole_folder_report_and_exports_included(tmp_path):
    outdir = tmp_path / "ex1"
    before = _previous_run(outdir)
    assert "report/index.html" in before and "mission.plan" in before
    with RunFolder(outdir) as run:
        _write_run(run, "new")
    after = _tree(outdir)
    assert sorted(after) == ["mission.yaml", "summary.json", "trajectory.csv"]
    assert json.loads(after["summary.json"])["mission"] == "new"
    assert _siblings(outdir) == []  # the previous run, moved aside, is removed


@pytest.mark.parametrize("stop", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_or_failed_run_still_replaces_the_folder(tmp_path, stop):
    outdir = tmp_path / "ex1"
    _previous_run(outdir)
    with pytest.raises(stop), RunFolder(outdir) as run:
        run.write_text("trajectory.csv", "t,x,y\n0.0,partial,0\n")
        raise stop()
    assert _tree(outdir) == {"trajectory.csv": b"t,x,y\n0.0,partial,0\n"}


def test_bad_input_discards_the_new_folder_and_keeps_the_previous_run(tmp_path):
    outdir = tmp_path / "ex1"
    before = _previous_run(outdir)
    with pytest.raises(InputError), RunFolder(outdir) as run:
        run.write_text("trajectory.csv", "half")
        raise InputError([])
    assert _tree(outdir) == before and _siblings(outdir) == []


def test_a_second_run_into_the_same_folder_is_refused_naming_the_first(tmp_path):
    outdir = tmp_path / "ex1"
    child = _child(f"""
        import sys
        from uavmission.util.run_folder import RunFolder
        with RunFolder({str(outdir)!r}) as run:
            run.write_text("summary.json", {json.dumps(SUMMARY)!r})
            print("open", flush=True)
            sys.stdin.readline()  # hold the lock until told to finish
    """)
    try:
        assert child.stdout.readline().strip() == "open"
        with pytest.raises(InputError) as info:
            RunFolder(outdir).open()
        message = str(info.value)
        assert f"process {child.pid}" in message and str(outdir) in message
        assert "\n" not in message
    finally:
        child.communicate("\n", timeout=60)
    assert child.returncode == 0
    with RunFolder(outdir) as run:  # free again once the first run has closed
        _write_run(run, "second")
    assert json.loads((outdir / "summary.json").read_text())["mission"] == "second"


def test_a_killed_run_leaves_the_previous_run_and_its_temporary_folder(tmp_path):
    outdir = tmp_path / "ex1"
    before = _previous_run(outdir)
    child = _child(f"""
        import time
        from uavmission.util.run_folder import RunFolder
        run = RunFolder({str(outdir)!r})
        run.open()
        run.write_text("mission.yaml", "name: new\\n")
        run.write_bytes("run.mcap.partial", {MCAP_MAGIC!r} + b"flushed chunks")
        print(run.path, flush=True)
        time.sleep(600)
    """)
    temp = Path(child.stdout.readline().strip())
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=60)
    assert child.returncode == -signal.SIGKILL
    assert _tree(outdir) == before  # the previous run, untouched
    assert temp.name.startswith(f".ex1.run-{child.pid}-")
    assert _tree(temp) == {"mission.yaml": b"name: new\n",
                           "run.mcap.partial": MCAP_MAGIC + b"flushed chunks"}
    assert is_run_folder(temp)  # what report --salvage reads
    assert leftover_runs(outdir) == [temp]
    with RunFolder(outdir) as run:  # the kernel released the dead writer's lock
        _write_run(run, "after")
    assert json.loads((outdir / "summary.json").read_text())["mission"] == "after"


def test_a_killed_recording_run_can_be_salvaged_from_its_temporary_folder(tmp_path):
    outdir = tmp_path / "ex1"
    child = _child(f"""
        import sys, time
        import numpy as np
        sys.path.insert(0, {str(REPO / "tests")!r})
        from recording.synthetic import small_problem
        from uavmission.recording import RunRecorder
        from uavmission.util.run_folder import RunFolder
        problem = small_problem()
        run = RunFolder({str(outdir)!r})
        run.open()
        rec = RunRecorder(run.path / "run.mcap", mission_text="name: x\\n",
                          mission_name="killed", metadata={{}}, problem=problem,
                          origin=None, flush_period=0.5)
        for k in range(40):
            rec.log_step(0.1 * k, problem.start, np.zeros(2), None, {{"k": k}})
        print(run.path, flush=True)
        time.sleep(600)
    """)
    temp = Path(child.stdout.readline().strip())
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=60)
    assert not outdir.exists() and leftover_runs(outdir) == [temp]
    log = read_run(temp, salvage=True)  # what `uavmission report --salvage` does
    assert log.status == "salvaged"
    ks = [row["k"] for row in log.metrics]
    assert ks == list(range(len(ks))) and len(ks) >= 35  # flushed every 0.5 s of run time


def test_a_folder_that_is_not_a_run_is_refused_without_force(tmp_path):
    outdir = tmp_path / "photos"
    outdir.mkdir()
    (outdir / "holiday.jpg").write_bytes(b"\xff\xd8 not a run")
    (outdir / "summary.json").write_text('{"total": 3}')  # not our keys
    before = _tree(outdir)
    with pytest.raises(InputError, match="not a uavmission run folder.*--force"):
        RunFolder(outdir).open()
    assert _tree(outdir) == before and _siblings(outdir) == []
    with RunFolder(outdir, force=True) as run:
        _write_run(run, "forced")
    assert sorted(_tree(outdir)) == ["mission.yaml", "summary.json", "trajectory.csv"]
    assert _siblings(outdir) == []


def test_an_empty_folder_is_used_and_a_file_is_refused(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with RunFolder(empty) as run:
        _write_run(run, "new")
    assert is_run_folder(empty)
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    for force in (False, True):
        with pytest.raises(InputError, match="not a folder"):
            RunFolder(a_file, force=force).open()
    assert a_file.read_text() == "mine"


def test_the_current_folder_is_refused(tmp_path, monkeypatch):
    outdir = tmp_path / "ex1"
    before = _previous_run(outdir)
    (outdir / "sub").mkdir()
    for cwd in (outdir, outdir / "sub"):
        monkeypatch.chdir(cwd)
        with pytest.raises(InputError, match="current folder"):
            RunFolder(".", force=True).open()
    monkeypatch.chdir(tmp_path)
    assert _tree(outdir) == before


def test_run_folder_is_recognised_by_its_files(tmp_path):
    only_log = tmp_path / "log"
    only_log.mkdir()
    (only_log / "run.mcap").write_bytes(MCAP_MAGIC + b"...")
    fake_log = tmp_path / "fake"
    fake_log.mkdir()
    (fake_log / "run.mcap").write_bytes(b"not an mcap file")
    (fake_log / "mission.yaml").write_text("name: x\n")
    assert is_run_folder(only_log)
    assert not is_run_folder(fake_log)
    assert not is_run_folder(tmp_path / "missing")


@pytest.mark.parametrize("where", ["under a file", "in /proc"])
def test_a_folder_that_cannot_be_created_is_one_output_error(tmp_path, where):
    # Tests run as root here, so a chmod'ed folder would still be writable: use places
    # no one can create a folder in.
    if where == "under a file":
        (tmp_path / "plain").write_text("a file, not a folder")
        outdir = tmp_path / "plain" / "sub" / "run"
    else:
        outdir = Path("/proc/uavmission-no-such-dir/run")
    with pytest.raises(OutputError) as info:
        RunFolder(outdir).open()
    assert isinstance(info.value, RunError)
    message = str(info.value)
    assert message.startswith("cannot write ") and "\n" not in message
    assert str(info.value.path).startswith(str(outdir.parent.parent))


def test_a_full_disk_while_writing_is_one_output_error(tmp_path):
    outdir = tmp_path / "ex1"
    with (
        pytest.raises(OutputError, match="No space left on device") as info,
        RunFolder(outdir) as run,
    ):
        run.write_text("summary.json", json.dumps(SUMMARY))
        with open("/dev/full", "w") as full:  # the kernel's always-full device
            full.write("x" * 10_000)
            full.flush()
    assert isinstance(info.value.__cause__, OSError)
    assert str(info.value) == f"cannot write {outdir}: No space left on device"
    assert _tree(outdir) == {"summary.json": json.dumps(SUMMARY).encode()}


def test_refuse_run_files(tmp_path):
    run = tmp_path / "ex1"
    with RunFolder(run) as folder:
        _write_run(folder, "r")
    for name in ("trajectory.csv", "summary.json", "run.mcap", "mission.yaml"):
        with pytest.raises(InputError, match=f"own {name}"):
            refuse_run_files(run / name)
    link = tmp_path / "link"
    link.symlink_to(run)
    with pytest.raises(InputError, match="-o"):
        refuse_run_files(link / "trajectory.csv", option="-o")
    refuse_run_files(run / "mission.csv")  # an export beside the run's files
    refuse_run_files(run / "report" / "summary.json")  # inside report/, not the run's
    other = tmp_path / "plain"
    other.mkdir()
    refuse_run_files(other / "trajectory.csv")  # not a run folder
