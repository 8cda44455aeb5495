"""Joints, muscle rods (Eqs. S5-S6) and rod-rod contact (Eq. S7) against closed forms."""
import numpy as np
import pytest

from taichi_rods.model.builders import cantilever_tail
from taichi_rods.errors import InputError
from taichi_rods.model.rod import Rod
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import GaussianPulseTrain, Sine, Tabulated

from conftest import E_PDMS, RHO_PDMS, THICKNESS, WIDTH

L = 1.0e-3


def tail(n, length=L, **kw):
    return cantilever_tail(length_m=length, width_m=WIDTH, thickness_m=THICKNESS, n_elements=n,
                           youngs_modulus_pa=E_PDMS, density_kg_m3=RHO_PDMS, **kw)


def constant(value):
    return Tabulated(0.0, 1.0, (value, value))


def settle(system, duration_s=0.1, every=2000):
    sim = Simulator(Model.stack(system), 0.9 * stable_dt(Model.stack(system)))
    return sim, sim.run(duration_s=duration_s, record_every=every)


# -- joints --------------------------------------------------------------------------------------
def spliced_cantilever(n, force, **joint):
    """A 1 mm cantilever cut in two halves of n elements, re-joined by add_joint(**joint), with a
    static tip load; returns the settled records."""
    first = tail(n, length=0.5 * L)
    second = Rod.straight(n_elements=n, length_m=0.5 * L, radius_m=first.radius_m[0], density_kg_m3=RHO_PDMS,
                          youngs_modulus_pa=first.youngs_modulus_pa[0], start_m=first.positions[-1], name="outer")
    s = System()
    a, b = s.add_rod(first), s.add_rod(second)
    s.clamp(a, 0)
    s.add_joint(a, -1, b, 0, **joint)
    s.add_point_force(b, -1, (0.0, 0.0, 1.0), constant(force))
    s.set_damping(800.0)
    return settle(s)[1]


def test_rigid_joint_makes_two_rods_bend_as_one(tail_props):
    """A cantilever cut in two and re-joined deflects under a tip load like the beam formula."""
    force = 1e-10
    n = 12
    # a rotational stiffness EI / D, D the distance between the joined elements' centres, makes the
    # joint stand for exactly the Voronoi region the cut removed
    d = 0.5 * (0.5 * L / (n - 0.5) + 0.5 * L / n)
    rec = spliced_cantilever(n, force, rotational_stiffness_n_m_per_rad=tail_props["EI"] / d)
    tip = rec.positions_m[0, -1, -1, 2]
    expected = force * L**3 / (3.0 * tail_props["EI"])
    assert tip == pytest.approx(expected, rel=0.005)
    # the two rods stay together: the joined nodes meet to within 1e-4 of the deflection
    gap = rec.positions_m[0, -1, n] - rec.positions_m[0, -1, n + 1]
    assert np.linalg.norm(gap) < 1e-4 * expected


def test_default_joint_is_stiffer_than_the_rod_it_replaces(tail_props):
    """The default rotational stiffness (30 EI / l0) acts as a short stiff splice: less deflection
    than the cut rod's Voronoi region, never more."""
    force = 1e-10
    rec = spliced_cantilever(12, force)
    ratio = rec.positions_m[0, -1, -1, 2] / (force * L**3 / (3.0 * tail_props["EI"]))
    assert 0.95 < ratio < 0.99


