"""A run stopped by SIGINT, SIGTERM, an exception or a hard kill, and bad files."""

from __future__ import annotations

import io
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from uavmission.errors import InputError
from uavmission.recording import RunRecorder, read_run

from .synthetic import small_problem, write_synthetic_run

CHILD = textwrap.dedent(
    """
    import signal, sys, time
    import numpy as np
    sys.path.insert(0, {tests!r})
    from recording.synthetic import small_problem
    from uavmission.recording import RunRecorder, sigterm_as_exception

    # Like the CLI: Ctrl-C raises KeyboardInterrupt even if the parent ignored SIGINT.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    problem = small_problem()
    with sigterm_as_exception(), RunRecorder(
        {path!r}, mission_text="m", mission_name="child", metadata={{"planner": "mpc"}},
        problem=problem, origin=None,
    ) as rec:
        s = problem.start.copy()
        k = 0
        while True:  # a run that never ends by itself
            rec.log_step(0.1 * k, s, np.array([0.5, 0.2]), None, {{"coverage": 0.0}})
            s = s + np.array([0.05, 0.02, 0.0, 0.0])
            k += 1
            if k == 25:
                print("ready", flush=True)
            time.sleep(0.002)
    """
)


def _start_child(tmp_path: Path) -> tuple[subprocess.Popen[str], Path]:
    path = tmp_path / "run.mcap"
    tests = str(Path(__file__).resolve().parents[1])
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD.format(tests=tests, path=str(path))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.strip() == "ready", proc.stderr.read() if proc.stderr else ""
    return proc, path


@pytest.mark.parametrize(
    ("sig", "reason"),
    [(signal.SIGINT, "interrupted by SIGINT (Ctrl-C)"), (signal.SIGTERM, "terminated by SIGTERM")],
)
def test_signal_leaves_a_finalised_log(tmp_path: Path, sig: int, reason: str) -> None:
    proc, path = _start_child(tmp_path)
    proc.send_signal(sig)
    proc.communicate(timeout=30)
    assert proc.returncode != 0
    log = read_run(path)  # CRCs validated, footer present
    assert log.status == "interrupted" and log.stop_reason == reason
    last = log.events[-1]
    assert last.level == "error" and last.message == f"run stopped: {reason}"
    steps = int(log.end["steps"])
    assert steps >= 25 and len(log.trajectory) == steps
    # everything up to the stop is there, in order, one step every 0.1 s
    np.testing.assert_allclose(log.trajectory.t, 0.1 * np.arange(steps))
    np.testing.assert_allclose(log.trajectory.states[:, 0], 1.0 + 0.05 * np.arange(steps))
    with open(path, "rb") as fh:
        n = sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages())
    assert n == sum(log.message_counts().values())


def test_exception_in_the_loop_closes_with_the_reason(tmp_path: Path) -> None:
    problem = small_problem()
    path = tmp_path / "run.mcap"
    with (
        pytest.raises(RuntimeError, match="solver exploded"),
        RunRecorder(
            path,
            mission_text="m",
            mission_name="x",
            metadata={},
            problem=problem,
            origin=None,
        ) as rec,
    ):
        for k in range(5):
            rec.log_step(0.1 * k, problem.start, np.zeros(2), None, {})
        raise RuntimeError("solver exploded\nsecond line")
    log = read_run(path)
    assert log.status == "failed"
    assert log.events[-1].message == "run stopped: failed: RuntimeError: solver exploded"
    assert len(log.trajectory) == 5


def test_close_is_idempotent_and_later_logging_fails(tmp_path: Path) -> None:
    problem = small_problem()
    rec = RunRecorder(
        tmp_path / "run.mcap",
        mission_text="m",
        mission_name="x",
        metadata={},
        problem=problem,
        origin=None,
    )
    rec.log_step(0.0, problem.start, np.zeros(2), None, {})
    rec.close()
    rec.close("ignored")
    assert read_run(tmp_path).events[-1].message == "run stopped: completed"
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_event(0.1, "info", "late")


def test_remaining_of_another_grid_is_refused(tmp_path: Path) -> None:
    problem = small_problem()
    with RunRecorder(
        tmp_path / "run.mcap", mission_text="m", mission_name="x", metadata={},
        problem=problem, origin=None,
    ) as rec:  # fmt: skip
        with pytest.raises(ValueError, match=r"metric grid \(36, 40\)"):
            rec.log_remaining(0.5, np.zeros((40, 36)))
        rec.log_remaining(1.0, np.zeros((36, 40)))
    assert len(read_run(tmp_path).remaining) == 1


def test_hard_kill_leaves_partial_file_with_clear_error(tmp_path: Path) -> None:
    (tmp_path / "run.mcap").write_bytes(b"an older run's log")  # must not survive
    proc, path = _start_child(tmp_path)
    proc.kill()
    proc.communicate(timeout=30)
    assert not path.exists() and path.with_name("run.mcap.partial").exists()
    with pytest.raises(InputError, match="never finalised"):
        read_run(tmp_path)
    # what was flushed (every second of simulation time) can still be read
    log = read_run(tmp_path, salvage=True)
    assert log.status == "salvaged" and log.path.name == "run.mcap.partial"
    steps = len(log.trajectory)
    assert steps >= 20  # "ready" came after 25 steps, flushed at least up to t = 2 s
    np.testing.assert_allclose(log.trajectory.t, 0.1 * np.arange(steps))


