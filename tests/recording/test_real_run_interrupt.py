"""Interrupt a real `uavmission plan` run (a child process) and read its log back."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uavmission.recording import read_run

MISSION = """\
name: long lawnmower
vehicle: {max_speed: 4.0, max_accel: 4.0}
sensor: {footprint_radius: 1.0}
start: {position: [1.0, 1.0]}
area:
  box: {min: [0.0, 0.0], max: [30.0, 30.0]}
map:
  components:
    - {weight: 1.0, mean: [15.0, 15.0], covariance: [[20.0, 0.0], [0.0, 20.0]]}
planner: {kind: lawnmower, duration: 20000.0, horizon: 10}
"""

SIGNALS = [(signal.SIGTERM, "terminated by SIGTERM")]
if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a child would ignore it too
    SIGNALS.append((signal.SIGINT, "interrupted by SIGINT (Ctrl-C)"))


@pytest.mark.parametrize(("sig", "reason"), SIGNALS)
def test_interrupted_plan_leaves_a_valid_log(tmp_path: Path, sig: int, reason: str) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text(MISSION, encoding="utf-8")
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavmission", "plan", str(mission), "-o", str(out), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    # wait until a few chunks (one per simulated second) are on disk; the run writes into
    # a temporary folder beside OUTDIR until it closes
    def partial_size() -> int:
        return max((p.stat().st_size for p in tmp_path.glob(".run.run-*/run.mcap.partial")),
                   default=0)

    try:
        while partial_size() <= 100_000:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never started logging"
            time.sleep(0.05)
    except BaseException:
        proc.kill()  # a 20,000 s mission must not outlive a failed test
        proc.communicate()
        raise
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    log = read_run(out)  # finalised: footer, CRCs, our metadata
    assert log.status == "interrupted" and log.stop_reason == reason
    assert log.events[-1].message == f"run stopped: {reason}"
    traj = log.trajectory
    assert 10 < len(traj) < 200_000
    # Nothing missing in between and nothing twice: each step is committed whole.
    steps = np.unique(traj.t)
    assert len(traj.t) == len(steps)
    np.testing.assert_allclose(np.diff(steps), 0.1, rtol=1e-9)
    assert not (out / "run.mcap.partial").exists()
    assert not list(tmp_path.glob(".run.run-*"))  # the run was moved into place
