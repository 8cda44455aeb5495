"""Conversions (S3-S4, S8-S10) and the error paths: bad input is refused naming the field,
an unstable run stops naming where and when and keeps its records."""
import math

import numpy as np
import pytest

from taichi_rods.model import geometry
from taichi_rods.errors import InputError, InstabilityError
from taichi_rods.model.rod import Rod
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import GaussianPulseTrain, Sine, Tabulated, Triangle

from conftest import E_PDMS, THICKNESS, WIDTH


def test_rectangular_beam_conversion_keeps_area_and_bending_stiffness():
    r, e_rod = geometry.rectangular_beam_to_rod(WIDTH, THICKNESS, E_PDMS)
    assert math.pi * r**2 == pytest.approx(WIDTH * THICKNESS, rel=1e-14)
    assert e_rod * math.pi * r**4 / 4 == pytest.approx(E_PDMS * WIDTH * THICKNESS**3 / 12, rel=1e-14)
    assert r == pytest.approx(17.841e-6, rel=1e-4)  # sqrt(1e-9 / pi)


def test_drag_sperm_and_reynolds_formulas():
    zeta = geometry.slender_body_perpendicular_drag(1.15e-3, 1e-3, 17.841e-6)
    assert zeta == pytest.approx(4 * math.pi * 1.15e-3 / math.log(1e-3 / 17.841e-6))
    ei = E_PDMS * WIDTH * THICKNESS**3 / 12
    sp = geometry.sperm_number(1e-3, ei, zeta, 4.2)
    assert sp == pytest.approx(1e-3 * (zeta * 2 * math.pi * 4.2 / ei) ** 0.25)
    assert geometry.frequency_reynolds_number(993, 20e-6, 4.2, 1e-3, 1.15e-3) == pytest.approx(7.25e-2, rel=1e-3)
    assert geometry.stokes_drag_coefficient(1.15e-3, 0.5e-3) == pytest.approx(6 * math.pi * 1.15e-3 * 0.5e-3)


@pytest.mark.parametrize("field, kwargs, message", [
    ("radius", {"radius_m": -1e-6}, "rod.radius_m"),
    ("density", {"density_kg_m3": float("nan")}, "rod.density_kg_m3"),
    ("modulus", {"youngs_modulus_pa": 0.0}, "rod.youngs_modulus_pa"),
    ("length", {"length_m": -1.0}, "rod.length_m"),
    ("elements", {"n_elements": 1}, "rod.n_elements"),
    ("radius shape", {"radius_m": np.ones(3) * 1e-5}, "rod.radius_m: expected a scalar or shape (10,)"),
])
def test_bad_rod_fields_are_refused_by_name(field, kwargs, message):
    args = {"n_elements": 10, "length_m": 1e-3, "radius_m": 1e-5, "density_kg_m3": 965.0, "youngs_modulus_pa": 1e6}
    args.update(kwargs)
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Rod.straight(**args)


def test_bad_positions_shape_and_bad_waveforms_are_refused():
    with pytest.raises(InputError, match="positions"):
        Rod.from_centerline(np.zeros((5, 2)), radius_m=1e-5, density_kg_m3=1.0, youngs_modulus_pa=1.0)
    with pytest.raises(InputError, match="Sine.frequency_hz"):
        Sine(1e-6, -2.0)
    with pytest.raises(InputError, match="Tabulated.values"):
        Tabulated(0.0, 1e-3, (1.0,))
    with pytest.raises(InputError, match="times_s: must be strictly increasing"):
        Tabulated.from_series([0.0, 2.0, 1.0], [0.0, 1.0, 2.0])


def _rod(n=10):
    return Rod.straight(n_elements=n, length_m=1e-3, radius_m=17.8e-6, density_kg_m3=965.0, youngs_modulus_pa=1.78e5)


def test_system_errors_name_the_field():
    s = System()
    i = s.add_rod(_rod())
    with pytest.raises(InputError, match="node: got 11"):
        s.add_point_force(i, 11, (0, 0, 1), Sine(1e-9, 1.0))
    with pytest.raises(InputError, match="rod: got 3"):
        s.clamp(3)
    with pytest.raises(InputError, match="direction: must be a non-zero"):
        s.prescribe_end(i, 0, Sine(1e-6, 1.0), (0, 0, 0))
    with pytest.raises(InputError, match="end: got 4"):
        s.prescribe_end(i, 4, Sine(1e-6, 1.0), (0, 0, 1))
    other = System()
    other.add_rod(_rod(12))
    with pytest.raises(InputError, match=r"systems\[1\]: shape differs"):
        Model.stack([s, other])


def test_time_step_above_estimate_is_refused_with_the_estimate():
    s = System()
    s.clamp(s.add_rod(_rod()), 0)
    model = Model.stack(s)
    estimate = stable_dt(model)
    with pytest.raises(InputError, match=f"stable time step estimate {estimate:.3g} s"):
        Simulator(model, 1.5 * estimate)
    Simulator(model, 1.5 * estimate, allow_unstable_dt=True)  # the explicit override


def test_stable_time_step_estimate_is_tight():
    """At the estimate the rod runs; at 1.3x it blows up: the estimate is neither loose nor wrong."""
    s = System()
    s.prescribe_end(s.add_rod(_rod(20)), 0, Sine(10e-6, 100.0), (0, 0, 1))
    model = Model.stack(s)
    estimate = stable_dt(model)
    Simulator(model, estimate).run(n_steps=40000, record_every=40000)
    with pytest.raises(InstabilityError):
        Simulator(model, 1.3 * estimate, allow_unstable_dt=True).run(n_steps=40000, record_every=40000)