def test_a_damped_joint_with_an_offset_is_stable_at_the_estimated_step():
    """A joint whose nodes are half an element apart damps element a's rotation through the lever:
    the stable step estimate counts that term (without it this run blows up at 0.3 x the estimate),
    and a run at 0.9 x the estimate under a small tip load stays finite and bends."""
    def overlapped(**joint):
        s = System()
        a, b = (s.add_rod(tail(6, base_m=(x, 0.0, 0.0), name=name)) for name, x in (("a", 0.0), ("b", L)))
        s.clamp(a, 0)
        s.add_joint(a, -1, b, 0, **joint)
        s.add_point_force(b, -1, (0.0, 0.3, 1.0), Tabulated(0.0, 2e-3, (0.0, 2e-12)))
        return Model.stack([s])
    model = overlapped()
    assert np.linalg.norm(model.joint_params[0, 0, 3:6]) > 0.4 * L / 6  # the offset's lever
    assert stable_dt(model) < 0.5 * stable_dt(overlapped(damping_n_s_per_m=0.0))
    rec = Simulator(model, 0.9 * stable_dt(model)).run(n_steps=3000, record_every=500)
    assert np.all(np.isfinite(rec.positions_m)) and np.abs(rec.positions_m[0, -1, -1, 2]) > 0.0


def test_pin_joint_transmits_force_but_no_moment(tail_props):
    """With rigid=False the outer rod hangs from a hinge: a tip load tilts it as a rigid bar, and
    the inner cantilever carries only the shear force (its tip deflects F a^3 / 3 EI)."""
    force = 1e-11
    inner = tail(12, length=0.5 * L)
    outer = Rod.straight(n_elements=6, length_m=0.5 * L, radius_m=inner.radius_m[0], density_kg_m3=RHO_PDMS,
                         youngs_modulus_pa=inner.youngs_modulus_pa[0], start_m=inner.positions[-1], name="outer")
    s = System()
    a, b = s.add_rod(inner), s.add_rod(outer)
    s.clamp(a, 0)
    s.add_joint(a, -1, b, 0, rigid=False)
    # hold the outer rod's far end in z so the hinge carries a known reaction
    s.prescribe_end(b, -1, constant(0.0), (0.0, 0.0, 1.0), hold_directors=False)
    s.add_point_force(b, 0, (0.0, 0.0, 1.0), constant(force))
    s.set_damping(800.0)
    _, rec = settle(s, duration_s=0.2)
    hinge = rec.positions_m[0, -1, 12, 2]
    # the load at the hinge splits: part to the inner cantilever (stiffness 3EI/a^3), part to the
    # outer bar pinned at its far end (no stiffness against a hinge force: all goes to the inner)
    expected = force * (0.5 * L) ** 3 / (3.0 * tail_props["EI"])
    assert hinge == pytest.approx(expected, rel=0.03)


def driven_tail(rotational_stiffness=None):
    parent = Rod.straight(n_elements=4, length_m=0.2e-3, radius_m=100e-6, density_kg_m3=RHO_PDMS,
                          youngs_modulus_pa=E_PDMS, direction=(0.0, 1.0, 0.0), name="parent")
    child = tail(20, base_m=(0.0, 0.2e-3, 0.0))
    s = System()
    p, c = s.add_rod(parent), s.add_rod(child)
    s.clamp(p, 0)
    s.clamp(p, -1)
    amp, turn, f = 5e-6, 0.05, 20.0
    s.add_joint(p, -1, c, 0, drive=Sine(1.0, f), drive_offset_m=(0.0, amp, 0.0), drive_rotation_rad=(0.0, 0.0, turn),
                rotational_stiffness_n_m_per_rad=rotational_stiffness)
    s.add_slender_body_drag(c, 1e-3)
    sim = Simulator(Model.stack(s), 0.9 * stable_dt(Model.stack(s)))
    rec = sim.run(duration_s=1.0 / f, record_every=100, record_directors=True)
    phase = np.sin(2 * np.pi * f * rec.times_s)
    base_error = np.max(np.abs(rec.positions_m[0, :, 5, 1] - child.positions[0, 1] - amp * phase)) / amp
    # the child's first element turned by turn * w(t) about z: its tangent's y component
    turn_error = np.max(np.abs(np.arcsin(rec.directors[0, :, 4, 2, 1]) - turn * phase)) / turn
    return base_error, turn_error, s._joints[0].rotational_stiffness


