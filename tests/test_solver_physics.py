"""Physics of the solver against closed forms: static tip load, free vibration, energy,
rigid-body invariance. Small rods, so the whole file runs in seconds after compilation."""
import numpy as np
import pytest

from taichi_rods.model.builders import cantilever_tail
from taichi_rods.solver.energy import energies
from taichi_rods.model.rod import Rod
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Tabulated
from taichi_rods_validation.common import oscillation_frequency

from conftest import E_PDMS, RHO_PDMS, THICKNESS, WIDTH

L = 1.0e-3
BETA1 = 1.8751040687  # first root of 1 + cos x cosh x = 0


def tail(n, **kw):
    return cantilever_tail(length_m=L, width_m=WIDTH, thickness_m=THICKNESS, n_elements=n,
                           youngs_modulus_pa=E_PDMS, density_kg_m3=RHO_PDMS, **kw)


def stable_sim(model, fraction=0.9):
    return Simulator(model, fraction * stable_dt(model))


@pytest.mark.parametrize("n", [12, 24])
def test_static_tip_load_matches_beam_theory(n, tail_props):
    force = 1e-10  # static deflection 2.4 um = 0.24% of L: linear regime
    s = System()
    i = s.add_rod(tail(n))
    s.clamp(i, 0)
    s.add_point_force(i, -1, (0.0, 0.0, 1.0), Tabulated(0.0, 1.0, (force, force)))
    s.set_damping(800.0)  # about critical for the first mode
    sim = stable_sim(Model.stack(s))
    rec = sim.run(duration_s=0.1, record_every=1000)
    tip = rec.positions_m[0, -1, -1, 2]
    expected = force * L**3 / (3.0 * tail_props["EI"])
    assert tip == pytest.approx(expected, rel=0.01)
    # the last samples agree: the rod is at rest, not passing through the static shape
    assert rec.positions_m[0, -2, -1, 2] == pytest.approx(tip, rel=1e-6)


def test_free_vibration_first_two_frequencies(tail_props):
    f1 = BETA1**2 / (2 * np.pi * L**2) * np.sqrt(tail_props["EI"] / tail_props["rhoA"])
    s = System()
    i = s.add_rod(tail(24))
    s.clamp(i, 0)
    sim = stable_sim(Model.stack(s))
    # initial transverse velocity shaped like x^2: mostly the first mode, some of the second
    x = sim.state.x[0, :, 0]
    v = np.zeros_like(sim.state.v)
    v[0, :, 2] = 1e-3 * np.clip(x / L, 0, None) ** 2
    v[0, 0] = 0.0
    sim.set_state(velocities_m_per_s=v)
    rec = sim.run(duration_s=12.0 / f1, record_every=5)
    tip = rec.positions_m[0, :, -1, 2]
    assert oscillation_frequency(rec.times_s, tip) == pytest.approx(f1, rel=0.01)
    spectrum = np.abs(np.fft.rfft(tip - tip.mean(), n=16 * tip.size))
    freqs = np.fft.rfftfreq(16 * tip.size, rec.times_s[1] - rec.times_s[0])
    band = (freqs > 4 * f1) & (freqs < 8 * f1)
    f2 = freqs[band][np.argmax(spectrum[band])]
    assert f2 == pytest.approx(f1 * (4.6940911330 / BETA1) ** 2, rel=0.03)


