"""Stop every command at random points with SIGINT, SIGTERM or SIGHUP, through the CLI.

Each stop starts ``python -m uavmission ...`` from this tree, waits for the first progress
output (on stderr), sleeps a seeded random delay, sends the signal and checks:

- the exit code is 130 (interrupted after saving), no traceback and no stray CasADi
  warning line on stderr;
- for commands that write a run folder: ``summary.json`` names the signal; the number of
  ``trajectory.csv`` rows, the summary's ``steps`` and the number of ``/metrics`` messages
  in ``run.mcap`` stand in the same relation as in a completed run of the same command
  (today: plan writes K + 1 rows and K + 1 /metrics for K steps, the vehicle simulation
  K + 1 rows and K /metrics, search-and-track K and K); the rows and the messages are the
  same samples (t, x, y equal, t = k Ts without gaps or repeats); the log's
  ``uavmission.end`` says ``interrupted`` with as many steps as /metrics messages; and
  ``pymcap-cli doctor`` finds no error or warning in ``run.mcap``;
- for ``export-waypoints`` on a mission file: nothing is written.

The reference (completed) run of each command also sets the delays: a stop lands at a
uniformly random fraction (2 % to 70 %) of the time the completed run spent after its first
progress output.  If the run had still finished its work first (the machine ran faster
than during the reference run), the stop is repeated at half the delay.

``bench/interrupt_stress.py`` runs many more of these stops with the same checks.
"""

from __future__ import annotations

import csv
import io
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[1]
EXIT_INTERRUPTED = 130
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PYMCAP_CLI = Path(sys.executable).with_name("pymcap-cli")
CASADI_INTERRUPT_WARNING = "KeyboardInterruptException"
TIMEOUT_S = 600.0


@dataclass(frozen=True)
class Command:
    """One CLI command to stop; ``{out}`` in ``args`` is the output folder."""

    name: str
    args: tuple[str, ...]
    writes_run: bool = True


COMMANDS = (
    Command("plan", ("plan", "missions/coverage-example-1.yaml", "-o", "{out}",
                     "--duration", "6")),
    Command("simulate-quadrotor", ("simulate", "missions/gazebo-experiment-1.yaml",
                                   "--plant", "quadrotor", "-o", "{out}", "--duration", "4")),
    Command("simulate-track", ("simulate", "missions/track-example-2.yaml", "-o", "{out}",
                               "--duration", "2")),
    Command("export-waypoints", ("export-waypoints", "missions/coverage-example-1.yaml",
                                 "-o", "{out}/mission", "-f", "qgc-plan", "-f", "csv"),
            writes_run=False),
)
COMMANDS_BY_NAME = {c.name: c for c in COMMANDS}


# ----------------------------------------------------------------------------- running
@dataclass
class Outcome:
    """What one run of the CLI did."""

    returncode: int
    stdout: str
    stderr: str
    after_first_output_s: float  # from the first progress output to the exit
    signalled: bool = False  # the signal was sent while the process was still running


def _reset_signals() -> None:
    # The child starts as a terminal user's process would: a test runner started in the
    # background (SIGINT ignored) or under nohup (SIGHUP ignored) must not pass that on.
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)


