"""What every run shares: the run folder, the log, the stop mechanism, the summary.

:class:`RunWriter` opens the run folder (:class:`~uavmission.util.run_folder.RunFolder`:
a temporary folder beside OUTDIR, moved into place when the run closes, so a folder holds
exactly one run), copies the mission, opens the MCAP log, runs the loop under
:func:`~uavmission.util.signals.stop_on_signals` (SIGINT, SIGTERM and SIGHUP stop it
cleanly) and, whatever happened, closes the log with the reason the run stopped and writes
trajectory.csv and summary.json — for ``plan``, ``simulate`` and search-and-track alike.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavmission.api.mission import copy_mission
from uavmission.config.loader import LoadedMission
from uavmission.errors import InputError, RunError
from uavmission.planners.base import CoverageProblem
from uavmission.recording import RunRecorder
from uavmission.runner.summary import (  # noqa: F401 - the use cases' names for them
    MCAP_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    base_summary,
    clean_json,
    coverage_figures,
    quantiles,
)
from uavmission.util.run_folder import RunFolder
from uavmission.util.signals import (
    Terminated,
    interruptible,
    shield,
    stop_on_signals,
    stop_reason,
)


class RunWriter:
    """The run folder of one run: mission copy, log, trajectory.csv and summary.json.

    Parameters
    ----------
    loaded : LoadedMission
        The mission run (copied byte for byte into the folder).
    outdir : str or pathlib.Path
        The run folder.
    problem : CoverageProblem
        Numbers the log's header records.
    metadata : dict of str
        The log's settings metadata (planner, mode, settings JSON).
    record : bool
        Write run.mcap.
    timing : bool
        Record wall-clock times in the log.
    remaining_period : float
        Simulation time between remaining-map snapshots (s).
    force : bool
        Replace ``outdir`` even when it is a non-empty folder that is not a run folder.
    """

    def __init__(self, loaded: LoadedMission, outdir: str | Path, *,
                 problem: CoverageProblem, metadata: dict[str, str], record: bool = True,
                 timing: bool = True, remaining_period: float = 1.0,
                 force: bool = False) -> None:
        self.loaded = loaded
        self.out = Path(outdir)
        self.folder = RunFolder(self.out, force=force)
        self.problem = problem
        self.metadata = metadata
        self.record = record and RunRecorder is not None
        self.timing = timing
        self.remaining_period = remaining_period
        self.recorder: Any = None
        self.record_error: str | None = None
        self.summary: dict[str, Any] = {}
        self.wall0 = time.perf_counter()

    @property
    def mcap_path(self) -> Path | None:
        """Where the log ends up (None when recording is off)."""
        return self.out / MCAP_NAME if self.record else None

    def open(self) -> None:
        """Lock OUTDIR, make the temporary folder, copy the mission into it.

        Raises
        ------
        InputError
            Another run is writing OUTDIR, or OUTDIR is a non-empty folder that is not a
            run folder (without ``force``).
        OutputError
            The folder cannot be created.
        """
        self.folder.open()
        copy_mission(self.loaded, self.folder.path)
        self.wall0 = time.perf_counter()

    def open_log(self) -> Any:
        """Open run.mcap (None when recording is off).

        Returns
        -------
        RunRecorder or None
        """
        if not self.record:
            return None
        m = self.loaded.mission
        origin = None if m.origin is None else (m.origin.lat, m.origin.lon, m.origin.alt)
        self.recorder = RunRecorder(
            self.folder.path / MCAP_NAME, mission_text=self.loaded.text, mission_name=m.name,
            metadata=self.metadata, problem=self.problem, origin=origin,
            altitude=float(m.vehicle.altitude), remaining_period=self.remaining_period,
            record_wall_time=self.timing)
        return self.recorder

    def close_log(self, reason: str) -> None:
        """Close the log with ``reason``; a failure to write it is kept, not raised.

        Parameters
        ----------
        reason : str
            Why the run stopped.
        """
        if self.recorder is None:
            return
        try:
            self.recorder.close(reason=reason)
        except Exception as exc:  # the log failed: still write the CSV and summary
            self.record_error = f"{type(exc).__name__}: {exc}"

    def wall_s(self) -> float:
        """Seconds since :meth:`open`.

        Returns
        -------
        float
        """
        return time.perf_counter() - self.wall0

    def write(self, csv_text: str, summary: dict[str, Any]) -> None:
        """Write trajectory.csv and summary.json (atomically).

        Parameters
        ----------
        csv_text : str
            The table.
        summary : dict
            The summary (a recording error is added to it).
        """
        if self.record_error is not None:
            summary["recording_error"] = self.record_error
        self.folder.write_text(TRAJECTORY_NAME, csv_text)
        self.folder.write_text(SUMMARY_NAME, json.dumps(summary, indent=2, allow_nan=False)
                               + "\n")

    def execute(self, loop: Any, summarise: Callable[[str], tuple[str, dict[str, Any]]], *,
                setup: Callable[[], None] | None = None,
                after: Callable[[], None] | None = None,
                closing: Callable[[], None] | None = None,
                mcap: Callable[[Any], Any] | None = None) -> tuple[str, BaseException | None]:
        """Run ``loop`` under the stop mechanism and write the folder whatever happens.

        Order: the log is opened (``mcap(recorder)`` makes its sink), ``setup()`` (e.g.
        the planner's solver build), the loop, ``after()`` when it completed; then, with
        stop signals deferred, the closing row, ``closing()``, the log is closed and
        ``summarise(reason)`` gives the table and the summary that are written.

        Parameters
        ----------
        loop : ClosedLoop
            The run's loop (its stop mechanism is set here).
        summarise : callable
            ``summarise(reason) -> (csv_text, summary)``.
        setup : callable, optional
            Work before the loop that a stop may interrupt.
        after : callable, optional
            Work after a completed loop (offline optimisation).
        closing : callable, optional
            Work before the log is closed (an offline plan's replay into the log).
        mcap : callable, optional
            ``mcap(recorder) -> sink`` for the log; no log without it.

        Returns
        -------
        tuple
            (reason the run stopped, the exception that failed it or None).
        """
        reason, failure = "completed", None
        with stop_on_signals() as stop:
            loop.stop = stop
            try:
                if mcap is not None and self.open_log() is not None:
                    loop.sinks.append(mcap(self.recorder))
                if setup is not None:
                    interruptible(setup)  # a solver build honours Ctrl-C within ~0.1 s
                outcome = loop.run()
                reason, failure = outcome.reason, outcome.failure
                if after is not None and reason == "completed":
                    after()
            except (KeyboardInterrupt, Terminated) as exc:  # during setup or after
                reason = stop_reason(exc)
                stop.clear()
            except InputError:
                self.close_log("bad input")
                self.folder.discard()
                raise
            except Exception as exc:  # setup failed: close the run, then report
                reason, failure = stop_reason(exc), exc
            try:
                with shield():  # a signal now waits until the folder is complete
                    self._save(loop, reason, summarise, closing)
            except (KeyboardInterrupt, Terminated):
                stop.clear()  # it came while the run was being saved: nothing is left to stop
        return reason, failure

    def _save(self, loop: Any, reason: str,
              summarise: Callable[[str], tuple[str, dict[str, Any]]],
              closing: Callable[[], None] | None) -> None:
        loop.finish()  # the closing row, also when setup was interrupted
        if closing is not None:
            try:
                closing()
            except Exception as exc:  # noqa: BLE001 - kept as the recording error
                self.record_error = f"{type(exc).__name__}: {exc}"
        self.close_log(reason)
        csv_text, self.summary = summarise(reason)
        self.write(csv_text, self.summary)
        self.folder.close()  # OUTDIR is now this run

    def raise_failure(self, what: str, steps: int, planned: int,
                      failure: BaseException | None) -> None:
        """Raise :class:`RunError` when the run failed or its log could not be written.

        Parameters
        ----------
        what : str
            What failed, for the message ("planner 'mpc'", "simulation", ...).
        steps : int
            Steps done.
        planned : int
            Steps planned.
        failure : BaseException or None
            The exception that ended the run.

        Raises
        ------
        RunError
        """
        if failure is not None:
            raise RunError(f"{what} failed after {steps} of {planned} steps: "
                           f"{type(failure).__name__}: {failure} (partial run saved in "
                           f"{self.out})") from failure
        if self.record_error is not None:
            raise RunError(f"the run was saved in {self.out}, but its log {self.mcap_path} "
                           f"could not be written: {self.record_error}")
