"""The implicit integrator (solver/implicit.py): against the Verlet path on the same model, its
order of accuracy, its Jacobian's pattern, its failures and its input checks."""
import numpy as np
import pytest

from taichi_rods.errors import InputError, InstabilityError
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.model.rod import Rod
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine, Tabulated
from taichi_rods.solver import implicit
from taichi_rods.solver.jacobian import Pattern
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt

from conftest import E_PDMS, RHO_PDMS, THICKNESS, WIDTH

L = 1.0e-3
F = 5.0  # drive frequency, Hz
MU = 1e-3


def tail(n, length=L, **kw):
    return cantilever_tail(length_m=length, width_m=WIDTH, thickness_m=THICKNESS, n_elements=n,
                           youngs_modulus_pa=E_PDMS, density_kg_m3=RHO_PDMS, **kw)


def driven_tail(n=10):
    """A tail in viscous fluid (S8) whose base is driven across it by a sine: the Table S3 case 1 setup."""
    s = System()
    i = s.add_rod(tail(n))
    s.add_slender_body_drag(i, MU, length_m=L)
    s.prescribe_end(i, 0, Sine(20e-6, F), direction=(0.0, 0.0, 1.0))
    return Model.stack(s)


def on_records(dt_max, per_period=20):
    """The largest step at most dt_max that divides the record interval 1 / (per_period F), and
    the steps per record."""
    every = int(np.ceil(1.0 / (per_period * F * dt_max)))
    return 1.0 / (per_period * F * every), every


def tip_history(model, integrator, dt_max, periods=1.0):
    dt, every = on_records(dt_max)
    sim = Simulator(model, dt, integrator=integrator)
    rec = sim.run(n_steps=int(round(periods / (F * dt))), record_every=every)
    return rec.times_s, rec.positions_m[0, :, -1, 2], sim


def test_implicit_tip_follows_the_verlet_tip():
    """The driven tail's tip over one period, BDF2 at 200 steps per period against Verlet at its
    stable step: the largest difference is below 0.2% of the tip's range."""
    model = driven_tail()
    tv, zv, _ = tip_history(model, "verlet", 0.9 * stable_dt(model))
    ti_, zi, sim = tip_history(model, "implicit", 1.0 / (200 * F))
    assert np.allclose(tv, ti_, rtol=0, atol=1e-9)
    assert np.max(np.abs(zi - zv)) < 2e-3 * np.ptp(zv)
    counters = sim.integrator_summary()
    assert counters["integrator"] == "implicit" and counters["implicit_steps"] == 200
    assert 1.0 <= counters["implicit_newton_iterations_per_step"] < 4.0


def test_implicit_is_second_order():
    """Halving the step divides the error (against a run at 8x the steps) by about four, at 100
    and 200 steps per period (at fewer, the start from rest, where the base sets off at full
    speed, takes a larger share of the error)."""
    model = driven_tail(8)
    steps = (100, 200, 1600)
    z = {k: tip_history(model, "implicit", 1.0 / (k * F))[1] for k in steps}
    e1 = np.max(np.abs(z[100] - z[1600]))
    e2 = np.max(np.abs(z[200] - z[1600]))
    assert 3.0 < e1 / e2 < 5.5


def test_directors_stay_rotations_and_turn_as_verlet():
    """A tail whose base turns (a driven joint) in fluid: the directors stay orthonormal, and the
    tip element's orientation follows Verlet's."""
    parent = Rod.straight(n_elements=3, length_m=0.2e-3, radius_m=100e-6, density_kg_m3=RHO_PDMS,
                          youngs_modulus_pa=E_PDMS, direction=(0.0, 1.0, 0.0), name="parent")
    s = System()
    p, c = s.add_rod(parent), s.add_rod(tail(8, base_m=(0.0, 0.2e-3, 0.0)))
    s.clamp(p, 0)
    s.clamp(p, -1)
    s.add_joint(p, -1, c, 0, drive=Sine(1.0, F), drive_rotation_rad=(0.0, 0.3, 0.2))
    s.add_slender_body_drag(c, MU)
    model = Model.stack(s)
    out = {}
    for integrator, dt_max in (("verlet", 0.9 * stable_dt(model)), ("implicit", 1.0 / (400 * F))):
        dt, every = on_records(dt_max)
        sim = Simulator(model, dt, integrator=integrator)
        rec = sim.run(n_steps=int(round(1.0 / (F * dt))), record_every=every, record_directors=True)
        out[integrator] = rec.directors[0, :, -1]
    q = out["implicit"]
    assert np.allclose(q @ np.swapaxes(q, -1, -2), np.eye(3), atol=1e-12)
    turn = np.abs(out["verlet"][:, 2] - out["implicit"][:, 2]).max()
    assert turn < 2e-3
    assert np.abs(out["verlet"][:, 2, 2] - out["verlet"][0, 2, 2]).max() > 0.05  # it did turn