def run_cli(args: list[str], sig: int | None = None, delay: float = 0.0) -> Outcome:
    """Run ``python -m uavmission ARGS``; with ``sig``, send it ``delay`` seconds after the
    process's first output on stderr (its first progress line)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavmission", *args], cwd=REPO, env=env,
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        preexec_fn=_reset_signals, start_new_session=True,
    )
    first_output = threading.Event()
    chunks: dict[str, list[bytes]] = {"out": [], "err": []}

    def pump(stream: io.BufferedReader, key: str, mark: bool) -> None:
        while True:
            data = stream.read1(65536)
            if not data:
                break
            chunks[key].append(data)
            if mark:
                first_output.set()
        first_output.set()  # the process closed its output (it ended): stop waiting

    threads = [threading.Thread(target=pump, args=(proc.stdout, "out", False), daemon=True),
               threading.Thread(target=pump, args=(proc.stderr, "err", True), daemon=True)]
    for t in threads:
        t.start()
    signalled = False
    try:
        first_output.wait(TIMEOUT_S)
        t_first = time.perf_counter()
        if sig is not None:
            time.sleep(delay)
            if proc.poll() is None:
                proc.send_signal(sig)
                signalled = True
        proc.wait(TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    elapsed = time.perf_counter() - t_first
    for t in threads:
        t.join(10)
    text = {k: b"".join(v).decode("utf-8", "replace") for k, v in chunks.items()}
    return Outcome(proc.returncode, text["out"], text["err"], elapsed, signalled)


def command_args(command: Command, out: Path) -> list[str]:
    return [a.replace("{out}", str(out)) for a in command.args]


# ----------------------------------------------------------------------------- reading
@dataclass
class RunShape:
    """The counts and samples of one run folder."""

    rows: int
    steps: int
    metrics: int
    csv_txy: list[tuple[float, float, float]] = field(repr=False)
    metrics_txy: list[tuple[float, float, float]] = field(repr=False)
    metric_steps: list[int] = field(repr=False)
    summary: dict = field(repr=False)
    end: dict[str, str] = field(repr=False)

    @property
    def offsets(self) -> tuple[int, int]:
        """(CSV rows - steps, /metrics - steps)."""
        return self.rows - self.steps, self.metrics - self.steps


def read_run_folder(out: Path) -> RunShape:
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    csv_txy = [(float(r["t"]), float(r["x"]), float(r["y"])) for r in rows]
    metrics = []
    with open(out / "run.mcap", "rb") as fh:
        for _, _, message in make_reader(fh).iter_messages(topics=["/metrics"]):
            metrics.append(json.loads(message.data))
        fh.seek(0)
        meta = {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}
    return RunShape(
        rows=len(rows), steps=int(summary["steps"]), metrics=len(metrics),
        csv_txy=csv_txy, metrics_txy=[(m["t"], m["x"], m["y"]) for m in metrics],
        metric_steps=[m.get("step") for m in metrics], summary=summary,
        end=meta.get("uavmission.end", {}),
    )


def doctor_problems(path: Path) -> list[str]:
    """Errors and warnings ``pymcap-cli doctor`` reports for ``path`` (empty: clean)."""
    proc = subprocess.run([str(PYMCAP_CLI), "doctor", "--format", "jsonl", str(path)],
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    problems = []
    summary = None
    for line in proc.stdout.splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if record.get("type") == "finding" and record.get("severity") in ("error", "warning"):
            problems.append(f"{record['severity']} {record.get('code')}: {record.get('message')}")
        if record.get("type") == "summary":
            summary = record
    if proc.returncode != 0:
        problems.append(f"pymcap-cli doctor exit {proc.returncode}: {proc.stderr.strip()[-300:]}")
    if summary is None:
        problems.append("pymcap-cli doctor printed no summary")
    elif summary.get("errors") or summary.get("warnings"):
        problems.append(f"doctor summary: {summary.get('errors')} errors, "
                        f"{summary.get('warnings')} warnings")
    return problems


def _same_samples(a: list[tuple[float, float, float]],
                  b: list[tuple[float, float, float]]) -> bool:
    n = min(len(a), len(b))
    return all(abs(p - q) <= 1e-9 * max(1.0, abs(p)) for u, v in zip(a[:n], b[:n], strict=True)
               for p, q in zip(u, v, strict=True))


def _evenly_spaced(ts: list[float], step: float) -> bool:
    return all(abs(t - k * step) <= 1e-6 for k, t in enumerate(ts))


# ----------------------------------------------------------------------------- checks
@dataclass
class Reference:
    """A completed run of a command: its shape and how long it ran after its first output."""

    command: Command
    seconds: float
    shape: RunShape | None
    sample_time: float | None


def reference_run(command: Command, out: Path) -> Reference:
    outcome = run_cli(command_args(command, out))
    assert outcome.returncode == 0, outcome.stderr[-2000:]
    if not command.writes_run:
        return Reference(command, outcome.after_first_output_s, None, None)
    shape = read_run_folder(out)
    assert shape.summary["steps"] == shape.summary["planned_steps"]
    assert shape.offsets[0] in (0, 1) and shape.offsets[1] in (0, 1), shape.offsets
    ts = [t for t, _, _ in shape.csv_txy]
    return Reference(command, outcome.after_first_output_s, shape, ts[1] - ts[0])


def stop_problems(ref: Reference, sig: int, out: Path, outcome: Outcome) -> list[str]:
    """Everything wrong with a stopped run (empty: it stopped as it should)."""
    name = signal.Signals(sig).name
    problems = []
    if outcome.returncode != EXIT_INTERRUPTED:
        problems.append(f"exit {outcome.returncode}, expected {EXIT_INTERRUPTED}")
    if "Traceback" in outcome.stderr:
        problems.append("traceback on stderr")
    if CASADI_INTERRUPT_WARNING in outcome.stderr:
        problems.append("CasADi's interrupt warning on stderr")
    if not ref.command.writes_run:
        written = sorted(p.name for p in out.glob("*")) if out.exists() else []
        if written:
            problems.append(f"files written although the export was stopped: {written}")
        return problems
    missing = [f for f in ("summary.json", "trajectory.csv", "run.mcap")
               if not (out / f).is_file()]
    if missing:
        return [*problems, f"missing {', '.join(missing)} (folder: "
                           f"{sorted(p.name for p in out.glob('*')) if out.exists() else []})"]
    try:
        shape = read_run_folder(out)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is a finding
        return [*problems, f"unreadable run folder: {type(exc).__name__}: {exc}"]
    assert ref.shape is not None and ref.sample_time is not None
    if name not in str(shape.summary.get("stop_reason", "")):
        problems.append(f"summary stop_reason {shape.summary.get('stop_reason')!r} does not "
                        f"name {name}")
    if shape.offsets != ref.shape.offsets:
        problems.append(f"{shape.rows} CSV rows, {shape.steps} steps, {shape.metrics} /metrics "
                        f"(a completed run: rows - steps = {ref.shape.offsets[0]}, "
                        f"/metrics - steps = {ref.shape.offsets[1]})")
    if not _evenly_spaced([t for t, _, _ in shape.csv_txy], ref.sample_time):
        problems.append("CSV rows are not one per sample time (gap or repeat)")
    if not _evenly_spaced([t for t, _, _ in shape.metrics_txy], ref.sample_time):
        problems.append("/metrics messages are not one per sample time (gap or repeat)")
    if shape.metric_steps != list(range(shape.metrics)):
        problems.append("/metrics step numbers are not 0, 1, 2, ...")
    if not _same_samples(shape.csv_txy, shape.metrics_txy):
        problems.append("CSV rows and /metrics messages differ (t, x, y)")
    if shape.end.get("status") != "interrupted" or shape.end.get("steps") != str(shape.metrics):
        problems.append(f"uavmission.end {shape.end} (expected interrupted, "
                        f"{shape.metrics} steps)")
    problems += doctor_problems(out / "run.mcap")
    return problems


def stop_once(ref: Reference, sig: int, fraction: float, out: Path,
              attempts: int = 4) -> tuple[list[str], float, Outcome]:
    """Stop ``ref.command`` with ``sig`` at ``fraction`` of its reference run time; a stop
    that came too late (the run completed) is repeated at half the delay; a run that still
