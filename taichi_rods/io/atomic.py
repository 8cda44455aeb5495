"""Atomic file writes: a reader sees the old file or the whole new one, never a partial file,
even after a crash or kill -9 (the data is on disk before the rename that publishes it).
`Staged` does the same for a set of files: none is published until all are written, so a write
that fails part way (a full disk, ENOSPC; a file size limit, EFBIG) leaves the earlier set whole."""
from __future__ import annotations

import glob
import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Iterable


def _tmp_prefix(name: str) -> str:
    return f".{name}."


def _stage(path: Path, write: Callable[[BinaryIO], None]) -> str:
    """write(file) into a temporary file beside path, fsynced, mode 0644; its name. Nothing is
    left behind if writing fails."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_tmp_prefix(path.name), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide results from other users
    except BaseException:
        _unlink_quietly(tmp)
        raise
    return tmp


def _unlink_quietly(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call write(file) on a temporary file in path's folder, fsync it, then os.replace it onto
    path (and fsync the folder, so the rename itself survives a crash)."""
    with Staged() as staged:
        staged.write(path, write)
        staged.commit()
    return Path(path)


class Staged:
    """Files written together: `write(path, fn)` writes each to a temporary file beside it
    (fsynced); `commit()` then renames them into place in the order written, and `remove(path)`
    deletes an older file at that point of the order. Renames need no space, so once every file
    is written, publishing cannot fail for lack of it. Leaving the `with` block without commit
    (an exception) removes the temporary files and touches nothing else."""

    def __init__(self):
        self._steps: list[tuple[str | None, Path]] = []  # (temporary file or None to remove, target)

    def write(self, path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
        path = Path(path)
        self._steps.append((_stage(path, write), path))
        return path

    def remove(self, path: str | os.PathLike) -> None:
        self._steps.append((None, Path(path)))

    def commit(self) -> None:
        folders = []
        while self._steps:
            tmp, path = self._steps[0]
            if tmp is None:
                path.unlink(missing_ok=True)
            else:
                os.replace(tmp, path)
            self._steps.pop(0)
            if path.parent not in folders:
                folders.append(path.parent)
        for folder in folders:
            _fsync_dir(folder)

    def discard(self) -> None:
        for tmp, _ in self._steps:
            if tmp is not None:
                _unlink_quietly(tmp)
        self._steps = []

    def __enter__(self) -> "Staged":
        return self

    def __exit__(self, *exc) -> bool:
        self.discard()
        return False


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform or file system that cannot open folders
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_leftovers(folder: str | os.PathLike, names: Iterable[str]) -> list[Path]:
    """Delete the temporary files that write_atomic left in folder for these file names when a
    process was killed mid-write (kill -9 runs no cleanup). Only call it where no other process
    is writing the same files. Returns what was removed."""
    folder = Path(folder)
    removed = []
    for name in names:
        for tmp in folder.glob(glob.escape(_tmp_prefix(name)) + "*.tmp"):
            if tmp.is_file() and not tmp.is_symlink():
                tmp.unlink(missing_ok=True)
                removed.append(tmp)
    return removed


def check_writable_folder(folder: str | os.PathLike) -> Path:
    """Create folder if needed and prove that files can be written in it; raises OSError otherwise."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".write-test.", suffix=".tmp")
    os.close(fd)
    os.unlink(tmp)
    return folder


def private_temp_folder(name: str) -> Path | None:
    """TMPDIR/<name>-<uid>, made if needed, if it is a writable folder of this user's (not a link
    another user planted); else None. For caches where the home folder cannot be written."""
    folder = Path(tempfile.gettempdir()) / f"{name}-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        if folder.is_symlink() or folder.stat().st_uid != os.getuid():
            return None
        return check_writable_folder(folder)
    except OSError:
        return None
