"""Taichi initialisation: float64, chosen architecture and thread count, done once per process;
on the backend that backend.py chose (Taichi or quadrants, which take the same settings)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from . import fpenv
from ..io.atomic import check_writable_folder, private_temp_folder
from .backend import ti
from .threads import check_threads
from ..errors import InputError

GPU_BLOCK = 32  # threads per block on a GPU: one warp (the gpu layout of solver/layout.py)

_current: tuple | None = None
_cache_checked: Path | bool | None = None  # cache_folder()'s answer, once found


def cache_folder() -> Path | None:
    """The folder for Taichi's offline kernel cache, checked once: Taichi's own
    (~/.cache/taichi/ticache, or TI_OFFLINE_CACHE_FILE_PATH) if it can be written. Where it
    cannot (HOME=/dev/null, a read-only home), Taichi crashes at exit writing there, with or
    without the cache; so say so in one line on stderr and use a folder of this user's in the
    temporary folder instead, or None (no cache) if that cannot be written either."""
    global _cache_checked
    if _cache_checked is None:
        own = Path(os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or ti.lang.impl.default_cfg().offline_cache_file_path)
        try:
            _cache_checked = check_writable_folder(own)
        except OSError as exc:
            _cache_checked = private_temp_folder("taichi-rods-ticache") or False
            instead = f"using {_cache_checked}" if _cache_checked else "running without a kernel cache"
            sys.stderr.write(f"warning: Taichi's kernel cache folder {own} cannot be written ({exc.strerror or exc}); "
                             f"{instead} (set TI_OFFLINE_CACHE_FILE_PATH to choose one)\n")
    return _cache_checked or None


def init(arch: str | None = "cpu", threads: int | None = None) -> None:
    """Initialise Taichi for float64 on `arch` ("cpu" or "cuda") with `threads` CPU threads;
    arch None keeps the architecture already initialised (cpu if none).

    Re-initialises (and so recompiles kernels) only when the architecture or an explicitly
    given thread count changes.
    """
    global _current
    if arch is None:
        arch = _current[0] if _current is not None else "cpu"
    if arch not in ("cpu", "cuda"):
        raise InputError(f"arch: got {arch!r}; allowed: 'cpu' or 'cuda'")
    check_threads(threads, "threads")
    key = (arch, threads)
    if _current is not None and _current[0] == arch and threads in (None, _current[1]):
        return  # already initialised; threads=None keeps the current thread count
    if _current is not None:
        ti.reset()
    cache = cache_folder()
    kwargs = {"default_fp": ti.f64, "log_level": ti.WARN, "offline_cache": cache is not None}
    if cache is not None:
        kwargs["offline_cache_file_path"] = str(cache)
    if threads is not None:
        kwargs["cpu_max_num_threads"] = threads
    if arch == "cuda":
        ti.init(arch=ti.cuda, default_gpu_block_dim=GPU_BLOCK, **kwargs)  # why: solver/layout.py
        if ti.lang.impl.current_cfg().arch != ti.cuda:
            _current = None
            raise RuntimeError("arch 'cuda' requested but no CUDA device is available")
    else:
        ti.init(arch=ti.cpu, **kwargs)
    fpenv.restore()  # ti.init leaves this thread flushing subnormals to zero
    _current = key


def on_cpu() -> bool:
    """Whether Taichi now runs on its CPU backend."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def cpu_threads() -> int:
    """Worker threads of Taichi's CPU backend now (0 on a GPU)."""
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads) if on_cpu() else 0