completes after ``attempts`` such halvings is a failure (the stop was ignored).  Returns the
    problems, the delay used and the outcome."""
    delay = fraction * ref.seconds
    for attempt in range(attempts):
        folder = out / f"attempt-{attempt}"
        outcome = run_cli(command_args(ref.command, folder), sig, delay)
        if outcome.signalled and not _ended_first(ref.command, sig, folder, outcome):
            return stop_problems(ref, sig, folder, outcome), delay, outcome
        delay /= 2  # the run ended before the signal: stop it earlier
    # Stopped ever earlier and still completing: the signal did not stop the run.
    delay *= 2
    return [f"the run completed although stopped {delay:.2f} s after its first output, of "
            f"the {ref.seconds:.1f} s a completed run takes (the signal was ignored or "
            "swallowed)"], delay, outcome


def _ended_first(command: Command, sig: int, out: Path, outcome: Outcome) -> bool:
    """True if the run had finished its work when the signal came: it exited 0, or the
    signal ended the process after its output was complete (the handlers were already
    gone: exit -sig)."""
    if outcome.returncode not in (0, -sig):
        return False
    if command.writes_run:
        return _stop_reason(out) == "completed"
    return outcome.returncode == 0 or any(out.glob("*"))


def _stop_reason(out: Path) -> str:
    try:
        return str(json.loads((out / "summary.json").read_text()).get("stop_reason", ""))
    except (OSError, ValueError):
        return ""


# ----------------------------------------------------------------------------- the test
SEED = 20261221
CASES = [(c.name, s) for c in COMMANDS for s in STOP_SIGNALS]
_REFERENCES: dict[str, Reference] = {}


@pytest.fixture(scope="module")
def reference_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("interrupt-references")


def _reference(name: str, root: Path) -> Reference:
    if name not in _REFERENCES:
        _REFERENCES[name] = reference_run(COMMANDS_BY_NAME[name], root / name)
    return _REFERENCES[name]


@pytest.mark.parametrize(("command", "sig"), CASES,
                         ids=[f"{c}-{signal.Signals(s).name}" for c, s in CASES])
def test_a_stopped_command_saves_a_consistent_run(command, sig, reference_root, tmp_path):
    ref = _reference(command, reference_root)
    fraction = random.Random(f"{SEED}-{command}-{int(sig)}").uniform(0.02, 0.7)
    problems, delay, outcome = stop_once(ref, sig, fraction, tmp_path / "out")
    assert not problems, (f"{command} stopped by {signal.Signals(sig).name} {delay:.2f} s "
                          f"after its first output: {'; '.join(problems)}\n"
                          f"stderr: {outcome.stderr[-1500:]}")
