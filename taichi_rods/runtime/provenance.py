"""Where a result came from: code version, tree state, the kernels' backend, package versions,
machine, threads."""
from __future__ import annotations

import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

_PACKAGES = ("taichi-rods", "taichi", "quadrants", "numpy", "scipy", "pandas", "matplotlib", "pyelastica", "numba")


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def cpu_name() -> str:
    """The CPU model name from /proc/cpuinfo where there is one, else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def backend() -> dict[str, str]:
    """The language the kernels ran on (taichi_rods/runtime/backend.py): {"name": "taichi" or "quadrants",
    "version": ...}; importing it imports that backend."""
    from . import backend as chosen

    return chosen.describe()


def collect(threads: int | None = None) -> dict:
    """A JSON-ready provenance record."""
    status = _git("status", "--porcelain")
    return {
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": None if status is None else bool(status),
        "backend": backend(),
        "python": sys.version.split()[0],
        "packages": package_versions(),
        "cpu": cpu_name(),
        "cpu_count": os.cpu_count(),
        "threads": threads,
        "platform": platform.platform(),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
