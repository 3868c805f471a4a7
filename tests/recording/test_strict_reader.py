"""The run-log reader is strict, seen from the command line: every bad file is exit 2 with one
line naming it, never a traceback and never silently accepted; ``--salvage`` reads a damaged
tail but not a file uavmission did not write.

Bad files are made from a good log: cut, appended to, or re-written record by record through
``mcap``'s own Writer with one thing changed (a rewrite with nothing changed is read as good,
so each refusal is down to that one change).
"""

from __future__ import annotations

import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from exporters.fixtures import ellipse_trajectory, mission, mission_yaml
from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from typer.testing import CliRunner

from uavmission.api.problem import coverage_problem
from uavmission.cli import app
from uavmission.recording import RunRecorder, read_run

from .synthetic import write_synthetic_run

MAGIC = b"\x89MCAP0\r\n"
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finalised log whose mission exports (``export-waypoints`` needs a real mission)."""
    m = mission()
    path = tmp_path_factory.mktemp("good") / "run.mcap"
    traj = ellipse_trajectory(duration=10.0)
    with RunRecorder(path, mission_text=mission_yaml(), mission_name=m.name,
                     metadata={"planner": "mpc"}, problem=coverage_problem(m),
                     origin=(m.origin.lat, m.origin.lon, m.origin.alt),
                     altitude=m.vehicle.altitude) as rec:  # fmt: skip
        for k in range(len(traj)):
            rec.log_step(float(traj.t[k]), traj.states[k], traj.controls[k], None,
                         {"coverage": 0.0})  # fmt: skip
    return path


# ------------------------------------------------------------------ running the CLI
def cli(*args: str):
    result = CliRunner().invoke(app, list(args))
    # CliRunner keeps an uncaught exception in result.exception (exit 1) instead of
    # printing its traceback; typer.Exit arrives as SystemExit.
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert "Traceback" not in result.output + result.stderr
    return result


def report(path: Path, out: Path, *extra: str):
    return cli("report", str(path), "-o", str(out), *extra)


def export(path: Path):
    return cli("export-waypoints", str(path), "-f", "csv", "-o", str(path.parent / "wp"))


def refused(result, path: Path, words: str) -> str:
    """Exit 2 and exactly one line on stderr, naming the file and saying ``words``."""
    assert result.exit_code == 2, result.output + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    assert words in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ making bad files
def rewrite(
    src: Path,
    dst: Path,
    *,
    library: str | None = None,
    schema: Callable[[str, str, bytes], tuple[str, str, bytes]] = lambda n, e, d: (n, e, d),
    channel: Callable[[str, str], tuple[str, str]] = lambda t, e: (t, e),
    metadata: Callable[[str, dict[str, str]], dict[str, str]] = lambda n, m: m,
    message: Callable[[str, int, bytes], bytes] = lambda t, k, d: d,
    no_schema_on: str = "",
) -> Path:
    """``src`` re-written record by record through mcap's Writer, with the given changes."""
    with open(src, "rb") as fh:
        records = list(StreamReader(fh, validate_crcs=True).records)
    header = records[0]
    assert isinstance(header, Header)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD, use_summary_offsets=False)
        w.start(profile=header.profile, library=header.library if library is None else library)
        for r in records:
            if isinstance(r, DataEnd):
                break  # the summary section is rebuilt by the writer
            if isinstance(r, Schema) and r.id not in schema_ids:
                schema_ids[r.id] = w.register_schema(*schema(r.name, r.encoding, bytes(r.data)))
            elif isinstance(r, Channel) and r.id not in channel_ids:
                topic, encoding = channel(r.topic, r.message_encoding)
                sid = 0 if r.topic == no_schema_on else schema_ids[r.schema_id]
                channel_ids[r.id] = w.register_channel(topic, encoding, sid)
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                data = message(topics[r.channel_id], r.sequence, bytes(r.data))
                w.add_message(channel_ids[r.channel_id], r.log_time, data, r.publish_time,
                              r.sequence)  # fmt: skip
            elif isinstance(r, Metadata):
                w.add_metadata(r.name, metadata(r.name, dict(r.metadata)))
            elif isinstance(r, Attachment):
                w.add_attachment(r.create_time, r.log_time, r.name, r.media_type, bytes(r.data))
        w.finish()
    return dst


