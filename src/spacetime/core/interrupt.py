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
import time
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)
NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGALRM: "the time limit"}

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


def request(signum: int = signal.SIGINT) -> None:
    """Stop the solve that runs, as a signal would, from another thread (the editor's worker
    cancels a solve a newer edit replaces): recorded only; the solver sees it at its next
    iteration (``solvers.progress``) and the pipeline ends as on Ctrl-C, "interrupted"."""
    _state["signal"] = signum


def clear() -> None:
    """Forget a request once the solve it stopped has ended (the next one starts afresh)."""
    _state["signal"] = None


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
    watchdog = _Watchdog()
    try:
        yield
    finally:
        watchdog.stop()
        for s, h in before.items():
            signal.signal(s, h)
        _state["active"] = 0


GRACE = 1.5  # s: how long the interpreter may take to see a signal before the process ends anyway


class _Watchdog:
    """Python runs a signal's handler only between bytecodes: a main thread inside one long
    compiled call (CasADi building a very large problem) would not see Ctrl-C until it returns.
    The signal's number also reaches this thread at once (``signal.set_wakeup_fd``); when the
    handler has not run GRACE seconds later, the process ends with one line (nothing to save:
    no solver is iterating, or it would have seen the signal)."""

    def __init__(self):
        self.r, self.w = os.pipe()
        os.set_blocking(self.w, False)
        try:
            self.previous = signal.set_wakeup_fd(self.w, warn_on_full_buffer=False)
        except ValueError:  # (not the main thread of the main interpreter)
            self.previous = None
            os.close(self.r)
            os.close(self.w)
            self.r = None
            return
        self.thread = threading.Thread(
            target=self._watch, args=(self.r,), name="spacetime-interrupt-watchdog", daemon=True
        )
        self.thread.start()

    def _watch(self, fd: int) -> None:
        while True:
            try:
                data = os.read(fd, 16)
            except OSError:
                return
            if not data:
                return
            signums = [b for b in data if b in (int(signal.SIGINT), int(signal.SIGTERM))]
            if not signums:
                continue
            deadline = time.monotonic() + GRACE
            while time.monotonic() < deadline:
                if _state["signal"] is not None or self.r is None:
                    break
                time.sleep(0.02)
            else:
                s = signums[0]
                try:
                    sys.stderr.write(
                        f"\n{name(s)}: stopped at once (the process was inside a step that does not check for "
                        "interrupts, such as building a very large problem); nothing more was saved\n"
                    )
                    sys.stderr.flush()
                finally:
                    os._exit(128 + s)

    def stop(self) -> None:
        if self.r is None:
            return
        signal.set_wakeup_fd(self.previous if self.previous is not None else -1)
        r, self.r = self.r, None
        os.close(self.w)  # the thread reads the end of the pipe and returns
        self.thread.join(1.0)
        os.close(r)


@contextmanager
def time_limit(seconds: float | None):
    """Within (and within ``stop_on_signals``): after ``seconds`` of wall time the solve stops as
    on a signal (SIGALRM, named "the time limit"), at the solver's next iteration. None or 0: no
    limit; outside the main thread (where no timer signal can be caught) it does nothing."""
    if not seconds or threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGALRM, _handler)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, before)
        if _state["signal"] == signal.SIGALRM:  # spent: the next solve within the same signals starts afresh
            _state["signal"] = None


@contextmanager
def deferred():
    """Within: a signal is recorded only; the code polls ``requested()`` at safe points."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