# ---------------------------------------------------------------------- bad files
@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    return write_synthetic_run(tmp_path_factory.mktemp("good"), steps=30).path.read_bytes()


def _one_line(exc: InputError, path: Path) -> str:
    assert len(exc.problems) == 1
    text = str(exc)
    assert "\n" not in text and text.startswith(str(path))
    return text


def test_truncated_file(tmp_path: Path, good_bytes: bytes) -> None:
    for cut in (len(good_bytes) // 2, len(good_bytes) - 5, 20):
        bad = tmp_path / f"cut{cut}.mcap"
        bad.write_bytes(good_bytes[:cut])
        with pytest.raises(InputError) as info:
            read_run(bad)
        assert "truncated" in _one_line(info.value, bad)


def test_salvage_reads_a_truncated_file_up_to_the_damage(tmp_path: Path, good_bytes) -> None:
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(good_bytes[: len(good_bytes) * 2 // 3])
    log = read_run(bad, salvage=True)
    assert log.status == "salvaged" and "ends early" in log.stop_reason
    steps = len(log.trajectory)
    assert 0 < steps < 30
    np.testing.assert_allclose(log.trajectory.t, 0.1 * np.arange(steps))


def test_corrupted_chunk_fails_crc(tmp_path: Path, good_bytes: bytes) -> None:
    data = bytearray(good_bytes)
    summary = make_reader(io.BytesIO(good_bytes)).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[1]
    # flip a byte in the middle of the compressed records of one chunk
    pos = chunk.chunk_start_offset + chunk.chunk_length - chunk.compressed_size // 2
    data[pos] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError) as info:
        read_run(bad)
    assert "corrupt" in _one_line(info.value, bad)


def test_foreign_files(tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("hello, not an mcap\n")
    with pytest.raises(InputError) as info:
        read_run(text)
    assert "not an MCAP file" in _one_line(info.value, text)

    other = tmp_path / "other.mcap"
    with open(other, "wb") as fh:
        w = Writer(fh, use_summary_offsets=False)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    with pytest.raises(InputError) as info:
        read_run(other)
    assert "not a uavmission run log" in _one_line(info.value, other)

    empty = tmp_path / "empty_dir"
    empty.mkdir()
    with pytest.raises(InputError, match="no run.mcap"):
        read_run(empty)
    with pytest.raises(InputError, match="no such"):
        read_run(tmp_path / "missing")


def test_mission_bytes_are_kept_exactly(tmp_path: Path) -> None:
    raw = b"\xef\xbb\xbfname: crlf\r\nmap: {}\r\n"
    with RunRecorder(
        tmp_path / "run.mcap", mission_text=raw, mission_name="x", metadata={},
        problem=small_problem(), origin=None,
    ):  # fmt: skip
        pass
    log = read_run(tmp_path)
    assert log.mission_bytes == raw and log.mission_text == raw.decode("utf-8")


def test_our_metadata_with_a_broken_problem_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "fake.mcap"
    with open(bad, "wb") as fh:
        w = Writer(fh, use_summary_offsets=False)
        w.start(library="uavmission 0 (log format 1)")  # ours in every way but the problem
        w.add_metadata("uavmission.run", {"mission_name": "fake", "format_version": "1"})
        w.add_attachment(0, 0, "problem.json", "application/json", b'{"radius": 1}')
        w.finish()
    with pytest.raises(InputError) as info:
        read_run(bad)
    assert "problem.json lacks mixture" in _one_line(info.value, bad)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_the_writer_waits_for_the_record(tmp_path: Path, sig: int) -> None:
    """A signal arriving while a step is being written (here: inside the writer, at the
    step's first message) is delivered only once the step is complete: the log holds
    whole steps, and RunRecorder.steps says how many."""
    from uavmission.recording.recorder import Terminated, sigterm_as_exception

    problem = small_problem()
    expected = KeyboardInterrupt if sig == signal.SIGINT else Terminated
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    rec = None
    try:
        with (
            sigterm_as_exception(),
            pytest.raises(expected),
            RunRecorder(
                tmp_path / "run.mcap", mission_text="m", mission_name="x", metadata={},
                problem=problem, origin=None,
            ) as rec,
        ):  # fmt: skip
            real_add = rec._writer.add_message

            def add_with_signal(channel_id, log_time, data, publish_time, sequence=0):
                if log_time == 500_000_000:  # step 5, its first message (/tf)
                    signal.raise_signal(sig)  # as if Ctrl-C came now
                real_add(channel_id, log_time, data, publish_time, sequence)

            rec._writer.add_message = add_with_signal
            for k in range(100):
                rec.log_step(0.1 * k, problem.start, np.zeros(2), None, {"k": k})
    finally:
        signal.signal(signal.SIGINT, previous)
    log = read_run(tmp_path)
    assert [row["k"] for row in log.metrics] == list(range(6))  # step 5 complete, no more
    assert rec is not None and rec.steps == 6
    assert log.message_counts()["/tf"] == log.message_counts()["/plan/horizon"] == 6
    assert log.status == "interrupted"
