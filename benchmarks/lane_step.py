"""Time the two step kernels on one thread, side by side: the lane kernel (taichi_rods/solver/lanes.py)
and the one-system-per-thread kernel (taichi_rods/solver/kernels.py), on a batch of the bench's clamped
50-element tails, in ns per element-step of one system.

    python -m taichi_rods_benchmarks.lane_step [BATCH [STEPS]]

The bench (`taichi-rods bench`) measures the whole solver against PyElastica; this isolates the
kernel choice on one core.
"""
import sys
import time

import numpy as np

from taichi_rods import runtime
from taichi_rods.solver.simulator import Simulator
from taichi_rods.model.system import Model
from taichi_rods_benchmarks import workloads as W


def main() -> None:
    batch = int(sys.argv[1]) if len(sys.argv) > 1 else 16
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    runtime.init("cpu", 1)
    model = Model.stack([W.tail_system(50)] * batch)
    dt = W.workload_dt_s(50)
    sims = {"lanes": Simulator(model, dt, use_lanes=True), "per system": Simulator(model, dt, use_lanes=False)}
    rates = {}
    for name, sim in sims.items():
        sim.advance(100)  # compiles
        t0 = time.perf_counter()
        sim.advance(steps)
        rates[name] = (time.perf_counter() - t0) / (steps * batch * model.n_elements) * 1e9
    diff = np.max(np.abs(sims["lanes"].state.x - sims["per system"].state.x)) / W.LENGTH_M
    print(f"batch {batch}, {steps + 100} steps: lanes {rates['lanes']:.2f} ns, per system {rates['per system']:.2f} ns "
          f"per element-step ({rates['per system'] / rates['lanes']:.2f}x); positions apart by {diff:.2e} of L")


if __name__ == "__main__":
    main()