def test_undamped_energy_is_conserved_over_many_periods(tail_props):
    s = System()
    i = s.add_rod(tail(16))
    s.clamp(i, 0)
    model = Model.stack(s)
    sim = stable_sim(model)
    x = sim.state.x[0, :, 0]
    v = np.zeros_like(sim.state.v)
    v[0, :, 2] = 5e-3 * np.clip(x / L, 0, None) ** 2
    v[0, :, 1] = 2e-3 * np.clip(x / L, 0, None) ** 2
    v[0, 0] = 0.0
    sim.set_state(velocities_m_per_s=v)
    e0 = energies(model, sim.state.x, sim.state.v, sim.state.q, sim.state.w)["total"][0]
    f1 = 68.0
    samples = []
    for _ in range(10):  # 30 periods of the first mode
        sim.run(duration_s=3.0 / f1, record_every=1000)
        samples.append(energies(model, sim.state.x, sim.state.v, sim.state.q, sim.state.w)["total"][0])
    samples = np.array(samples)
    assert np.max(np.abs(samples - e0)) / e0 < 2e-3
    # and no secular drift: the last third is not systematically off the first
    assert abs(samples[-3:].mean() - samples[:3].mean()) / e0 < 1e-3


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def test_rigid_translation_and_rotation_give_no_internal_force(tail_props):
    rot = _rotation((0.3, -0.5, 0.8), 1.1)
    direction = rot @ np.array([1.0, 0.0, 0.0])
    normal = rot @ np.array([0.0, 0.0, 1.0])
    rod = Rod.straight(n_elements=10, length_m=L, radius_m=tail_props["radius_m"], density_kg_m3=RHO_PDMS,
                       youngs_modulus_pa=tail_props["youngs_modulus_pa"], start_m=(1e-3, -2e-3, 5e-4),
                       direction=direction, normal=normal)
    s = System()
    s.add_rod(rod)
    model = Model.stack(s)
    sim = stable_sim(model)
    v0 = np.array([1e-3, 2e-3, -5e-4])
    x0 = sim.state.x.copy()
    q0 = sim.state.q.copy()
    sim.set_state(velocities_m_per_s=np.broadcast_to(v0, sim.state.v.shape))
    rec = sim.run(n_steps=2000, record_every=1000)
    elapsed = sim.state.time_s
    np.testing.assert_allclose(sim.state.x, x0 + v0 * elapsed, rtol=0, atol=1e-15)
    # round-off in the strains (~1e-16) acting through the axial stiffness over 2000 steps
    # moves nodes by ~1e-12 m/s; a real internal force here would be orders of magnitude more
    np.testing.assert_allclose(sim.state.v, np.broadcast_to(v0, sim.state.v.shape), rtol=0, atol=1e-11)
    np.testing.assert_allclose(sim.state.q, q0, rtol=0, atol=1e-12)
    # the elements' rotational inertia is tiny (rho I l0 ~ 1e-20 kg m^2), so round-off torques
    # spin them at ~1e-8 rad/s: a millionth of the rod's natural rate |v0| / L
    assert np.max(np.abs(sim.state.w)) < 1e-6 * np.linalg.norm(v0) / L
    assert rec.positions_m.shape == (1, 2, 11, 3)


def test_batch_members_are_independent(tail_props):
    """The same system alone and inside a batch of different ones gives identical results."""
    def system(force):
        s = System()
        i = s.add_rod(tail(10))
        s.clamp(i, 0)
        s.add_point_force(i, -1, (0.0, 0.0, 1.0), Tabulated(0.0, 1e-3, (0.0, force)))
        return s

    dt = 1e-6
    alone = Simulator(Model.stack(system(2e-10)), dt).run(n_steps=3000, record_every=3000)
    batch = Simulator(Model.stack([system(1e-10), system(2e-10), system(4e-10)]), dt).run(
        n_steps=3000, record_every=3000)
    np.testing.assert_array_equal(batch.positions_m[1], alone.positions_m[0])
    assert not np.allclose(batch.positions_m[0], batch.positions_m[1])


def _stepped_tip_error(n: int) -> float:
    length, r_thin, e_mod, force = 1e-3, 10e-6, 1e6, 2e-11
    l0 = length / (n - 0.5)
    x = -0.5 * l0 + l0 * np.arange(n + 1)       # held element centred on the base, as in cantilever_tail
    centres = 0.5 * (x[1:] + x[:-1])
    radius = np.where(centres < 0.5 * length, 2 * r_thin, r_thin)
    rod = Rod.from_centerline(np.stack([x, 0 * x, 0 * x], axis=1), radius_m=radius, density_kg_m3=1000.0,
                              youngs_modulus_pa=e_mod)
    s = System()
    i = s.add_rod(rod)
    s.clamp(i, 0)
    s.add_point_force(i, -1, (0.0, 0.0, 1.0), Tabulated(0.0, 1.0, (force, force)))
    s.set_damping(2000.0)
    rec = stable_sim(Model.stack(s)).run(duration_s=0.15, record_every=5000)
    tip = rec.positions_m[0, -1, -1, 2]
    assert rec.positions_m[0, -2, -1, 2] == pytest.approx(tip, rel=1e-5)  # at rest
    ei_thick, ei_thin = e_mod * np.pi * (2 * r_thin) ** 4 / 4, e_mod * np.pi * r_thin**4 / 4
    b = 0.5 * length
    return tip / (force * ((length**3 - b**3) / (3 * ei_thick) + b**3 / (3 * ei_thin))) - 1.0


