"""One stop mechanism for SIGINT, SIGTERM and SIGHUP.

A run stops the same way whether the user pressed Ctrl-C (SIGINT), a supervisor asked it to
(SIGTERM) or its terminal went away (SIGHUP: a closed window, a dropped SSH session): an
exception is raised in the main thread, so every ``finally`` and ``__exit__`` on the way
out runs and the run folder is finalised.  Only SIGKILL (and power loss) skips that.

- :func:`stop_on_signals` installs the handlers for a block and yields the block's
  :class:`StopRequest`; :meth:`StopRequest.check` re-raises a request that a library
  swallowed (CasADi's IPOPT interface catches the KeyboardInterrupt raised during a solve,
  prints ``CasADi - ... WARNING("KeyboardInterruptException") ...`` and returns as if the
  solve had failed).  The block also drops that warning line from ``sys.stderr`` (CasADi
  writes it through Python's ``sys.stderr``) and keeps it in
  :attr:`StopRequest.solver_warnings`.
- :func:`shield` defers the three signals while a critical section runs (writing a record
  of the log, moving the run folder into place) and delivers them when it ends.
- :func:`stop_reason` and :func:`run_status` name how a run ended.

Exceptions: SIGINT raises ``KeyboardInterrupt`` (as Python does by default), SIGTERM and
SIGHUP raise :class:`Terminated` with the signal's name.  ``Terminated`` derives from
``BaseException``, like ``KeyboardInterrupt`` and ``SystemExit``, so that an
``except Exception`` in a library or a clean-up path cannot mistake a stop for a failure
and carry on.

A signal the process ignores stays ignored (``nohup`` ignores SIGHUP; a shell starts
background jobs with SIGINT ignored); a handler installed outside Python is left alone.
Handlers can only be changed in the main thread: elsewhere :func:`stop_on_signals` and
:func:`shield` change nothing (the request can still be made with
:meth:`StopRequest.request`).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any, TextIO, TypeVar

T = TypeVar("T")

#: The signals that stop a run.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

# The line CasADi's IPOPT interface prints when it swallows a KeyboardInterrupt.
_CASADI_PREFIX = "CasADi - "
_CASADI_INTERRUPT = 'WARNING("KeyboardInterruptException")'


class Terminated(BaseException):  # noqa: N818 - names the signal, like KeyboardInterrupt
    """Raised in the main thread when SIGTERM or SIGHUP asks the run to stop.

    Parameters
    ----------
    signal_name
        ``"SIGTERM"`` or ``"SIGHUP"`` (the default is ``"SIGTERM"``).
    """

    def __init__(self, signal_name: str = "SIGTERM") -> None:
        super().__init__(signal_name)
        self.signal_name = str(signal_name)


def stop_exception(sig: int) -> BaseException:
    """The exception a stop signal raises: ``KeyboardInterrupt`` for SIGINT, else
    :class:`Terminated` naming the signal.

    Parameters
    ----------
    sig
        A signal number (one of :data:`STOP_SIGNALS`).

    Returns
    -------
    BaseException
        A new exception instance.
    """
    if sig == signal.SIGINT:
        return KeyboardInterrupt()
    return Terminated(signal.Signals(sig).name)


class StopRequest:
    """The stop requested during a :func:`stop_on_signals` block (at most one is pending).

    Attributes
    ----------
    signal_name
        Name of the first signal that asked to stop (``"SIGINT"``, ...), or None.
    exc
        The exception of the pending request, or None (cleared by :meth:`check` and
        :meth:`clear`).
    solver_warnings
        The solver's interrupt warning lines that were kept off ``sys.stderr``.
    """

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self.exc: BaseException | None = None
        self.solver_warnings: list[str] = []

    @property
    def requested(self) -> bool:
        """True once a stop was requested in this block (stays True after :meth:`check`)."""
        return self.signal_name is not None

    def request(self, sig: int = signal.SIGTERM) -> BaseException:
        """Record a stop request as if ``sig`` had arrived (also usable from other threads:
        the main thread's next :meth:`check` raises it).

        Parameters
        ----------
        sig
            The signal to act as (default SIGTERM).

        Returns
        -------
        BaseException
            The exception :meth:`check` will raise.
        """
        exc = stop_exception(sig)
        if self.signal_name is None:
            self.signal_name = signal.Signals(sig).name
        self.exc = exc
        return exc

    def check(self) -> None:
        """Raise the pending request, once; do nothing if there is none.

        Call it after any library call that may swallow the exception (a solver).  The
        exception a signal raises is pending until it is checked or cleared, whether or
        not a library swallowed it: a caller that catches it and goes on to save the run
        calls :meth:`clear` first, so that a ``check()`` while saving does not stop again.
        """
        exc, self.exc = self.exc, None
        if exc is not None:
            raise exc.with_traceback(None)

    def clear(self) -> None:
        """Forget the pending request (it was handled); :attr:`requested` stays True."""
        self.exc = None


_lock = threading.Lock()
_active: StopRequest | None = None  # the request of the outermost stop_on_signals block


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _replaceable(handler: Any) -> bool:
    # SIG_IGN: the process was told to ignore it (nohup, background job): keep it so.
    # None: a handler installed outside Python, which cannot be restored from here.
    return handler is not signal.SIG_IGN and handler is not None


class _SolverWarningFilter:
    """A ``sys.stderr`` stand-in that holds back CasADi's interrupt warning line.

    CasADi writes the line in pieces (``"CasADi - "``, the date, ``' WARNING("'``, ...);
    a write starting with the prefix is held until its newline, then dropped if it is the
    interrupt warning and passed on otherwise.  Everything else (a progress bar's ``\\r``
    updates included) goes straight through.
    """

    def __init__(self, stream: TextIO, keep: list[str]) -> None:
        self._stream = stream
        self._keep = keep
        self._held: list[str] | None = None

    def write(self, text: str) -> int:
        if self._held is None and not text.startswith(_CASADI_PREFIX):
            return self._stream.write(text)
        if self._held is None:
            self._held = []
        self._held.append(text)
        line = "".join(self._held)
        if "\n" in line:
            self._held = None
            head, _, rest = line.partition("\n")
            if _CASADI_INTERRUPT in head:
                self._keep.append(head)
            else:
                self._stream.write(head + "\n")
            if rest:
                self.write(rest)
        return len(text)

    def release(self) -> None:
        """Pass on a held, unfinished line (at the end of the block)."""
        if self._held:
            self._stream.write("".join(self._held))
        self._held = None

    def flush(self) -> None:
        self._stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def stop_on_signals(*, quiet_solver: bool = True) -> Iterator[StopRequest]:
    """Within the block SIGINT, SIGTERM and SIGHUP stop the run: each is recorded in the
    yielded :class:`StopRequest` and raises in the main thread (``KeyboardInterrupt`` for
    SIGINT, :class:`Terminated` for the others).

    Reentrant: a nested block yields the outer block's request and changes nothing.  The
    previous handlers (and ``sys.stderr``) are restored on the way out.  Ignored signals
    stay ignored.  Outside the main thread nothing is installed; the request is still
    yielded (a caller may :meth:`StopRequest.request` a stop and :meth:`~StopRequest.check`).

    Parameters
    ----------
    quiet_solver
        Keep CasADi's ``WARNING("KeyboardInterruptException")`` line off ``sys.stderr``
        (it is stored in :attr:`StopRequest.solver_warnings`).

    Returns
    -------
    Iterator[StopRequest]
        The block's stop request.

    Examples
    --------
    >>> with stop_on_signals() as stop:          # doctest: +SKIP
    ...     for k in range(steps):
    ...         result = solver.step(x)           # may swallow a Ctrl-C
    ...         stop.check()                      # ... which is raised here
    """
    global _active
    if not _in_main_thread():
        yield StopRequest()
        return
    with _lock:
        outer = _active
    if outer is not None:
        yield outer
        return

    stop = StopRequest()

    def handler(signum: int, frame: FrameType | None) -> None:
        raise stop.request(signum)

    previous: dict[signal.Signals, Any] = {}
    for sig in STOP_SIGNALS:
        current = signal.getsignal(sig)
        if _replaceable(current):
            previous[sig] = current
            signal.signal(sig, handler)
    stderr = sys.stderr
    filt = _SolverWarningFilter(stderr, stop.solver_warnings) if quiet_solver else None
    if filt is not None:
        sys.stderr = filt  # type: ignore[assignment]
    with _lock:
        _active = stop
    try:
        yield stop
    finally:
        with _lock:
            _active = None
        for sig, old in previous.items():
            signal.signal(sig, old)
        if filt is not None:
            filt.release()
            if sys.stderr is filt:  # someone else may have replaced it meanwhile
                sys.stderr = stderr


def active_request() -> StopRequest | None:
    """The :class:`StopRequest` of the running :func:`stop_on_signals` block, if any.

    Returns
    -------
    StopRequest or None
    """
    return _active


class _Shield:
    """Defers the stop signals while a critical section runs (see :func:`shield`)."""

    def __init__(self) -> None:
        self._depth = 0
        self._saved: dict[signal.Signals, Any] = {}
        self._pending: list[int] = []

    def _note(self, signum: int, frame: FrameType | None) -> None:
        if signum not in self._pending:
            self._pending.append(signum)

    def __enter__(self) -> None:
        if not _in_main_thread():
            return
        self._depth += 1
        if self._depth > 1:
            return
        self._saved = {}
        for sig in STOP_SIGNALS:
            current = signal.getsignal(sig)
            if _replaceable(current):
                self._saved[sig] = current
                signal.signal(sig, self._note)

    def __exit__(self, *exc: object) -> None:
        if not _in_main_thread():
            return
        self._depth -= 1
        if self._depth > 0:
            return
        for sig, old in self._saved.items():
            signal.signal(sig, old)
        self._saved = {}
        pending, self._pending = self._pending, []
        for sig in pending:
            signal.raise_signal(sig)  # the restored handler runs (and may raise) now


_SHIELD = _Shield()


def shield() -> contextlib.AbstractContextManager[None]:
    """A context manager that holds SIGINT, SIGTERM and SIGHUP back while its block runs
    and delivers them, in arrival order and each once, to the handlers in place when the
    outermost block ends (so the stop exception is raised right after the block).

    Reentrant (one module-wide shield; nested blocks are free) and a no-op outside the
    main thread.  Blocking with ``pthread_sigmask`` would not do: another thread (BLAS,
    IPOPT) could take the signal and CPython would run the Python handler anyway.

    Returns
    -------
    contextlib.AbstractContextManager[None]

    Examples
    --------
    >>> with shield():                 # doctest: +SKIP
    ...     writer.write_record(...)   # a Ctrl-C now is raised after the record is whole
    """
    return _SHIELD


# ---------------------------------------------------------------------- how a run ended
def stop_reason(exc: BaseException) -> str:
    """One-line reason for the end of a run, from the exception that ended it.

    Parameters
    ----------
    exc
        The exception that stopped the run.

    Returns
    -------
    str
        ``"interrupted by SIGINT (Ctrl-C)"``, ``"terminated by SIGTERM"``,
        ``"terminated by SIGHUP (terminal closed)"``, ``"interrupted: process exit ..."``
        or ``"failed: Type: first line of the message"``.
    """
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted by SIGINT (Ctrl-C)"
    if isinstance(exc, Terminated):
        name = exc.signal_name
        return "terminated by SIGHUP (terminal closed)" if name == "SIGHUP" else (
            f"terminated by {name}")
    if isinstance(exc, SystemExit):
        return f"interrupted: process exit (code {exc.code})"
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"failed: {type(exc).__name__}: {text}" if text else f"failed: {type(exc).__name__}"


def run_status(reason: str) -> str:
    """``completed``, ``interrupted`` or ``failed`` from a :func:`stop_reason`.

    Parameters
    ----------
    reason
        A stop reason (``"completed"`` for a run that finished).

    Returns
    -------
    str
    """
    if reason == "completed":
        return "completed"
    if reason.startswith(("interrupted", "terminated")):
        return "interrupted"
    return "failed"


def is_stop(exc: BaseException) -> bool:
    """True if ``exc`` is a stop request (KeyboardInterrupt or :class:`Terminated`).

    Parameters
    ----------
    exc
        Any exception.

    Returns
    -------
    bool
    """
    return isinstance(exc, KeyboardInterrupt | Terminated)


def interruptible(call: Callable[[], T]) -> T:
    """Run ``call`` so that a stop signal is honoured within about 0.1 s.

    Building a solver (CasADi's ``nlpsol``) is one long call into compiled code; a signal
    handler runs only when the main thread executes Python again, so a Ctrl-C during it
    waited for the whole build (10–40 s for a long horizon).  Here ``call`` runs in a
    daemon thread while the main thread waits in short joins, so the handler runs at once
    and its exception propagates from here; the abandoned build ends with the process.
    Off the main thread ``call`` simply runs.

    Parameters
    ----------
    call : callable
        The work, without arguments.

    Returns
    -------
    object
        What ``call`` returned.

    Raises
    ------
    BaseException
        What ``call`` raised, or the stop request.
    """
    if not _in_main_thread():
        return call()
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["result"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            box["error"] = exc

    worker = threading.Thread(target=target, name="uavmission-setup", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
    if "error" in box:
        raise box["error"]
    return box.get("result")  # type: ignore[return-value]


__all__ = [
    "interruptible",
    "STOP_SIGNALS",
    "StopRequest",
    "Terminated",
    "active_request",
    "is_stop",
    "run_status",
    "shield",
    "stop_exception",
    "stop_on_signals",
    "stop_reason",
]