def test_driven_joint_carries_base_motion_and_rotation():
    """A tail on a driven joint follows the prescribed offset and turn of its parent; what is
    left of the turn's error is the joint's compliance (base moment / kt), so it falls as 1/kt."""
    base_error, turn_error, kt = driven_tail()
    assert base_error < 0.01
    assert turn_error < 0.02
    _, stiffer_error, _ = driven_tail(4.0 * kt)
    assert 0.15 < stiffer_error / turn_error < 0.35


def test_joint_rejects_bad_indices():
    s = System()
    a = s.add_rod(tail(4))
    with pytest.raises(InputError, match="rod"):
        s.add_joint(a, -1, 3, 0)
    with pytest.raises(InputError, match="node"):
        s.add_joint(a, 9, a, 0)
    with pytest.raises(InputError, match="stiffness_n_per_m"):
        s.add_joint(a, -1, a, 0, stiffness_n_per_m=-1.0)


# -- muscle ---------------------------------------------------------------------------------------
def test_pulse_train_series_in_kernel_matches_eq_s6():
    """The kernel's S6 series (with its rest ramp) equals the NumPy one, pulses 1/f apart."""
    wave = GaussianPulseTrain(rest=2e-6, peak=1e-6, frequency_hz=4.2, width_constant_1_per_s2=556.0, ramp_s=0.05)
    s = System()
    i = s.add_rod(tail(4))
    s.prescribe_end(i, 0, wave, (0.0, 0.0, 1.0))
    s.clamp(i, -1)
    model = Model.stack(s)
    sim = Simulator(model, 0.9 * stable_dt(model))
    rec = sim.run(duration_s=0.5, record_every=100)
    z = rec.positions_m[0, :, 0, 2]
    assert np.max(np.abs(z - wave(rec.times_s))) < 1e-18
    peaks = [(n - 0.5) / 4.2 for n in (1, 2)]
    for t in peaks:
        assert wave(t) == pytest.approx(2e-6 + 1e-6 * (1 + np.exp(-556.0 / 4.2**2)), rel=1e-9)
    assert wave(0.0) == pytest.approx(1e-6 * np.exp(-556.0 * (0.5 / 4.2) ** 2), rel=1e-9)
    assert wave(0.025) == pytest.approx(2e-6 * 0.5 + 1e-6 * np.exp(-556.0 * (0.025 - 0.5 / 4.2) ** 2), rel=1e-9)


@pytest.mark.parametrize("muscle_modulus_pa", [1e4, 1e5])
def test_muscle_delivers_f_out_whatever_its_stiffness(muscle_modulus_pa, tail_props):
    """Eq. S5: the muscle's own elasticity is compensated, so a muscle pulling a cantilever's tip
    bends it by F_out L^3 / 3 EI for any E_m (the muscle shortens by different strains)."""
    f_out = 1e-10
    leg = tail(12)
    s = System()
    g = s.add_rod(leg)
    s.clamp(g, 0)
    tip = leg.positions[-1]
    muscle = Rod.straight(n_elements=10, length_m=0.5e-3, radius_m=20e-6, density_kg_m3=1060.0,
                          youngs_modulus_pa=muscle_modulus_pa, start_m=tip, direction=(0.0, 0.0, 1.0),
                          normal=(1.0, 0.0, 0.0), name="muscle")
    m = s.add_rod(muscle)
    s.add_joint(g, -1, m, 0, rigid=False)
    s.prescribe_end(m, -1, constant(0.0), (1.0, 0.0, 0.0), hold_directors=False)
    s.add_muscle(m, GaussianPulseTrain(rest=f_out, peak=0.0, frequency_hz=1.0, width_constant_1_per_s2=1.0))
    s.set_damping(800.0)
    _, rec = settle(s, duration_s=0.15)
    deflection = rec.positions_m[0, -1, 12, 2] - tip[2]
    expected = f_out * L**3 / (3.0 * tail_props["EI"])
    assert deflection == pytest.approx(expected, rel=0.02)
    assert rec.positions_m[0, -2, 12, 2] - tip[2] == pytest.approx(deflection, rel=1e-4)


