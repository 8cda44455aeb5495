"""The kernel loop's layout per architecture (taichi_rods/solver/layout.py): the GPU layout, one loop
iteration per system and never split, run on the CPU backend gives the CPU layout's results bit
for bit, so the only thing a device run adds is the device."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from taichi_rods.solver import layout
from taichi_rods import runtime
from taichi_rods.errors import InputError

ROOT = Path(__file__).resolve().parent.parent

# a batch of tails in fluid with a tip force, and the full swimmer (joints, muscle, contact,
# a Stokes sphere, prescribed ends): every kind of force in the kernel
RUN = textwrap.dedent("""
    import sys
    import numpy as np
    from taichi_rods_benchmarks import workloads as W
    from taichi_rods.errors import InputError
    from taichi_rods.solver.layout import iterations_per_system
    from taichi_rods.solver.simulator import Simulator
    from taichi_rods.solver.stability import stable_dt
    from taichi_rods.swimmer.build import build
    from taichi_rods.swimmer.design import SwimmerDesign
    from taichi_rods.model.system import Model

    def run(model, steps):
        sim = Simulator(model, 0.9 * stable_dt(model), threads=2, parts=1)
        sim.run(n_steps=steps, record_every=steps // 2)
        return sim

    out = {}
    models = {"tails": (Model.stack([W.tail_system(30, W.VISCOSITY_PA_S) for _ in range(3)]), 2000),
              "swimmer": (Model.stack(build(SwimmerDesign(swimmer_model="full", tail_elements=8))[0]), 400)}
    for name, (model, steps) in models.items():
        sim = run(model, steps)
        for key in ("x", "v", "q", "w"):
            out[f"{name}_{key}"] = getattr(sim.state, key)
    out["layout"] = np.array(sim.layout)
    out["iterations"] = np.array(iterations_per_system())  # what the kernel compiled with
    try:  # one system split over the 2 threads: what the cpu layout does with spare threads
        Simulator(Model.stack(W.tail_system(60)), 1e-9, threads=2, parts=2)
        out["split_refused"] = np.array(False)
    except InputError:
        out["split_refused"] = np.array(True)
    np.savez(sys.argv[1], **out)
""")


def _run(tmp_path: Path, name: str, layout_env: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != layout.ENV}
    if layout_env:
        env[layout.ENV] = layout_env
    script = tmp_path / "run.py"
    script.write_text(RUN)
    out = tmp_path / f"{name}.npz"
    done = subprocess.run([sys.executable, str(script), str(out)], cwd=ROOT, env={**env, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.slow  # two processes, each compiling; the CPU layout's run splits a system across threads
def test_the_gpu_layout_on_the_cpu_gives_the_cpu_layouts_results_bit_for_bit(tmp_path):
    cpu = _run(tmp_path, "cpu", None)
    gpu = _run(tmp_path, "gpu", "gpu")
    assert str(cpu["layout"]) == "cpu" and str(gpu["layout"]) == "gpu"
    assert int(cpu["iterations"]) == 512 and int(gpu["iterations"]) == 1
    assert not bool(cpu["split_refused"]) and bool(gpu["split_refused"])  # the gpu layout never splits
    states = [k for k in cpu if k not in ("layout", "iterations", "split_refused")]
    assert len(states) == 8
    for key in states:
        assert np.all(np.isfinite(cpu[key])) and np.any(cpu[key] != 0.0), key
        assert np.array_equal(cpu[key], gpu[key]), key


def test_lanes_per_layout(monkeypatch):
    runtime.init()
    assert layout.current() == "cpu"  # the tests run on Taichi's CPU backend
    assert layout.iterations_per_system() == layout.CPU_BLOCK == 512
    monkeypatch.setattr(layout, "_REQUESTED", "gpu")
    assert layout.current() == "gpu" and layout.iterations_per_system() == 1


def test_an_unknown_layout_is_refused_by_its_variable(monkeypatch):
    runtime.init()
    monkeypatch.setattr(layout, "_REQUESTED", "tpu")
    with pytest.raises(InputError, match=f"{layout.ENV}: got 'tpu'"):
        layout.current()
