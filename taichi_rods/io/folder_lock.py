"""One writer per output folder: `simulate`, `sweep`, `validate` and `report` hold an exclusive
lock on OUT/.taichi-rods.lock for as long as they may write there, so that two runs with the same
--out cannot interleave their files. The lock is fcntl.flock on an open file: the kernel drops it
when the process ends, however it ends (kill -9 included), so a stale lock file never blocks.
The file holds the pid and command of its holder, for the refusal's message."""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

from ..errors import InputError, shown

LOCK_NAME = ".taichi-rods.lock"


class FolderBusy(InputError):
    """Another process holds the folder's lock."""


class FolderLock:
    """`with FolderLock(folder, "simulate"):` holds folder's lock or raises FolderBusy at once
    (never waits). The folder must exist and be writable (atomic.check_writable_folder)."""

    def __init__(self, folder: str | os.PathLike, command: str):
        self.folder = Path(folder)
        self.command = command
        self._fd: int | None = None

    @property
    def path(self) -> Path:
        return self.folder / LOCK_NAME

    def acquire(self) -> "FolderLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"--out {self.folder}: cannot lock it ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise FolderBusy(f"--out {self.folder}: in use by another run ({holder}); wait for it to end, "
                             "or choose another --out") from None
        except OSError as exc:
            os.close(fd)
            raise InputError(f"--out {self.folder}: cannot lock it ({exc.strerror or exc})") from None
        try:  # who holds it, for the refusal of the next; a full disk only loses the message
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()}: taichi-rods {self.command}\n".encode())
        except OSError:
            pass
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
            except OSError:
                pass
            os.close(self._fd)  # closing the descriptor drops the lock
            self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> bool:
        self.release()
        return False


def _read_holder(fd: int) -> str:
    """What the lock file says of its holder ("pid N: taichi-rods CMD"), or that it says nothing."""
    try:
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return shown(text, quote=False) if text else "a process that has not yet written its pid"
