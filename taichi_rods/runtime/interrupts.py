"""Stopping a run from outside: Ctrl-C (SIGINT) and SIGTERM, which `timeout`, docker and SLURM
send before they kill, both stop a run at the end of the current launch and keep what was
computed. A command exits 130 after SIGINT and 143 after SIGTERM (128 + the signal's number).

- `terminate_as_interrupt()` makes SIGTERM raise `Terminated` (a KeyboardInterrupt), so every
  place that keeps its work on Ctrl-C keeps it on SIGTERM too.
- `DeferredInterrupt` (used around launches) turns either signal into a flag instead. A signal
  deferred there stays pending after the work it waited for has finished (its last launch, say),
  until `take_deferred()` acts on it: a loop over several runs stops after the run it came in.
- `exit_code()` and `stopped_by()` say which signal came last.
"""
from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: int | None = None
_deferred = False  # a stop signal a DeferredInterrupt took, not yet acted on


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived; raised where Ctrl-C raises KeyboardInterrupt."""


def note(signum: int) -> None:
    """Remember the last stop signal received."""
    global _received
    _received = signum


def exit_code() -> int:
    """143 if the last stop signal was SIGTERM, else 130 (Ctrl-C)."""
    return 128 + int(signal.SIGTERM) if _received == signal.SIGTERM else 128 + int(signal.SIGINT)


def stopped_by() -> str:
    """'terminated (SIGTERM)' or 'interrupted', for the one line a stopped command prints."""
    return "terminated (SIGTERM)" if _received == signal.SIGTERM else "interrupted"


def take_deferred() -> bool:
    """Whether a stop signal was deferred since the outermost DeferredInterrupt began, and not
    acted on; it is acted on now (the next call says False)."""
    global _deferred
    pending, _deferred = _deferred, False
    return pending


def _raise_terminated(signum, frame):
    note(signum)
    raise Terminated


def terminate_as_interrupt() -> None:
    """From now on SIGTERM raises Terminated in the main thread (no effect in other threads)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)


class DeferredInterrupt:
    """While active (in the main thread), SIGINT and SIGTERM set `requested` instead of raising,
    so a launch and the bookkeeping of its records always complete together."""

    def __init__(self):
        self.requested = False
        self._old: dict = {}

    def __enter__(self):
        global _deferred
        if threading.current_thread() is threading.main_thread():
            if not any(isinstance(getattr(signal.getsignal(s), "__self__", None), DeferredInterrupt)
                       for s in STOP_SIGNALS):
                _deferred = False  # the outermost: a signal left pending by earlier work is forgotten
            for s in STOP_SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def _handler(self, signum, frame):
        global _deferred
        note(signum)
        self.requested = True
        _deferred = True

    def __exit__(self, *exc):
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}
        return False
