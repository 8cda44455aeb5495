"""The runtime layer: the process the kernels run in. `backend` (the only module that imports
Taichi, or its fork quadrants), `initialise` (float64, architecture, threads and the kernel cache,
once per process), `fpenv` (the floating-point environment Taichi leaves behind), `threads` (how
many threads a command may ask for), `memory` (what this process may allocate), `interrupts`
(Ctrl-C and SIGTERM, deferred to the next safe point) and `provenance` (what ran, where, on which
code and backend). `init`, `on_cpu` and `cpu_threads` are `initialise`'s."""
from .initialise import GPU_BLOCK, cpu_threads, init, on_cpu

__all__ = ["GPU_BLOCK", "cpu_threads", "init", "on_cpu"]