def every_feature_system():
    """Three rods with every coupling: joints, a muscle rod anchored beside a tail, contact, a
    sphere, a point force."""
    s = System()
    a = s.add_rod(tail(16))
    b = s.add_rod(tail(10, base_m=(0.0, 0.1e-3, 0.0), name="second"))
    m = s.add_rod(Rod.straight(n_elements=3, length_m=0.3e-3, radius_m=20e-6, density_kg_m3=RHO_PDMS,
                               youngs_modulus_pa=1e5, start_m=(0.2e-3, -0.05e-3, 0.0), name="muscle"))
    s.clamp(a, 0)
    s.add_joint(a, 12, b, 0)
    s.add_joint(a, 15, m, 0, rigid=False)
    s.add_muscle(m, Tabulated(0.0, 1.0, (1e-7, 1e-7)))
    s.anchor_muscle(m, a, (6, 7), stiffness_n_per_m=0.5, arm_m=10e-6)
    s.add_contact(a, b, elements_a=(13, 16), elements_b=(8, 10))
    s.add_stokes_sphere(b, 2, 50e-6, MU)
    s.add_point_force(b, -1, (0.0, 0.0, 1.0), Sine(1e-9, F))
    s.add_slender_body_drag(a, MU)
    return Model.stack(s)


def test_jacobian_pattern_holds_every_coupling():
    """A dense finite-difference Jacobian of a system with every kind of coupling has no entry
    outside the pattern the colouring assumes, and the coloured Jacobian equals it."""
    model = every_feature_system()
    sim = Simulator(model, 1e-3, integrator="implicit")
    stepper = sim._implicit
    st = sim.state
    st.v[...] = 1e-4 * np.random.default_rng(1).standard_normal(st.v.shape)
    hist = stepper._history(st, implicit.BACKWARD_EULER)
    c = t = stepper.h
    u = np.concatenate([st.v.reshape(1, -1), st.w.reshape(1, -1)], axis=1)
    u[0, 3 * model.n_nodes:] = 0.3 * np.random.default_rng(2).standard_normal(3 * model.n_elements)
    r0 = stepper._residual(t, c, hist, u)
    delta = implicit.FD_STEP * stepper._scale / c
    dense = np.zeros((u.shape[1], u.shape[1]))
    for j in range(u.shape[1]):
        trial = u.copy()
        trial[0, j] += delta[0, j]
        dense[:, j] = (stepper._residual(t, c, hist, trial) - r0)[0] / delta[0, j]
    assert not stepper._jacobian(t, c, hist, u, r0).any()
    pattern = Pattern.of(model)
    inside = np.zeros_like(dense, dtype=bool)
    inside[pattern.nz_rows, pattern.nz_cols] = True
    assert np.abs(dense[~inside]).max() == 0.0
    k, b = pattern.count, 1
    stepper._arrays.evaluate_coloured(t, c, u.reshape(b, -1, 3), delta, *hist, stepper._rk, stepper._xk, stepper._qk)
    coloured = pattern.matrix(stepper._rk.reshape(k, b, -1)[:, 0] - r0[0][None], delta[0]).toarray()
    assert np.allclose(coloured, dense, rtol=1e-9, atol=1e-9 * np.abs(dense).max())
    assert pattern.count < u.shape[1]  # the colouring did group columns
    # the kernel's coloured copies are the copies at the perturbed rates, each with its system's history
    onehot = pattern.colour[None, :] == np.arange(k)[:, None]
    trial = (u[None] + delta[None] * onehot[:, None, :]).reshape(k * b, -1, 3)
    by_hand = np.zeros_like(stepper._rk)
    stepper._arrays.evaluate(t, c, trial, *(np.concatenate([a] * k, axis=0) for a in hist), by_hand,
                             np.zeros_like(stepper._xk), np.zeros_like(stepper._qk))
    assert np.array_equal(by_hand, stepper._rk)


