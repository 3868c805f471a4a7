"""The one stop mechanism: SIGINT, SIGTERM and SIGHUP stop a run like Ctrl-C.

Signals are raised with ``signal.raise_signal`` (delivered to this thread), not ``os.kill``:
a process-directed signal could be taken by another thread of the test process.
"""

from __future__ import annotations

import contextlib
import io
import signal
import sys
import threading
from collections.abc import Iterator

import casadi as ca
import pytest

from uavmission.recording import Terminated as RecordingTerminated
from uavmission.recording import run_status as recording_run_status
from uavmission.recording import stop_reason as recording_stop_reason
from uavmission.util.signals import (
    STOP_SIGNALS,
    StopRequest,
    Terminated,
    active_request,
    is_stop,
    run_status,
    shield,
    stop_on_signals,
    stop_reason,
)

CASES = [
    (signal.SIGINT, KeyboardInterrupt, "SIGINT", "interrupted by SIGINT (Ctrl-C)"),
    (signal.SIGTERM, Terminated, "SIGTERM", "terminated by SIGTERM"),
    (signal.SIGHUP, Terminated, "SIGHUP", "terminated by SIGHUP (terminal closed)"),
]


@pytest.fixture(autouse=True)
def _default_handlers() -> Iterator[None]:
    """Every test starts from Python's defaults and leaves them as it found them."""
    saved = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    yield
    for s, h in saved.items():
        signal.signal(s, h)


def _handlers() -> dict[int, object]:
    return {s: signal.getsignal(s) for s in STOP_SIGNALS}


@pytest.mark.parametrize(("sig", "exc_type", "name", "reason"), CASES)
def test_each_signal_raises_its_exception_and_is_recorded(sig, exc_type, name, reason):
    with stop_on_signals() as stop:
        assert not stop.requested
        with pytest.raises(exc_type) as info:
            signal.raise_signal(sig)
    assert stop.requested and stop.signal_name == name
    if exc_type is Terminated:
        assert info.value.signal_name == name
    assert stop_reason(info.value) == reason
    assert run_status(stop_reason(info.value)) == "interrupted"
    assert is_stop(info.value)


def test_handlers_are_restored_after_the_block_and_after_an_exception():
    def mine(signum, frame):
        raise RuntimeError("the caller's handler")

    signal.signal(signal.SIGTERM, mine)
    before = _handlers()
    with stop_on_signals():
        assert _handlers() != before
    assert _handlers() == before
    with pytest.raises(Terminated), stop_on_signals():
        signal.raise_signal(signal.SIGTERM)
    assert _handlers() == before
    with pytest.raises(RuntimeError, match="caller's handler"):
        signal.raise_signal(signal.SIGTERM)  # the caller's own handler is back


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGHUP])
def test_an_ignored_signal_stays_ignored(sig):
    signal.signal(sig, signal.SIG_IGN)  # a background job's SIGINT, nohup's SIGHUP
    with stop_on_signals() as stop:
        assert signal.getsignal(sig) is signal.SIG_IGN
        signal.raise_signal(sig)  # nothing happens
        stop.check()
    assert not stop.requested
    assert signal.getsignal(sig) is signal.SIG_IGN


def test_a_swallowed_request_is_raised_again_by_check_once():
    with stop_on_signals() as stop:
        with contextlib.suppress(Terminated):  # a library that catches everything
            signal.raise_signal(signal.SIGTERM)
        with pytest.raises(Terminated) as info:
            stop.check()
        assert info.value.signal_name == "SIGTERM"
        stop.check()  # raised once: the caller is handling it now
        assert stop.requested


class _StopAtIteration(ca.Callback):
    """IPOPT's iteration callback; Ctrl-C arrives during iteration ``at``."""

    def __init__(self, nx: int, at: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.at, self.calls = nx, at, 0
        self.construct("stop_at_iteration", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.calls += 1
        if self.calls == self.at:
            signal.raise_signal(signal.SIGINT)
        return [0]


def test_casadi_swallows_the_interrupt_and_check_raises_it():
    # Rosenbrock from (-1.2, 1): IPOPT needs ~20 iterations, so iteration 3 is mid-solve.
    x = ca.MX.sym("x", 2)
    f = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    callback = _StopAtIteration(2, at=3)
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f}, {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
        "iteration_callback": callback})
    with stop_on_signals() as stop:
        solver(x0=[-1.2, 1.0])  # returns: CasADi caught the KeyboardInterrupt
        assert solver.stats()["return_status"] == "User_Requested_Stop"
        assert callback.calls == 3 and stop.signal_name == "SIGINT"
        with pytest.raises(KeyboardInterrupt):
            stop.check()


