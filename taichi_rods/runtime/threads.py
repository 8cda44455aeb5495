"""How many CPU threads a command may ask for here: the cores this process may use, and at most
THREADS_PER_CORE threads on each (thousands of threads on a few cores only slow a run down, and
enough of them exhaust the process table)."""
from __future__ import annotations

import os

from ..errors import InputError

THREADS_PER_CORE = 4  # --threads may ask for at most this many threads per core this process may use


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def max_threads() -> int:
    """The most CPU threads a command may ask for here."""
    return THREADS_PER_CORE * available_cores()


def check_threads(threads: int | None, label: str = "--threads") -> int | None:
    """threads, if None (all cores) or an integer in 1..max_threads(); else InputError."""
    if threads is None:
        return None
    top = max_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= top:
        raise InputError(f"{label}: got {threads!r}; allowed range 1..{top} ({THREADS_PER_CORE} x the "
                         f"{available_cores()} core(s) this process may use)")
    return threads
