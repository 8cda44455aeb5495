"""The runtime layer: `backend` (the only module that imports Taichi, or its fork quadrants),
`initialise` (float64, architecture and threads, once per process) and `fpenv` (the
floating-point environment Taichi leaves behind). `init`, `on_cpu` and `cpu_threads` are
`initialise`'s."""
from .initialise import GPU_BLOCK, cpu_threads, init, on_cpu

__all__ = ["GPU_BLOCK", "cpu_threads", "init", "on_cpu"]