@pytest.mark.slow  # long static runs; the 80-element rod splits across threads, whose parts spin at barriers
def test_stepped_radius_cantilever_converges_to_beam_theory():
    """Per-element radius: a rod twice as thick over its inner half (a thick leg carrying a thin tail).
    Tip deflection under a small tip load, delta = F [(L^3 - b^3) / (3 EI1) + b^3 / (3 EI2)], b the
    length of the thin part. The Voronoi region at the step averages the two stiffnesses, an error of
    first order in the element length: it must halve when the elements do."""
    coarse, fine = _stepped_tip_error(40), _stepped_tip_error(80)
    assert abs(fine) < 0.01
    assert abs(fine) < 0.6 * abs(coarse)


def _uniformly_pushed_rod(direction, force_total, drag):
    """A free straight rod along x, pushed by force_total (N) spread over its nodes by mass."""
    rod = Rod.straight(n_elements=12, length_m=L, radius_m=17.84e-6, density_kg_m3=RHO_PDMS,
                       youngs_modulus_pa=1.78e5)
    s = System()
    i = s.add_rod(rod)
    share = rod.node_mass_kg / rod.node_mass_kg.sum()
    for node, fraction in enumerate(share):
        f = force_total * fraction
        s.add_point_force(i, node, direction, Tabulated(0.0, 1.0, (f, f)))
    drag(s, i)
    return s


@pytest.mark.parametrize("direction, factor", [((0.0, 0.0, 1.0), 1.0), ((1.0, 0.0, 0.0), 2.0)])
def test_slender_body_drag_gives_perpendicular_and_parallel_terminal_speeds(direction, factor):
    """Eq. S8: a rod translating across itself feels zeta_perp L v, along itself half that."""
    from taichi_rods.model import geometry

    mu, force = 1e-3, 1e-9
    s = _uniformly_pushed_rod(direction, force, lambda sys_, i: sys_.add_slender_body_drag(i, mu))
    sim = stable_sim(Model.stack(s))
    sim.run(duration_s=0.01, record_every=100)  # 20 relaxation times rho A / zeta
    zeta = geometry.slender_body_perpendicular_drag(mu, L, 17.84e-6)
    speed = sim.state.v[0] @ np.asarray(direction)
    np.testing.assert_allclose(speed, factor * force / (zeta * L), rtol=1e-6)


def test_stokes_sphere_gives_the_terminal_speed_of_eq_s9():
    """Eq. S9: a sphere of radius R on a node drags the rod; with light damping -gamma m v on every
    node as well (it lets the rod's bending settle), the terminal speed is F / (6 pi mu R + gamma M).
    The sphere is 50 times the rod's radius: its drag is integrated implicitly, so it sets no time step."""
    mu, radius, force, gamma = 1.15e-3, 0.5e-3, 1e-8, 2000.0

    def drag(sys_, i):
        sys_.add_stokes_sphere(i, 6, radius, mu)  # the middle node: no net torque, pure translation
        sys_.set_damping(gamma)

    s = _uniformly_pushed_rod((0.0, 1.0, 0.0), force, drag)
    model = Model.stack(s)
    sim = stable_sim(model)
    sim.run(duration_s=0.02, record_every=100)
    mass = model.node_mass[0]
    expected = force / (6 * np.pi * mu * radius + gamma * mass.sum())
    v_cm = np.sum(mass * sim.state.v[0, :, 1]) / mass.sum()
    assert v_cm == pytest.approx(expected, rel=1e-6)
    assert sim.state.v[0, 6, 1] == pytest.approx(expected, rel=1e-6)
    # the whole rod moves with it (a residual yaw of ~1e-5 rad/s from the sphere's rotational drag
    # acting on one side of the middle node)
    np.testing.assert_allclose(sim.state.v[0, :, 1], expected, rtol=2e-5)


