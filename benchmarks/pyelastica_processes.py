"""PyElastica on a batch as its users run one on several cores: one process per core, each with
its share of the batch on one numba thread, all stepping at once.

PyElastica 1.0.0's kernels are serial numba (no prange), and one process with 2 numba threads
runs slower than with 1; a batch of independent rods on 2 cores is two processes. Each process
builds its share (`PyElasticaRun` of the same workload with fewer rods), compiles, and calibrates
a step count; the parent takes the smallest count, so every process times the same steps, and
each timed repeat starts at a barrier. The batch's rate in a repeat is all processes' element
steps over the wall time of the slowest one; the row gives the median over the repeats.
"""
from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import time

import numpy as np

from . import workloads as W


def shares(batch: int, processes: int) -> list[int]:
    """How a batch splits over processes: as evenly as it can, none empty."""
    n = max(1, min(int(processes), int(batch)))
    return [batch // n + (1 if k < batch % n else 0) for k in range(n)]


def _worker(w: W.Workload, plan, barrier, conn) -> None:
    """One process: build, compile, calibrate, then time `plan.repeats` repeats of the count the
    parent sends; sends (build_s, compile_s, k), then each repeat's wall time."""
    from .runner import PyElasticaCase, calibrate, set_numba_threads

    set_numba_threads(1)
    case = PyElasticaCase(w, "cpu", 1)
    t0 = time.perf_counter()
    case.step(1)
    compile_s = time.perf_counter() - t0
    k = plan.fixed_steps if w.fixed_steps else calibrate(case, plan)
    conn.send((case.build_s, compile_s, k))
    k = conn.recv()
    for _ in range(plan.warmup_launches):
        case.step(k)
    walls = []
    for _ in range(max(plan.repeats, 1)):
        barrier.wait()
        t0 = time.perf_counter()
        case.step(k)
        walls.append(time.perf_counter() - t0)
    conn.send(walls)
    conn.close()


def measure(w: W.Workload, processes: int, plan) -> dict:
    """The JSON row of PyElastica on workload `w` split over `processes` concurrent processes."""
    parts = shares(w.batch, processes)
    ctx = mp.get_context("spawn")  # a fresh interpreter each, as a user's second process is
    barrier = ctx.Barrier(len(parts))
    procs, conns = [], []
    env_before = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"  # read by each child's numba at import
    try:
        for n in parts:
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(dataclasses.replace(w, batch=n), plan, barrier, child), daemon=True)
            p.start()
            procs.append(p)
            conns.append(parent)
    finally:
        if env_before is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = env_before
    try:
        first = [c.recv() for c in conns]
        k = min(f[2] for f in first)
        for c in conns:
            c.send(k)
        walls = np.array([c.recv() for c in conns])  # (processes, repeats)
    finally:
        for p in procs:
            p.join(timeout=60)
            if p.is_alive():
                p.kill()
    per_repeat = walls.max(axis=0)  # the batch is done when its slowest share is
    med = float(np.median(per_repeat))
    steps_per_s = k / med
    return {
        "workload": w.workload, "code": "pyelastica", "n_elements": w.n_elements, "batch": w.batch,
        "arch": "cpu", "threads": len(parts), "processes": len(parts), "numba_threads": 1,
        "rods_per_process": parts,
        "steps_per_s": steps_per_s, "element_steps_per_s": steps_per_s * w.element_count,
        "compile_s": float(max(f[1] for f in first)), "build_s": float(max(f[0] for f in first)),
        "dt_s": w.dt_s, "sbt": bool(w.viscosity_pa_s), "swimmer_model": w.swimmer_model,
        "steps_per_repeat": k, "repeats": len(per_repeat),
        "wall_s_median": med, "wall_s_min": float(per_repeat.min()), "wall_s_max": float(per_repeat.max()),
        "spread": float((per_repeat.max() - per_repeat.min()) / med),
        "process_wall_s_median": [float(np.median(r)) for r in walls],
        "note": "PyElastica as a batch runs on several cores: one process per core, each with its share of "
                "the batch on one numba thread, stepping at once; rate = the batch's element-steps over the "
                "slowest process's wall time",
    }