def footer_offsets(data: bytes) -> tuple[int, int]:
    """(summary start, footer start) of a finalised file."""
    footer_start = len(data) - len(MAGIC) - FOOTER_SIZE
    summary_start = struct.unpack_from("<Q", data, footer_start + 9)[0]
    return summary_start, footer_start


# ------------------------------------------------------------------ the good file
def test_the_good_log_and_its_plain_rewrite_are_read(good: Path, tmp_path: Path) -> None:
    for path in (good, rewrite(good, tmp_path / "same.mcap")):
        result = report(path, tmp_path / f"report-{path.stem}")
        assert result.exit_code == 0, result.stderr
        assert "completed, 101 of 300 steps" in result.stdout
        assert export(path).exit_code == 0


# ------------------------------------------------------------------ bytes after the end
@pytest.mark.parametrize("tail", ["stray", "second log"])
def test_bytes_after_the_end_magic_are_refused(good: Path, tmp_path: Path, tail: str) -> None:
    data = good.read_bytes()
    bad = tmp_path / "run.mcap"
    # "second log": two runs written one after the other into one file
    bad.write_bytes(data + (b"\x00garbage\n" if tail == "stray" else data))
    extra = 9 if tail == "stray" else len(data)
    refused(report(bad, tmp_path / "r"), bad, f"{extra} stray bytes after the MCAP end magic")
    refused(export(bad), bad, "stray bytes")
    refused(export(tmp_path), bad, "stray bytes")  # the run folder, read through its log
    # salvage reads the complete log in front of them, and says it is not clean
    result = report(bad, tmp_path / "s", "--salvage")
    assert result.exit_code == 0, result.stderr
    assert "salvaged, 101 of 300 steps" in result.stdout
    assert read_run(bad, salvage=True).stop_reason == (
        f"salvaged: {extra} stray bytes after the MCAP end magic ignored"
    )