def test_instability_names_rod_step_time_and_keeps_records():
    s = System()
    s.prescribe_end(s.add_rod(Rod.straight(n_elements=10, length_m=1e-3, radius_m=17.8e-6, density_kg_m3=965.0,
                                           youngs_modulus_pa=1.78e5, name="tail")), 0, Sine(10e-6, 100.0), (0, 0, 1))
    model = Model.stack(s)
    sim = Simulator(model, 4.0 * stable_dt(model), allow_unstable_dt=True)
    with pytest.raises(InstabilityError) as info:
        sim.run(n_steps=100000, record_every=1)
    err = info.value
    assert err.rod == "tail" and err.step > 0
    assert err.time_s == pytest.approx(err.step * sim.dt_s)
    assert f"step {err.step}" in str(err) and "try dt_s <=" in str(err)
    assert err.records.times_s.size == err.step - 1  # every step before the bad one is kept
    assert np.all(np.isfinite(err.records.positions_m))


def test_advance_reports_the_instability_where_and_when_the_kernel_saw_it():
    """advance() (no records) names the same system, rod, node and step as run() on the same
    unstable set-up: the step the kernel wrote, not the end of the launch, and the rod that ran
    away, not the system's first rod (a heavy one that stays stable here)."""
    def unstable():
        s = System()
        s.clamp(s.add_rod(Rod.straight(n_elements=10, length_m=1e-3, radius_m=17.8e-6, density_kg_m3=965e3,
                                       youngs_modulus_pa=1.78e5, name="quiet")), 0)  # heavy: stable at this dt
        s.prescribe_end(s.add_rod(Rod.straight(n_elements=10, length_m=1e-3, radius_m=17.8e-6, density_kg_m3=965.0,
                                               youngs_modulus_pa=1.78e5, name="tail")), 0, Sine(10e-6, 100.0), (0, 0, 1))
        model = Model.stack(s)
        return Simulator(model, 4.0 * stable_dt(model), allow_unstable_dt=True)

    with pytest.raises(InstabilityError) as by_run:
        unstable().run(n_steps=100000, record_every=1000)
    with pytest.raises(InstabilityError) as by_advance:
        unstable().advance(100000)
    a, r = by_advance.value, by_run.value
    assert a.rod == r.rod == "tail"
    assert (a.system, a.node, a.step) == (r.system, r.node, r.step) and 0 < a.step < 100000
    assert a.time_s == r.time_s and f"at step {a.step}" in str(a) and "try dt_s <=" in str(a)


def test_waveform_kernel_matches_numpy_definition():
    """Drive one node by each waveform kind and compare the node's path with the NumPy definition."""
    waves = [Sine(2e-6, 7.0, 0.3, 1e-6), Triangle(3e-6, 5.0), Tabulated.from_series([0, 0.05, 0.1], [0, 4e-6, -1e-6]),
             GaussianPulseTrain(1e-6, 2e-6, 20.0, 5000.0, n_pulses=2)]
    systems = []
    for w in waves:
        s = System()
        s.prescribe_end(s.add_rod(_rod()), 0, w, (0, 1, 0))
        systems.append(s)
    model = Model.stack(systems)
    rec = Simulator(model, 1e-6).run(n_steps=100000, record_every=100)
    for b, w in enumerate(waves):
        np.testing.assert_allclose(rec.positions_m[b, :, 0, 1], w(rec.times_s), rtol=0, atol=1e-15)


def test_interrupted_run_keeps_what_it_computed():
    """Ctrl-C between launches returns the records made so far, flagged as interrupted."""
    s = System()
    s.prescribe_end(s.add_rod(_rod()), 0, Sine(10e-6, 100.0), (0, 0, 1))
    sim = Simulator(Model.stack(s), 1e-6)
    calls = []

    def progress(fraction, time_s):
        calls.append(fraction)
        if len(calls) == 2:
            raise KeyboardInterrupt

    rec = sim.run(n_steps=10_000_000, record_every=100, progress=progress)
    assert rec.interrupted
    assert 0 < rec.times_s.size < 100_000
    np.testing.assert_allclose(rec.times_s, 100e-6 * np.arange(1, rec.times_s.size + 1))
    assert np.all(np.isfinite(rec.positions_m))
    # the simulator's clock stands at the last completed launch, so the run can be resumed
    assert sim.state.time_s == pytest.approx(rec.times_s[-1])


def test_ctrl_c_during_a_run_stops_after_the_current_launch():
    """A real SIGINT mid-run: the launch in flight completes and its records are kept."""
    import os
    import signal

    s = System()
    s.prescribe_end(s.add_rod(_rod()), 0, Sine(10e-6, 100.0), (0, 0, 1))
    sim = Simulator(Model.stack(s), 1e-6)
    sent = []
    before = signal.getsignal(signal.SIGINT)  # Python's default, or SIG_IGN in a background job

    def progress(fraction, time_s):
        if not sent:
            sent.append(time_s)
            os.kill(os.getpid(), signal.SIGINT)

    rec = sim.run(n_steps=10_000_000, record_every=100, progress=progress)
    assert rec.interrupted and rec.times_s.size > 0
    assert sim.state.time_s == pytest.approx(rec.times_s[-1])
    assert signal.getsignal(signal.SIGINT) is before  # handler restored
