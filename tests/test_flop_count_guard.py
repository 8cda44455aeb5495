"""The bench's flop count is made from the step's own source (benchmarks/flops.py,
benchmarks/flop_trace.py): the traced stages give the kernel's own values for a step, their
counting follows its convention, and the peak-fraction bar holds only while the counted sequence
of stages is the one both kernels run."""
import numpy as np
import pytest

from taichi_rods import runtime
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine, Tabulated
from taichi_rods.solver import stages
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.swimmer.build import build_full, build_reduced
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods_benchmarks import flop_trace, flops
from taichi_rods_benchmarks.runner import PEAK_BAR, bars


def peak_bar(limit):
    return [b for b in bars([], {}, [2], limit) if "FMA peak" in b["bar"]][0]


def test_a_count_of_other_sources_fails_the_peak_bar():
    _, key, need = PEAK_BAR
    fast = {f"fraction_{key}": 2 * need, f"fraction_{key}_threads": 2}
    assert peak_bar({**fast, "flops": {"count_matches_kernel_source": True}})["pass"] is True
    stale = peak_bar({**fast, "flops": {"count_matches_kernel_source": False}})
    assert stale["pass"] is False and stale["count_matches_kernel_source"] is False
    assert peak_bar({f"fraction_{key}": 0.5 * need, "flops": {"count_matches_kernel_source": True}})["pass"] is False


def test_the_counted_sequence_is_each_kernels_and_a_different_one_is_not(monkeypatch):
    assert flops.sequence_matches_kernels()
    for kernel in flops.KERNELS:
        assert set(flops.stage_calls(kernel)) >= set(flops.COUNTED_STEP)
    dropped = tuple(s for s in flops.COUNTED_STEP if s != "bending_and_twisting_couples")
    monkeypatch.setattr(flops, "COUNTED_STEP", dropped)
    assert not flops.sequence_matches_kernels()
    monkeypatch.undo()
    first, second, *rest = flops.COUNTED_STEP
    monkeypatch.setattr(flops, "COUNTED_STEP", (second, first, *rest))
    assert not flops.sequence_matches_kernels()


def test_counting_follows_the_convention():
    ns = flop_trace.rebound(stages)
    with flop_trace.counting() as tally:
        p = [flop_trace.Counted(v) for v in (1.0, 2.0, 3.0)]
        r = [flop_trace.Counted(v) for v in (-1.0, 0.5, 4.0)]
        got = ns.cross3(p, r)
        assert [g.v for g in got] == list(np.cross([1.0, 2.0, 3.0], [-1.0, 0.5, 4.0]))
        assert tally.flops == 9  # 6 multiplies, 3 subtractions
        ns.cross3(p, r)
        assert tally.flops == 9  # the same subexpressions again: counted once
        assert ns.dot3(p, r).v == 12.0 and tally.flops == 14
        one, zero = p[0] * 1.0, p[1] + 0.0
        assert one is p[0] and zero is p[1] and p[2] * 0.0 == 0.0 and tally.flops == 14  # folded
        ns.segment_length(p)
        assert tally.flops == 14 + 5 + 1 + 1  # |p|^2 (5), sqrt, + TINY
        assert tally.by_kind["sqrt"] == 1


def _tails() -> Model:
    systems = []
    for k in range(2):
        s = System()
        rod = s.add_rod(cantilever_tail(length_m=1e-3, width_m=100e-6, thickness_m=10e-6, n_elements=12,
                                        youngs_modulus_pa=1.7e6, density_kg_m3=965.0))
        if k == 0:
            s.clamp(rod, 0)
        else:
            s.prescribe_end(rod, 0, Sine(20e-6, 40.0), direction=(0.0, 0.0, 1.0))
        s.add_slender_body_drag(rod, 1e-3)
        s.add_stokes_sphere(rod, -1, 30e-6, 1e-3)
        s.add_point_force(rod, -1, (0.0, 1.0, 0.3), Tabulated(0.0, 2e-3, (0.0, 2e-9)))
        s.set_damping(30.0)
        systems.append(s)
    return Model.stack(systems)


@pytest.mark.parametrize("build", ["tails", "reduced", "full"])
def test_the_traced_step_gives_the_kernels_values(build):
    """One step traced from a state the kernel reached agrees with the kernel's own step from it:
    the count is of the arithmetic that runs (S1, S2, S8, S9, ends, point forces; joints; muscles
    and contact)."""
    runtime.init("cpu", 1)
    if build == "tails":
        model, dt, system = _tails(), 2e-7, 1
    else:
        d = SwimmerDesign()
        model = Model.stack([(build_full if build == "full" else build_reduced)(d)[0]])
        dt, system = None, 0
    sim = Simulator(model, dt or stable_dt(model), use_lanes=False)
    sim.advance(300)
    before = sim.state.copy()
    traced = flops.count_step(model, "per system", system, sim.dt_s, state=before, one_launch=True)
    sim.advance(1)
    for name in ("x", "v", "q", "w"):
        got, want = traced["state"][name], getattr(sim.state, name)[system]
        scale = np.abs(want).max()
        assert scale > 0.0, name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * scale, err_msg=name)
    assert traced["flops"] > 0 and traced["per_stage"]["strains_and_internal_forces"] > 0
    if build == "reduced":
        assert traced["per_stage"]["joint_forces"] > 0
    if build == "full":
        assert traced["per_stage"]["muscle_forces"] > 0 and traced["per_stage"]["contact_forces"] > 0