def test_stray_bytes_through_a_real_process(good: Path, tmp_path: Path) -> None:
    """The issue's case, run as a user runs it: no traceback on stderr, exit 2."""
    bad = tmp_path / "run.mcap"
    bad.write_bytes(good.read_bytes() + b"stray")
    proc = subprocess.run(
        [sys.executable, "-m", "uavmission", "report", str(tmp_path), "-o", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"error: {bad}: 5 stray bytes after the MCAP end magic "
        "(written to by two runs, or appended to?)"
    ]


def test_a_corrupt_summary_section_is_refused(good: Path, tmp_path: Path) -> None:
    data = bytearray(good.read_bytes())
    summary_start, footer_start = footer_offsets(bytes(data))
    assert 0 < summary_start < footer_start
    data[footer_start - 1] ^= 0x01  # the last byte of the last summary record
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    refused(report(bad, tmp_path / "r"), bad, "summary section fails its CRC")
    assert read_run(bad, salvage=True).status == "salvaged"


# ------------------------------------------------------------------ not ours
FOREIGN = {
    "another writer": dict(library="acme logger 2.0"),
    "metrics under another schema": dict(
        schema=lambda n, e, d: ("acme.Metrics" if n == "uavmission.Metrics" else n, e, d)
    ),
    "a changed foxglove.Grid schema": dict(
        schema=lambda n, e, d: (n, e, d.replace(b'"cell_size"', b'"cellsize"') if
                                n == "foxglove.Grid" else d)
    ),
    "protobuf schemas": dict(schema=lambda n, e, d: (n, "protobuf", d)),
    "a cbor channel": dict(channel=lambda t, e: (t, "cbor" if t == "/log" else e)),
    "a channel without schema": dict(no_schema_on="/metrics"),
    "another log format": dict(
        metadata=lambda n, m: {**m, "format_version": "9"} if n == "uavmission.run" else m
    ),
}
FOREIGN_WORDS = {
    "another writer": "not a uavmission run log (written by 'acme logger 2.0'",
    "metrics under another schema": "channel /metrics has schema 'acme.Metrics', "
                                    "not 'uavmission.Metrics'",
    "a changed foxglove.Grid schema": "schema 'foxglove.Grid' differs from the one",
    "protobuf schemas": "has encoding 'protobuf', not 'jsonschema'",
    "a cbor channel": "channel /log has message encoding 'cbor', not 'json'",
    "a channel without schema": "channel /metrics has no schema",
    "another log format": "uavmission log format '9'",
}  # fmt: skip


@pytest.mark.parametrize("kind", list(FOREIGN))
def test_our_metadata_without_our_schemas_is_refused(good: Path, tmp_path: Path, kind) -> None:
    bad = rewrite(good, tmp_path / "run.mcap", **FOREIGN[kind])
    assert b"uavmission.run" in bad.read_bytes()  # it does carry our metadata name
    refused(report(bad, tmp_path / "r"), bad, FOREIGN_WORDS[kind])
    refused(export(bad), bad, FOREIGN_WORDS[kind])
    # salvage is for damaged logs of ours, not for files of someone else's
    refused(report(bad, tmp_path / "s", "--salvage"), bad, FOREIGN_WORDS[kind])
    assert not (tmp_path / "r").exists() and not (tmp_path / "s").exists()


def test_a_step_count_that_disagrees_with_the_metrics_is_refused(good: Path, tmp_path) -> None:
    bad = rewrite(good, tmp_path / "run.mcap", metadata=lambda n, m: (
        {**m, "steps": "100"} if n == "uavmission.end" else m))  # fmt: skip
    refused(report(bad, tmp_path / "r"), bad, "says 100 steps but /metrics holds 101 messages")


def test_a_payload_that_is_not_a_json_object_is_refused(good: Path, tmp_path: Path) -> None:
    def first_row_a_list(topic: str, sequence: int, data: bytes) -> bytes:
        return b"[1, 2, 3]" if (topic, sequence) == ("/metrics", 0) else data

    bad = rewrite(good, tmp_path / "run.mcap", message=first_row_a_list)
    refused(report(bad, tmp_path / "r"), bad, "/metrics: message is not a JSON object")


# ------------------------------------------------------------------ damaged, empty, not MCAP
def test_a_truncated_log_needs_salvage(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "src", steps=30).path
    data = run.read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[: len(data) * 2 // 3])
    refused(report(bad, tmp_path / "r"), bad, "corrupt or truncated MCAP file")
    result = report(bad, tmp_path / "s", "--salvage")
    assert result.exit_code == 0, result.stderr
    steps = int(result.stdout.split("salvaged, ")[1].split(" ")[0])  # "N of M steps"
    assert 0 < steps < 30
    # a run folder holding only a killed run's run.mcap.partial: refused, then salvaged
    folder = tmp_path / "killed"
    folder.mkdir()
    partial = folder / "run.mcap.partial"
    partial.write_bytes(bad.read_bytes())
    refused(report(folder, tmp_path / "r"), partial, "never finalised")
    result = report(folder, tmp_path / "s2", "--salvage")
    assert result.exit_code == 0, result.stderr
    assert f"salvaged, {steps} of " in result.stdout


def test_salvage_of_a_log_cut_before_its_metadata(good: Path, tmp_path: Path) -> None:
    data = good.read_bytes()
    # magic, then the header record: opcode, length (u64), then its body of that length
    header_end = len(MAGIC) + 9 + struct.unpack_from("<Q", data, len(MAGIC) + 1)[0]
    bad = tmp_path / "run.mcap.partial"
    bad.write_bytes(data[:header_end])
    refused(report(bad, tmp_path / "r", "--salvage"), bad, "nothing to salvage")
    refused(report(bad, tmp_path / "r"), bad, "corrupt or truncated")


@pytest.mark.parametrize(
    ("name", "content", "words"),
    [
        ("empty.mcap", b"", "empty file"),
        ("notes.mcap", b"hello, not an mcap\n", "not an MCAP file (bad magic bytes)"),
        ("zip.mcap", b"PK\x03\x04" + bytes(200), "not an MCAP file (bad magic bytes)"),
        ("magic-only.mcap", MAGIC, "corrupt or truncated MCAP file"),
    ],
)
def test_empty_and_non_mcap_files(tmp_path: Path, name: str, content: bytes, words) -> None:
    bad = tmp_path / name
    bad.write_bytes(content)
    refused(report(bad, tmp_path / "r"), bad, words)
    refused(export(bad), bad, words)
    if content != MAGIC:  # a bare magic salvages to nothing: refused with another reason
        refused(report(bad, tmp_path / "s", "--salvage"), bad, words)
    else:
        refused(report(bad, tmp_path / "s", "--salvage"), bad, "not a uavmission run log")
