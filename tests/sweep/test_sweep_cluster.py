"""A cluster started by hand (``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1): a sweep through ``--scheduler``; a worker killed mid-cell → the cell is run
again on a worker and written once; Ctrl-C on a local-cluster sweep, then resume."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

from uavmission.api.sweep import run_sweep  # noqa: E402
from uavmission.sweep.results import read_csv  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "coverage-example-1.yaml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1",
       "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
START_TIMEOUT = 180  # s: a loaded 2-core machine imports slowly


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.fixture(scope="module")
def cluster():
    """(address, worker processes) of a scheduler and two single-threaded workers."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", str(port), "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads",
                 "1", "--host", "127.0.0.1", "--no-dashboard"], env=ENV,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout=f"{START_TIMEOUT}s") as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)
        yield address, procs[1:]
    finally:
        _stop(procs)


def _sweep_file(tmp_path: Path, planners: str, starts: str) -> Path:
    path = tmp_path / "c.sweep.yaml"
    path.write_text(f"""\
name: cluster test
command: plan
missions: [{MISSION}]
planners: [{planners}]
grid:
  start: [{starts}]
options: {{duration: 2}}
""", encoding="utf-8")
    return path


def _check_rows(out: Path, n: int) -> list[dict]:
    rows = read_csv((out / "results.csv").read_text())
    names = [r["cell"] for r in rows]
    assert len(rows) == n and len(set(names)) == n  # no duplicate, none missing
    assert sorted(names) == sorted(p.name for p in (out / "cells").iterdir())
    assert all(r["status"] == "completed" for r in rows)
    return rows


def test_sweep_through_scheduler(cluster, tmp_path: Path) -> None:
    address, workers = cluster
    sweep = _sweep_file(tmp_path, "greedy, lawnmower", "[1, 1], [9, 3]")
    run = subprocess.run(
        [sys.executable, "-m", "uavmission", "sweep", str(sweep), "-o", str(tmp_path / "out"),
         "--scheduler", address], env=ENV, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert f"on {address}" in run.stderr
    rows = _check_rows(tmp_path / "out", 4)
    # The cells ran in the workers' processes (children of the `dask worker` nannies).
    nannies = {w.pid for w in workers}
    for row in rows:
        record = json.loads((tmp_path / "out" / "cells" / row["cell"] / "cell.json")
                            .read_text())
        assert psutil.Process(record["worker"]["pid"]).ppid() in nannies


def test_worker_killed_mid_cell(cluster, tmp_path: Path) -> None:
    address, _ = cluster
    # MPC cells: the NLP build alone takes a second or more, time enough to kill a worker.
    sweep = _sweep_file(tmp_path, "mpc", "[1, 1], [9, 3], [5, 9]")
    out = tmp_path / "out"
    box: dict = {}
    thread = threading.Thread(target=lambda: box.update(
        result=run_sweep(sweep, out, scheduler=address)))
    thread.start()
    killed = None
    deadline = time.monotonic() + START_TIMEOUT
    while killed is None and time.monotonic() < deadline and thread.is_alive():
        for mark in (out / "cells").glob(".tmp-*/worker.json"):
            try:
                killed = (mark.parent.name, json.loads(mark.read_text())["pid"])
            except (OSError, ValueError):
                continue
            os.kill(killed[1], signal.SIGKILL)
            break
        time.sleep(0.05)
    thread.join(timeout=600)
    assert killed is not None, "no cell was seen running"
    assert box["result"].completed == 3 and box["result"].failed == 0
    rows = _check_rows(out, 3)
    name = killed[0][len(".tmp-"):].rsplit("-", 1)[0]
    assert name in {r["cell"] for r in rows}
    record = json.loads((out / "cells" / name / "cell.json").read_text())
    assert record["worker"]["pid"] != killed[1]  # run again by another (or restarted) worker
    assert not list((out / "cells").glob(".tmp-*"))


def test_interrupt_then_resume(cluster, tmp_path: Path) -> None:
    address, _ = cluster
    sweep = _sweep_file(tmp_path, "greedy, lawnmower", "[1, 1], [9, 3], [5, 9]")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "uavmission", "sweep", str(sweep), "-o", str(out),
           "--workers", "2"]
    # A new session, and the interrupt to the whole group, as Ctrl-C in a terminal does
    # (the worker processes get it too).
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + START_TIMEOUT
    while not list((out / "cells").glob("[!.]*/cell.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 130, err
    assert "waiting for the" in err and "running cell(s) to finish" in err
    rows = read_csv((out / "results.csv").read_text())
    assert len(rows) == 6
    first = {r["cell"]: (out / "cells" / r["cell"] / "cell.json").read_text()
             for r in rows if r["status"] == "completed"}
    assert first and {r["status"] for r in rows} <= {"completed", "pending"}
    assert sum(r["status"] == "pending" for r in rows) >= 1
    # Run again (here on the running cluster, to save starting another local one), the
    # sweep completes without running the finished cells again.
    again = subprocess.run([*cmd[:-2], "--scheduler", address], env=ENV,
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"({len(first)} were complete before)" in again.stdout
    _check_rows(out, 6)
    for name, text in first.items():
        assert (out / "cells" / name / "cell.json").read_text() == text