def test_rods_in_one_system_do_not_interact():
    """Two unconnected rods in one system move exactly as each does alone (rod boundaries in the
    flattened element and Voronoi loops are respected)."""
    def add(s, offset, force):
        i = s.add_rod(tail(10, base_m=(0.0, offset, 0.0), name=f"tail{offset}"))
        s.clamp(i, 0)
        s.add_point_force(i, -1, (0.0, 0.3, 1.0), Tabulated(0.0, 1e-3, (0.0, force)))

    both = System()
    add(both, 0.0, 2e-10)
    add(both, 1e-3, 5e-10)
    rec_both = Simulator(Model.stack(both), 1e-6).run(n_steps=3000, record_every=3000)
    for k, (offset, force) in enumerate(((0.0, 2e-10), (1e-3, 5e-10))):
        alone = System()
        add(alone, offset, force)
        rec = Simulator(Model.stack(alone), 1e-6).run(n_steps=3000, record_every=3000)
        np.testing.assert_array_equal(rec_both.positions_m[0, :, 11 * k:11 * (k + 1)], rec.positions_m[0])


def test_a_run_does_not_depend_on_how_it_is_cut_into_launches():
    """Time inside a launch is computed from the run's step count, so a driven tail advanced in
    one call, in unequal calls, or in launches sized by wall time ends bit for bit the same."""
    from taichi_rods.model.waveforms import Sine

    def driven():
        s = System()
        i = s.add_rod(cantilever_tail(length_m=1e-3, width_m=WIDTH, thickness_m=THICKNESS, n_elements=12,
                                      youngs_modulus_pa=E_PDMS, density_kg_m3=RHO_PDMS))
        s.prescribe_end(i, 0, Sine(10e-6, 37.0, phase_rad=0.3), direction=(0, 0, 1))
        s.add_slender_body_drag(i, viscosity_pa_s=1e-3, length_m=1e-3)
        return Model.stack(s)

    model = driven()
    dt = 0.5 * stable_dt(model)
    one = Simulator(model, dt)
    rec = one.run(n_steps=3000, record_every=100)
    cut = Simulator(driven(), dt)
    parts = [cut.run(n_steps=n, record_every=100) for n in (700, 1300, 1000)]
    tiny = Simulator(driven(), dt)
    tiny.run(n_steps=3000, record_every=100, chunk_wall_s=1e-9)  # a launch per record interval
    assert np.array_equal(one.state.x, cut.state.x) and np.array_equal(one.state.v, cut.state.v) and np.array_equal(one.state.q, cut.state.q)
    assert np.array_equal(one.state.x, tiny.state.x) and np.array_equal(one.state.w, tiny.state.w)
    assert one.state.time_s == cut.state.time_s == tiny.state.time_s == 3000 * dt
    assert np.array_equal(np.concatenate([p.times_s for p in parts]), rec.times_s)


def test_launch_cuts_at_records_do_not_change_a_run_with_prescribed_waveforms():
    """Table S3's two systems (a triangle-driven base, a triangle tip force, slender body drag)
    run in one launch, in launches of one record interval, and in launches sized by wall time
    end with the same bits: a launch's first prescribed values are taken at the time the step
    after a record in the middle of a launch uses (they were at (step0 + 1/2) dt, which rounds
    differently from step0 dt + dt/2, and made results depend on the machine's speed)."""
    from taichi_rods_validation import table_s3
    from taichi_rods_validation.common import Tail
    from taichi_rods_validation.paper import paper_value

    tail = Tail(length_m=1e-3)
    mu, f = paper_value("viscosity_fea_cases"), paper_value("case_frequency")

    def final(**run):
        model = Model.stack(table_s3._systems(tail, {"n_elements": 16}, mu, f))
        sim = Simulator(model, 0.9 * stable_dt(model))
        rec = sim.run(n_steps=6000, record_every=500, **run)
        return sim.state.x.copy(), rec.positions_m

    one_x, one_rec = final(chunk_wall_s=1e12)
    for how in ({"chunk_wall_s": 1e-9}, {"chunk_wall_s": 1e-3}):
        x, rec = final(**how)
        assert np.array_equal(x, one_x) and np.array_equal(rec, one_rec), how
