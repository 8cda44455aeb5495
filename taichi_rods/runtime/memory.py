"""How much memory this process may still use, in bytes: the least of the memory the system has
available (/proc/meminfo MemAvailable), what the cgroup's limit leaves (memory.max less
memory.current, cgroup v2, as docker and SLURM set it) and what the address space limit leaves
(ulimit -v, RLIMIT_AS, less this process's size now). None where none of them can be read."""
from __future__ import annotations

import os
import resource
from pathlib import Path

CGROUP = Path("/sys/fs/cgroup")


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # "max": no limit


def _meminfo(key: str, path: Path = Path("/proc/meminfo")) -> int | None:
    try:
        for line in path.read_text().splitlines():
            name, _, rest = line.partition(":")
            if name == key:
                return int(rest.split()[0]) * 1024  # kB
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_left(root: Path = CGROUP) -> int | None:
    limit = _read_int(root / "memory.max")
    if limit is None:
        return None
    return max(0, limit - (_read_int(root / "memory.current") or 0))


def _address_space_left() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    return max(0, soft - (_meminfo("VmSize", Path(f"/proc/{os.getpid()}/status")) or 0))


def available_bytes() -> int | None:
    """The least of the bounds above that can be read, or None."""
    bounds = [b for b in (_meminfo("MemAvailable"), _cgroup_left(), _address_space_left()) if b is not None]
    return min(bounds) if bounds else None


def gib(n_bytes: float) -> str:
    """n_bytes as '3.2 GB' (GiB), for messages."""
    return f"{n_bytes / 2**30:.3g} GB"
