"""What every run shares: the run folder, the log, the stop mechanism, the summary.

:class:`RunWriter` opens the run folder and the MCAP log, hands the loop its sinks, and at
the end closes the log with the reason the run stopped and writes trajectory.csv and
summary.json — for ``plan``, ``simulate`` and search-and-track alike.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from uavmission.api.mission import copy_mission
from uavmission.config.loader import LoadedMission
from uavmission.errors import InputError, Problem, RunError
from uavmission.planners.base import CoverageProblem
from uavmission.recording import RunRecorder, Terminated, stop_reason
from uavmission.recording.recorder import _SHIELD
from uavmission.runner.summary import (  # noqa: F401 - the use cases' names for them
    MCAP_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    base_summary,
    clean_json,
    coverage_figures,
    quantiles,
)
from uavmission.util.atomic import atomic_write_text


# ----------------------------------------------------------------------------- stopping
class StopRequest:
    """The last stop signal, kept so that a library swallowing the exception cannot hide it.

    CasADi's IPOPT interface catches a KeyboardInterrupt raised during a solve, prints a
    warning and returns; the loop calls :meth:`check` after every step to re-raise it.
    """

    def __init__(self) -> None:
        self.exc: BaseException | None = None

    def check(self) -> None:
        """Re-raise a stop request that a library swallowed."""
        if self.exc is not None:
            exc, self.exc = self.exc, None
            raise exc

    def clear(self) -> None:
        """Forget a pending request."""
        self.exc = None

    def shield(self) -> contextlib.AbstractContextManager[Any]:
        """Defer stop signals while a step is committed.

        Returns
        -------
        contextlib.AbstractContextManager
        """
        return _SHIELD


STOP = StopRequest()


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Within the block SIGTERM and SIGHUP raise :class:`~uavmission.recording.Terminated`
    and SIGINT KeyboardInterrupt (main thread only; a SIGINT the process ignores stays
    ignored); each is also noted in ``STOP``.  The previous handlers are restored after.

    Yields
    ------
    StopRequest
    """
    import signal

    from uavmission.recording import Terminated

    def on_signal(signum: int, frame: Any) -> None:
        exc: BaseException = (KeyboardInterrupt() if signum == signal.SIGINT
                              else Terminated(signal.Signals(signum).name))
        STOP.exc = exc
        raise exc

    sigs = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
    try:
        previous = {s: signal.getsignal(s) for s in sigs}
        for s in sigs:
            if previous[s] is not signal.SIG_IGN:
                signal.signal(s, on_signal)
    except ValueError:  # not in the main thread: signals cannot be handled here
        yield STOP
        return
    STOP.clear()
    try:
        yield STOP
    finally:
        for s in sigs:
            if previous[s] is not signal.SIG_IGN:
                signal.signal(s, previous[s])
        STOP.clear()


# ----------------------------------------------------------------------------- run folder
def prepare_outdir(outdir: Path) -> None:
    """Create the output folder (and its parents) or say why it cannot be.

    Parameters
    ----------
    outdir : pathlib.Path
        The run folder.

    Raises
    ------
    InputError
        When the path is a file or cannot be created.
    """
    if outdir.exists() and not outdir.is_dir():
        raise InputError(Problem(str(outdir), "exists and is not a directory", "output"))
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(Problem(str(outdir), f"cannot create the output folder: "
                                 f"{exc.strerror or exc}", "output")) from None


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
    """

    def __init__(self, loaded: LoadedMission, outdir: str | Path, *,
                 problem: CoverageProblem, metadata: dict[str, str], record: bool = True,
                 timing: bool = True, remaining_period: float = 1.0) -> None:
        self.loaded = loaded
        self.out = Path(outdir)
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
        """Where the log is written (None when recording is off)."""
        return self.out / MCAP_NAME if self.record else None

    def open(self) -> None:
        """Create the folder, copy the mission; the log is opened by :meth:`open_log`."""
        prepare_outdir(self.out)
        copy_mission(self.loaded, self.out)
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
            self.mcap_path, mission_text=self.loaded.text, mission_name=m.name,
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
        atomic_write_text(self.out / TRAJECTORY_NAME, csv_text)
        atomic_write_text(self.out / SUMMARY_NAME,
                          json.dumps(summary, indent=2, allow_nan=False) + "\n")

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
                    setup()
                outcome = loop.run()
                reason, failure = outcome.reason, outcome.failure
                if after is not None and reason == "completed":
                    after()
            except (KeyboardInterrupt, Terminated) as exc:  # during setup or after
                reason = stop_reason(exc)
            except InputError:
                self.close_log("bad input")
                raise
            except Exception as exc:  # setup failed: close the run, then report
                reason, failure = stop_reason(exc), exc
            with stop.shield():  # a second signal waits until the folder is complete
                loop.finish()  # the closing row, also when setup was interrupted
                if closing is not None:
                    try:
                        closing()
                    except Exception as exc:  # noqa: BLE001 - kept as the recording error
                        self.record_error = f"{type(exc).__name__}: {exc}"
                self.close_log(reason)
                csv_text, self.summary = summarise(reason)
                self.write(csv_text, self.summary)
        return reason, failure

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
