"""Checks every command makes of its options before any work: --threads within what the machine
can run, --out a folder that can be written, and no output that would replace one of the inputs."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from .atomic import check_writable_folder
from .errors import InputError
from .partition import available_cores

THREADS_PER_CORE = 4  # --threads may ask for at most this many threads per core this process may use


def max_threads() -> int:
    """The most CPU threads a command may ask for here."""
    return THREADS_PER_CORE * available_cores()


def check_threads(threads: int | None, label: str = "--threads") -> int | None:
    """threads, if None (all cores) or an integer in 1..max_threads(); else InputError. Thousands of
    threads on a few cores only slow a run down, and enough of them exhaust the process table."""
    if threads is None:
        return None
    top = max_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= top:
        raise InputError(f"{label}: got {threads!r}; allowed range 1..{top} ({THREADS_PER_CORE} x the "
                         f"{available_cores()} core(s) this process may use)")
    return threads


def check_out(out_dir: str | os.PathLike, label: str = "--out") -> Path:
    """Create out_dir if needed and prove it writable; else InputError naming it and why."""
    try:
        return check_writable_folder(out_dir)
    except OSError as exc:
        raise InputError(f"{label} {out_dir}: cannot write there ({exc.strerror or exc})") from None


def check_not_overwritten(out_dir: str | os.PathLike, names: Iterable[str],
                          inputs: Iterable[str | os.PathLike | None], label: str = "--out") -> None:
    """Refuse an out_dir where one of the files a command writes (names) is one of its inputs, such
    as `simulate design.toml --out .` in the design's own folder: a user's file is never replaced."""
    out = Path(out_dir).resolve()
    for given in inputs:
        if given is None:
            continue
        path = Path(given).resolve()
        if path.parent == out and path.name in set(names):
            raise InputError(f"{label} {out_dir}: would overwrite the input {given} with this run's {path.name}; "
                             "choose another --out")
