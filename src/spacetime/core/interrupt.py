"""Stopping a solve on Ctrl-C (SIGINT) or SIGTERM: at the solver's next iteration, with the
last iterate kept.

Within ``stop_on_signals()`` the first signal is recorded and raised as ``Interrupted``. CasADi's solvers catch it at their next check of the interpreter's
signals (IPOPT: every iteration) and return their last iterate; the pipeline then sees
``requested()`` and ends the solve as "interrupted" instead of starting the next stage. Our own
loops run ``deferred()``: there the signal is only recorded, and the loop polls ``requested()``
once an iteration, so no update is cut in half. A second signal ends the process at once (exit
128 + the signal's number), with one line on stderr.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)
NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}

_state = {"signal": None, "defer": 0, "active": 0}


class Interrupted(BaseException):
    """The solve was stopped by a signal; ``signum`` says which (exit code 128 + signum). Like
    KeyboardInterrupt it is no ``Exception`` (an ``except Exception`` does not swallow it); unlike
    it, a command-line framework does not turn it into its own "Aborted!"."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(NAMES.get(signum, f"signal {signum}"))
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def requested() -> int | None:
    """The signal received inside ``stop_on_signals`` (None: none)."""
    return _state["signal"]


def name(signum: int | None = None) -> str:
    """How a signal is named to the user ("Ctrl-C", "SIGTERM")."""
    s = requested() if signum is None else signum
    return NAMES.get(s, f"signal {s}")


def _handler(signum, frame):
    if _state["signal"] is not None:
        try:
            sys.stderr.write(f"\n{name(signum)} again: stopped at once, without saving\n")
            sys.stderr.flush()
        finally:
            os._exit(128 + signum)
    _state["signal"] = signum
    if not _state["defer"]:
        raise Interrupted(signum)


@contextmanager
def stop_on_signals():
    """Within: SIGINT and SIGTERM stop the solve (see the module's text); the handlers before it
    are restored after. Outside the main thread (where signals cannot be caught) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _state["active"]:  # nested (the command line's, then Task.solve's): the outer one holds them
        yield
        return
    before = {s: signal.getsignal(s) for s in SIGNALS}
    _state.update(signal=None, active=1)
    for s in SIGNALS:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
        _state["active"] = 0


def clear() -> None:
    """Forget a recorded signal (after the interrupted solve has been saved and reported)."""
    _state["signal"] = None


@contextmanager
def deferred():
    """Within: a signal is recorded only; the code polls ``requested()`` at safe points."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
