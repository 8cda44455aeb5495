"""One system split across two CPU threads (partition.py, kernels.Part): every node, element
and Voronoi region is advanced by exactly one thread, and the split run is the unsplit run to round-off."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from taichi_rods import runtime
from taichi_rods.errors import InputError
from taichi_rods.solver.partition import auto_parts, partition
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.swimmer.build import build
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.model.system import Model


def full_swimmer() -> Model:
    """The full two-tail swimmer: seven rods with joints, muscle, contact, a Stokes sphere,
    slender body theory and prescribed ends, 8-element tails to keep it short."""
    return Model.stack(build(SwimmerDesign(swimmer_model="full", tail_elements=8))[0])


@pytest.mark.parametrize("n_parts", [1, 2, 3, 7])
def test_partition_gives_every_node_element_and_region_one_owner(n_parts):
    m = full_swimmer()
    rows = partition(m.elem_rod, m.vor_left, m.n_nodes, n_parts)
    n_lo, n_hi, e_lo, e_hi, e_ext, k_lo, k_hi = rows.T
    for lo, hi, total in ((n_lo, n_hi, m.n_nodes), (e_lo, e_hi, m.n_elements)):
        assert lo[0] == 0 and hi[-1] == total and np.array_equal(lo[1:], hi[:-1]) and np.all(hi > lo)
    node_of_element = np.arange(m.n_elements) + m.elem_rod
    for p in range(n_parts):
        own_nodes = set(range(n_lo[p], n_hi[p]))
        # every element with a node here is in the part's element loop
        touching = {e for e in range(m.n_elements) if {node_of_element[e], node_of_element[e] + 1} & own_nodes}
        assert touching <= set(range(e_ext[p], e_hi[p]))
        # every Voronoi region that bends one of its elements is in its Voronoi loop
        own_elements = set(range(e_lo[p], e_hi[p]))
        bending = {k for k, el in enumerate(m.vor_left) if {el, el + 1} & own_elements}
        assert bending == set(range(k_lo[p], k_hi[p]))


def test_parts_follow_the_spare_threads():
    assert auto_parts(batch=1, n_elements=1000, threads=2) == 2
    assert auto_parts(batch=2, n_elements=1000, threads=2) == 1
    assert auto_parts(batch=1, n_elements=1000, threads=8) == 8
    assert auto_parts(batch=1, n_elements=1000, threads=64) == 8
    assert auto_parts(batch=3, n_elements=1000, threads=8) == 2
    assert auto_parts(batch=1, n_elements=30, threads=2) == 1  # too small to pay for the barriers


def test_bad_part_counts_are_refused_by_name():
    m = full_swimmer()
    dt = 0.9 * stable_dt(m)
    with pytest.raises(InputError, match="parts"):
        Simulator(m, dt, threads=2, parts=3)  # more parts than threads: they could not all run at once
    with pytest.raises(InputError, match="parts"):
        Simulator(m, dt, threads=2, parts=0)
    with pytest.raises(InputError, match="parts"):
        Simulator(Model.stack([build(SwimmerDesign(swimmer_model="full", tail_elements=8))[0]] * 2), dt,
                  threads=2, parts=2)
    with pytest.raises(InputError, match="parts"):
        partition(m.elem_rod, m.vor_left, m.n_nodes, m.n_elements + 1)


@pytest.mark.slow  # parts spin at barriers: minutes where other jobs share the cores
def test_split_run_is_the_unsplit_run_to_round_off():
    """The parts add the same terms in the same order as one thread does; only the two element
    lengths a part recomputes at its boundary may round differently (fast-math contraction), so
    the records agree to round-off: states, velocities and directors, through every kind of
    force in the kernel."""
    m = full_swimmer()
    dt = 0.9 * stable_dt(m)
    runs = []
    for parts in (1, 2):
        sim = Simulator(m, dt, threads=2, parts=parts)
        assert sim.parts == parts
        rec = sim.run(n_steps=3000, record_every=500, record_directors=True)
        runs.append((rec, sim.state.x.copy(), sim.state.w.copy()))
    (r1, x1, w1), (r2, x2, w2) = runs
    assert np.abs(x1 - m.positions).max() > 1e-9  # it moved: the muscle pulled

    def agree(a, b):
        return np.abs(a - b).max() <= 1e-12 * np.abs(a).max()

    assert agree(r1.positions_m, r2.positions_m)
    assert agree(r1.velocities_m_per_s, r2.velocities_m_per_s)
    assert agree(r1.directors, r2.directors)
    assert agree(x1, x2) and agree(w1, w2)
    assert runtime.cpu_threads() == 2


@pytest.mark.slow  # parts spin at barriers: minutes where other jobs share the cores
def test_split_run_that_goes_unstable_stops_on_every_thread():
    """A NaN on one thread must stop both (a thread left waiting would hang the launch): run in
    a child process with a time limit."""
    script = textwrap.dedent("""
        from taichi_rods.model.builders import cantilever_tail
        from taichi_rods.errors import InstabilityError
        from taichi_rods.solver.simulator import Simulator
        from taichi_rods.solver.stability import stable_dt
        from taichi_rods.model.system import Model, System
        from taichi_rods.model.waveforms import Sine
        s = System()
        s.prescribe_end(s.add_rod(cantilever_tail(length_m=1e-3, width_m=100e-6, thickness_m=10e-6,
                                                  n_elements=60, youngs_modulus_pa=1.7e6, density_kg_m3=965.0)),
                        -1, Sine(10e-6, 100.0), (0, 0, 1), hold_directors=False)
        m = Model.stack(s)
        sim = Simulator(m, 4.0 * stable_dt(m), allow_unstable_dt=True, threads=2, parts=2)
        try:
            sim.run(n_steps=200000, record_every=10)
        except InstabilityError as err:
            print("STOPPED", err.step, err.records.times_s.size)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    words = out.stdout.split()
    assert "STOPPED" in words
    step, kept = int(words[words.index("STOPPED") + 1]), int(words[words.index("STOPPED") + 2])
    assert step > 0 and kept == (step - 1) // 10
