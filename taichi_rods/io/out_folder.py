"""Checks of a command's output folder before any work: --out a folder that can be written, and
no output that would replace one of the command's inputs."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from ..errors import InputError
from .atomic import check_writable_folder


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