# -- contact --------------------------------------------------------------------------------------
def crossing_pair(gap_m, speed_m_per_s, contact=True, dt_s=None):
    """Two free rods crossing at right angles, one above the other, the upper moving down."""
    r = 20e-6
    lower = Rod.straight(n_elements=8, length_m=0.4e-3, radius_m=r, density_kg_m3=RHO_PDMS, youngs_modulus_pa=E_PDMS,
                         start_m=(-0.2e-3, 0.0, 0.0), name="lower")
    upper = Rod.straight(n_elements=8, length_m=0.4e-3, radius_m=r, density_kg_m3=RHO_PDMS, youngs_modulus_pa=E_PDMS,
                         start_m=(0.0, -0.2e-3, 2 * r + gap_m), direction=(0.0, 1.0, 0.0), name="upper")
    s = System()
    a, b = s.add_rod(lower), s.add_rod(upper)
    if contact:
        s.add_contact(a, b, stiffness_kg_per_s2=1e3, damping_kg_per_s=0.0)
    model = Model.stack(s)
    sim = Simulator(model, dt_s or 0.5 * stable_dt(model))
    v = np.zeros_like(sim.state.v)
    v[0, model.rod_nodes("upper"), 2] = -speed_m_per_s
    sim.set_state(velocities_m_per_s=v)
    return sim, model, r


def test_crossing_rods_repel_and_conserve_momentum():
    sim, model, r = crossing_pair(gap_m=2e-6, speed_m_per_s=0.05)
    mass = model.node_mass[0]
    rec = sim.run(duration_s=4e-4, record_every=20)
    lower = rec.positions_m[0, :, model.rod_nodes("lower"), 2].mean(axis=1)
    upper = rec.positions_m[0, :, model.rod_nodes("upper"), 2].mean(axis=1)
    separation = upper - lower
    # they touched (overlapped a little) and the upper rod's momentum went to the lower one
    assert separation.min() < 2 * r
    assert separation.min() > 2 * r - 1e-6
    v_lower = rec.velocities_m_per_s[0, -1, model.rod_nodes("lower"), 2] @ mass[model.rod_nodes("lower")]
    assert v_lower / mass[model.rod_nodes("lower")].sum() < -0.02
    p = np.einsum("n,nk->k", mass, rec.velocities_m_per_s[0, -1])
    p0 = mass[model.rod_nodes("upper")].sum() * 0.05
    assert np.all(np.abs(p - np.array([0.0, 0.0, -p0])) < 1e-9 * p0)


def test_rods_pass_through_without_contact_and_feel_nothing_when_apart():
    sim, model, r = crossing_pair(gap_m=2e-6, speed_m_per_s=0.05, contact=False)
    rec = sim.run(duration_s=1.2e-3, record_every=20)
    upper = rec.positions_m[0, :, model.rod_nodes("upper"), 2].mean(axis=1)
    assert upper[-1] < 0.0  # straight through the lower rod
    # 2 um apart and at rest: bit for bit the same run with and without the contact pair
    runs = []
    for contact in (True, False):
        apart, model, r = crossing_pair(gap_m=2e-6, speed_m_per_s=0.0, contact=contact, dt_s=1e-7)
        apart.run(n_steps=2000, record_every=2000)
        runs.append(apart.state.x.copy())
    assert np.array_equal(runs[0], runs[1])


def test_contact_rejects_bad_ranges():
    s = System()
    a, b = s.add_rod(tail(4)), s.add_rod(tail(4, base_m=(0, 1e-3, 0), name="other"))
    with pytest.raises(InputError, match="elements_a"):
        s.add_contact(a, b, elements_a=(2, 9))
    with pytest.raises(InputError, match="rod_b"):
        s.add_contact(a, a)
