"""How the fused kernel's parallel loop (kernels.advance) is laid out on each architecture.

Both layouts run the same loop body: one (system, part) advances its nodes and elements through
every step of a launch, serially. They differ only in how many loop iterations a (system, part)
is given, so a system's arithmetic, and its result, is the same in both: the GPU layout run on
the CPU backend gives the CPU layout's results bit for bit (tests/test_layout.py).

"cpu": Taichi 1.7's CPU backend hands a parallel range-for to its threads in tasks of CPU_BLOCK
consecutive iterations (block_dim only applies on GPUs). One iteration per system would put a
batch of up to CPU_BLOCK systems into one task, on one thread. Each (system, part) therefore gets
a whole block of CPU_BLOCK loop iterations, of which the first works and the others fall through: every part
of every system is its own task. Threads left over by a small batch take parts of one system
(partition.py), which meet at spin barriers.

"gpu": a GPU range-for runs every iteration on its own thread, 32 threads to a warp executing
the same instruction. The CPU's block would give each system 512 threads of which one works: one
busy lane in every warp, 1/32 of what the warps could do. Here each system is one iteration, one
thread: 32 consecutive systems share a warp, and since the systems of a batch have the same rods
and loop trip counts they run in lockstep (apart from data-dependent branches such as the
series/trigonometric switch of the rotations). Blocks are one warp (GPU_BLOCK, set in
runtime.init), so that a batch of a few thousand systems spreads over all the multiprocessors
rather than filling a quarter of them four warps at a time. A system is never split across GPU
threads: the parts' spin barriers read a shared counter with plain loads, which the CPU's
coherent caches make safe and a GPU's per-multiprocessor L1 cache does not, and Taichi's only GPU
barrier (ti.simt.block.sync) must be reached by every thread of a block, which parts that stop
on an instability need not do. A GPU therefore fills only with a large batch: a batch smaller
than its thousands of threads leaves most of it idle, and a single system runs on one GPU thread.

The layout is chosen once per process, when the kernel compiles: by the architecture, or by the
environment variable TAICHI_RODS_LAYOUT ("cpu" or "gpu"; read at import) to run the GPU layout
on the CPU backend and so check it without a device. It is not a kernel argument: any change to
the kernel's signature or body can change how the compiled code rounds (an unused template
argument, or an empty static branch before the loop, moved the CPU results at round-off level:
positions by 2e-15 of their size after 4000 steps), and the CPU path is kept bit for bit.
"""
from __future__ import annotations

import os

from ..errors import InputError
from ..runtime.initialise import GPU_BLOCK  # noqa: F401  (threads per block in the gpu layout)

LAYOUTS = ("cpu", "gpu")
ENV = "TAICHI_RODS_LAYOUT"
CPU_BLOCK = 512  # iterations per task of a parallel range-for on Taichi 1.7's CPU backend

_REQUESTED = os.environ.get(ENV, "").strip().lower() or None


def current() -> str:
    """The layout kernels compile with now: TAICHI_RODS_LAYOUT if set, else the architecture's."""
    from .. import runtime

    on_cpu = runtime.on_cpu()
    if _REQUESTED is None:
        return "cpu" if on_cpu else "gpu"
    if _REQUESTED not in LAYOUTS:
        raise InputError(f"{ENV}: got {_REQUESTED!r}; allowed: {', '.join(LAYOUTS)} (or unset)")
    if _REQUESTED == "cpu" and not on_cpu:
        raise InputError(f"{ENV}: 'cpu' needs Taichi's CPU backend (its blocks of {CPU_BLOCK} iterations "
                         "would leave 31 of every 32 GPU threads idle); unset it on a GPU")
    return _REQUESTED


def iterations_per_system() -> int:
    """Loop iterations per (system, part): CPU_BLOCK in the cpu layout, 1 in the gpu layout."""
    return CPU_BLOCK if current() == "cpu" else 1