def test_nested_blocks_share_one_request_and_the_outer_restores():
    before = _handlers()
    with stop_on_signals() as outer:
        assert active_request() is outer
        inside = _handlers()
        with stop_on_signals() as inner:
            assert inner is outer and _handlers() == inside
        assert _handlers() == inside  # the inner block changed nothing
    assert _handlers() == before and active_request() is None


@pytest.mark.parametrize(("sig", "exc_type", "name", "reason"), CASES)
def test_shield_defers_and_delivers_after_the_block(sig, exc_type, name, reason):
    done = []
    with stop_on_signals() as stop:
        with pytest.raises(exc_type), shield():
            signal.raise_signal(sig)
            done.append("after the signal")  # the section runs to its end
            with shield():  # reentrant: the inner end delivers nothing
                pass
            done.append("after the inner shield")
        assert done == ["after the signal", "after the inner shield"]
        assert stop.signal_name == name
        assert _handlers() != {s: signal.SIG_DFL for s in STOP_SIGNALS}
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_shield_restores_handlers_and_delivers_to_python_default_sigint():
    before = _handlers()
    with pytest.raises(KeyboardInterrupt), shield():
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)  # noted once
    assert _handlers() == before
    with shield():
        pass  # nothing pending: nothing delivered


def test_shield_leaves_an_ignored_signal_ignored():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with shield():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_no_op_off_the_main_thread():
    before = _handlers()
    seen: dict[str, object] = {}

    def worker() -> None:
        with stop_on_signals() as stop:
            seen["handlers"] = _handlers()
            seen["active"] = active_request()
            with shield():
                seen["shielded"] = _handlers()
            stop.request(signal.SIGHUP)  # a watchdog thread can still ask to stop
            try:
                stop.check()
            except Terminated as exc:
                seen["raised"] = exc.signal_name

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen["handlers"] == before and seen["shielded"] == before
    assert seen["active"] is None and seen["raised"] == "SIGHUP"


def test_request_from_another_thread_is_raised_by_check_in_the_main_thread():
    with stop_on_signals() as stop:
        thread = threading.Thread(target=stop.request, args=(signal.SIGTERM,))
        thread.start()
        thread.join()
        with pytest.raises(Terminated):
            stop.check()


# The pieces CasADi 3.8 writes to sys.stderr when IPOPT swallows a KeyboardInterrupt
# (recorded from a real run): the interrupt warning, split as CasADi's logger splits it.
CASADI_PIECES = ["CasADi - ", "2026", "-", "12", "-", "21", " ", "12", ":", "21", ":", "17",
                 ' WARNING("', "KeyboardInterruptException", '") [',
                 ".../casadi/interfaces/ipopt/ipopt_nlp.cpp:132", "]\n"]


def test_the_casadi_interrupt_warning_is_kept_off_stderr():
    fake = io.StringIO()
    saved = sys.stderr
    sys.stderr = fake
    try:
        with stop_on_signals() as stop:
            sys.stderr.write("\rplanning  [####    ]  40%")  # a progress bar: no newline
            assert fake.getvalue() == "\rplanning  [####    ]  40%"  # passed on at once
            for piece in CASADI_PIECES:
                sys.stderr.write(piece)
            sys.stderr.write("CasADi - 2026-12-21 12:00:00 WARNING(\"other\") [x.cpp:1]\n")
            sys.stderr.write("CasADi - unfinished")
        assert sys.stderr is fake
    finally:
        sys.stderr = saved
    text = fake.getvalue()
    assert "KeyboardInterruptException" not in text
    assert 'WARNING("other")' in text and text.endswith("CasADi - unfinished")
    assert stop.solver_warnings == ["".join(CASADI_PIECES).rstrip("\n")]


def test_quiet_solver_false_leaves_stderr_alone():
    saved = sys.stderr
    with stop_on_signals(quiet_solver=False):
        assert sys.stderr is saved


def test_failure_reasons_and_status():
    assert stop_reason(ValueError("bad\nsecond line")) == "failed: ValueError: bad"
    assert stop_reason(RuntimeError()) == "failed: RuntimeError"
    assert stop_reason(SystemExit(3)) == "interrupted: process exit (code 3)"
    assert run_status("completed") == "completed"
    assert run_status("failed: ValueError: bad") == "failed"
    assert not is_stop(ValueError())
    # Terminated is not an Exception: an `except Exception` cannot swallow a stop
    assert not issubclass(Terminated, Exception)


def test_recording_re_exports_are_the_same_objects():
    assert RecordingTerminated is Terminated
    assert recording_stop_reason is stop_reason and recording_run_status is run_status
    assert isinstance(StopRequest(), StopRequest)