def coloured_differences(pattern, batch, seed):
    """Residual changes (count * B, n), residual (B, n) and perturbations (B, n) whose Jacobians
    (Pattern.matrix) are random on the pattern, with a dominant diagonal."""
    rng = np.random.default_rng(seed)
    r0, du = rng.standard_normal((batch, pattern.n)), rng.uniform(0.5, 2.0, (batch, pattern.n))
    dr = 0.1 * rng.standard_normal((pattern.count * batch, pattern.n))
    for b in range(batch):
        dr[pattern.colour * batch + b, np.arange(pattern.n)] += 30.0 * du[b]
    return dr, r0, du


def jacobian_of(pattern, dr, r0, du, b):
    batch = r0.shape[0]
    return pattern.matrix(dr.reshape(pattern.count, batch, -1)[:, b] - r0[b][None], du[b]).tocsc()


def test_sparse_lu_solves_as_superlu_does():
    """sparse_lu.Factors (the pattern's own elimination, diagonal pivots) against SuperLU with
    its pivoting, on three systems' Jacobians of a pattern with every coupling; a system left
    out of a factorisation keeps its factors."""
    from scipy.sparse.linalg import spsolve

    from taichi_rods.solver.sparse_lu import Factors

    pattern = Pattern.of(every_feature_system())
    dr, r0, du = coloured_differences(pattern, 3, seed=4)
    factors = Factors(pattern, 3)
    assert not factors.form(dr, r0, du, np.ones(3, bool)).any()
    other, _, _ = coloured_differences(pattern, 3, seed=7)
    assert not factors.form(other, r0, du, np.array([False, True, False])).any()  # system 1's Jacobian only
    rhs = np.random.default_rng(5).standard_normal((3, pattern.n))
    x = factors.solve(rhs)
    for b in range(3):
        a = jacobian_of(pattern, other if b == 1 else dr, r0, du, b)
        expected = spsolve(a, rhs[b])
        assert np.allclose(x[b], expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
        assert np.allclose(a @ x[b], rhs[b], atol=1e-10 * np.abs(rhs[b]).max())
    assert np.unique(factors.elimination.position).size == pattern.nz_rows.size  # each entry its own place


def test_sparse_lu_names_the_systems_with_a_singular_or_non_finite_jacobian():
    """A Jacobian with a zero row, or with a NaN entry, marks its own system only."""
    from taichi_rods.solver.sparse_lu import Factors

    pattern = Pattern.of(every_feature_system())
    dr, r0, du = coloured_differences(pattern, 3, seed=6)
    row = pattern.n // 2
    dr[1::3, row] = r0[1, row]  # system 1: row `row` of its Jacobian is zero
    dr[2 + 3 * int(pattern.colour[row]), row] = np.nan  # system 2: one entry not finite
    assert Factors(pattern, 3).form(dr, r0, du, np.ones(3, bool)).tolist() == [False, True, True]


def test_a_run_cut_into_pieces_is_the_same_run():
    """Two run() calls continue the BDF2 history: the same bits as one call."""
    model = driven_tail(6)
    dt = 1.0 / (100 * F)
    one = Simulator(model, dt, integrator="implicit")
    rec = one.run(n_steps=60, record_every=20)
    two = Simulator(model, dt, integrator="implicit")
    first = two.run(n_steps=20, record_every=20)
    second = two.run(n_steps=40, record_every=20)
    assert np.array_equal(np.concatenate([first.positions_m, second.positions_m], axis=1), rec.positions_m)
    assert np.array_equal(one.state.x, two.state.x)


def test_newton_failure_stops_with_where_and_when(monkeypatch):
    """A step Newton's method cannot finish stops the run: InstabilityError naming the implicit
    step, the rod, the step and the time, with the records made before it."""
    model = driven_tail(6)
    sim = Simulator(model, 1.0 / (50 * F), integrator="implicit")
    sim.run(n_steps=10, record_every=5)
    monkeypatch.setattr(implicit, "MAX_ITERATIONS", 1)
    monkeypatch.setattr(implicit, "NEWTON_TOL", 1e-30)
    with pytest.raises(InstabilityError) as info:
        sim.run(n_steps=10, record_every=5)
    msg = str(info.value)
    assert "implicit step failed" in msg and "Newton" in msg and "rod 'tail'" in msg
    assert "at step 11" in msg and "t = 0.044 s" in msg
    assert info.value.records.times_s.size == 0


def jerked_tail(n=10, jump_elements=1.5):
    """A tail in viscous fluid (S8) whose base is moved across it by jump_elements element
    lengths within 0.1 ms, then held: one implicit step's solution lies far from its guess."""
    s = System()
    i = s.add_rod(tail(n))
    jump = jump_elements * L / n
    s.add_slender_body_drag(i, MU, length_m=L)
    s.prescribe_end(i, 0, Tabulated(0.0, 1e-4, (0.0, jump)), direction=(0.0, 0.0, 1.0))
    return Model.stack(s), jump


def test_a_step_far_from_its_guess_is_walked_to_in_cut_updates(monkeypatch):
    """The updates cut to MAX_MOVE element lengths do not use up Newton's iterations: without
    that allowance the first step fails; with it the step ends at a root of its equations
    (Newton's method without cuts diverges from that guess)."""
    model, jump = jerked_tail()
    dt = 1.0 / (100 * F)
    monkeypatch.setattr(implicit, "MAX_ITERATIONS_WITH_CUTS", implicit.MAX_ITERATIONS)
    with pytest.raises(InstabilityError, match="Newton"):
        Simulator(model, dt, integrator="implicit").run(n_steps=1, record_every=1)
    monkeypatch.undo()
    sim = Simulator(model, dt, integrator="implicit")
    stepper, start = sim._implicit, sim.state.copy()
    hist = stepper._history(start, implicit.BACKWARD_EULER)
    rates = (lambda st: np.concatenate([st.v.reshape(1, -1), st.w.reshape(1, -1)], axis=1))
    sim.run(n_steps=1, record_every=1)
    assert sim.integrator_summary()["implicit_newton_iterations_max"] > implicit.MAX_ITERATIONS
    u = rates(sim.state)
    r = stepper._residual(dt, dt, hist, u)
    assert not stepper._jacobian(dt, dt, hist, u, r).any()
    newton = stepper._solve(r)[0]  # one more Newton update from where the step ended
    walked = dt * np.abs(u - rates(start)) / stepper._scale
    assert walked.max() > 1.0  # more than an element length from the guess
    assert dt * (np.abs(newton) / stepper._scale).max() <= 10 * implicit.NEWTON_TOL
    assert np.abs(sim.state.x[0, :, 2]).max() >= 0.5 * jump  # the tail moved


def test_integrator_choices_are_checked():
    model = driven_tail(4)
    with pytest.raises(InputError, match="integrator: got 'rk4'; allowed: 'verlet', 'implicit'"):
        Simulator(model, 1e-3, integrator="rk4")
    with pytest.raises(InputError, match="use_lanes"):
        Simulator(model, 1e-3, integrator="implicit", use_lanes=True)
    # a step far above Verlet's stable estimate is the implicit integrator's point
    assert Simulator(model, 1e3 * stable_dt(model), integrator="implicit").dt_s > stable_dt(model)


@pytest.mark.slow
def test_the_full_swimmer_model_follows_verlet_through_its_muscles_ramp():
    """The full model (legs, muscle bundle, joints, contact S7 between the muscle rods and with the
    legs) by each integrator over the muscles' rest-tension ramp and the first contraction's
    start, 0.1 s: the leg deflection within 1% of Verlet's. Newton's method with S7's switch
    inside its iterations stalled in this window (at 0.085 s): the muscle rods touch side by
    side, and their pairs' overlaps came and went at the positions' round-off."""
    from taichi_rods.swimmer.design import SwimmerDesign
    from taichi_rods.swimmer.run import SwimmerBatch

    d = SwimmerDesign(swimmer_model="full", tail_elements=20, legs_elements=4, muscle_elements=10,
                      run_duration_s=0.1, run_records_per_period=40)
    deflection = {}
    for integrator in ("verlet", "implicit"):
        batch = SwimmerBatch(d.replace(run_integrator=integrator))
        assert batch.run()
        (run,) = batch.results()
        deflection[integrator] = run.leg_deflection_m
    assert deflection["verlet"][-1] > 20e-6  # the rest tension has bent the legs
    assert np.abs(deflection["implicit"] - deflection["verlet"]).max() < 0.01 * deflection["verlet"][-1]


def test_a_design_asks_for_the_implicit_integrator_and_its_steps():
    """run.integrator and run.implicit_steps_per_period reach the batch: the step is a contraction
    period over the steps asked for (to the record clock), far above Verlet's."""
    from taichi_rods.swimmer.design import SwimmerDesign
    from taichi_rods.swimmer.run import SwimmerBatch

    d = SwimmerDesign(run_integrator="implicit", run_implicit_steps_per_period=80, run_records_per_period=40,
                      run_duration_s=0.01, tail_elements=6)
    batch = SwimmerBatch(d)
    assert batch.integrator == "implicit" and batch.sim.integrator == "implicit"
    assert batch.dt_s == pytest.approx(1.0 / (80 * d.muscle_frequency_hz))
    assert batch.dt_s > 100 * batch.stable_dt_s
    with pytest.raises(InputError, match="run.implicit_steps_per_period"):
        SwimmerDesign(run_implicit_steps_per_period=2)


def test_validate_integrator_reaches_every_case_setting():
    from taichi_rods_validation.case import integrator_of, with_integrator

    settings = {"n_elements": 8, "design": {"tail_elements": 20}, "nested": {"run_integrator": "verlet"}}
    out = with_integrator(settings, "implicit")
    assert integrator_of(out) == "implicit"
    assert out["design"]["run_integrator"] == "implicit" and out["nested"]["run_integrator"] == "implicit"
    assert integrator_of(settings) == "verlet"


# -- contact (S7) in the residual -------------------------------------------------------------
def test_contact_in_the_implicit_step_repels_and_conserves_momentum():
    """The crossing rods of the contact tests (k = 1e3 kg/s^2) by the implicit integrator at 20x
    Verlet's stable step, the pairs in contact held over each step, though the collision lasts
    about a quarter of a step (pi (m / k)^0.5 with a few nodes' mass): momentum is conserved, the
    upper rod hands the lower one as much momentum as in the Verlet run (within 5%) and is
    stopped about as deep in it (within 15%: it feels the contact from the step after it
    touches)."""
    from test_joints_muscle_contact import crossing_pair

    runs = {}
    for integrator in ("verlet", "implicit"):
        sim, model, r = crossing_pair(gap_m=2e-6, speed_m_per_s=0.05)
        if integrator == "implicit":
            sim = Simulator(model, 20 * sim.dt_s, integrator="implicit")
            v = np.zeros_like(sim.state.v)
            v[0, model.rod_nodes("upper"), 2] = -0.05
            sim.set_state(velocities_m_per_s=v)
        rec = sim.run(duration_s=4e-4, record_every=1)
        mass = model.node_mass[0]
        lower, upper = model.rod_nodes("lower"), model.rod_nodes("upper")
        gap = rec.positions_m[0, :, upper, 2].mean(axis=1) - rec.positions_m[0, :, lower, 2].mean(axis=1)
        p = np.einsum("n,nk->k", mass, rec.velocities_m_per_s[0, -1])
        p0 = mass[upper].sum() * 0.05
        assert np.all(np.abs(p - np.array([0.0, 0.0, -p0])) < 1e-6 * p0), integrator
        runs[integrator] = (2 * r - gap.min(), rec.velocities_m_per_s[0, -1, lower, 2] @ mass[lower] / mass[lower].sum())
    (depth_v, v_v), (depth_i, v_i) = runs["verlet"], runs["implicit"]
    assert 0.0 < depth_v < 1e-6 and v_v < -0.02  # the Verlet run: they touched and the lower rod moved off
    assert np.isclose(v_i, v_v, rtol=0.05)
    assert np.isclose(depth_i, depth_v, rtol=0.15)
