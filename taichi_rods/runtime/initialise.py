"""Taichi initialisation: float64, chosen architecture and thread count, done once per process;
on the backend that backend.py chose (Taichi or quadrants, which take the same settings)."""
from __future__ import annotations

from . import fpenv
from .backend import ti
from ..errors import InputError

GPU_BLOCK = 32  # threads per block on a GPU: one warp (the gpu layout of solver/layout.py)

_current: tuple | None = None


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
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise InputError(f"threads: got {threads!r}; allowed: an integer >= 1")
    key = (arch, threads)
    if _current is not None and _current[0] == arch and threads in (None, _current[1]):
        return  # already initialised; threads=None keeps the current thread count
    if _current is not None:
        ti.reset()
    kwargs = {"default_fp": ti.f64, "log_level": ti.WARN, "offline_cache": True}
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
