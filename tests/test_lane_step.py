"""The lane kernel (taichi_rods/solver/lanes.py) against the one-system-per-thread kernel on the same
inputs: its rotations lane by lane (both branches of each); whole runs of driven, damped, loaded
tails in and out of a fluid, with Stokes spheres, ragged batches padded to whole groups, records
and directors; launches cut anywhere at records giving the bits of one launch; instabilities
stopped and located; spring-damper joints, driven and rigid (reduced swimmers); muscles (S5-S6)
and contact (S7), alone and in full swimmers; and which models the Simulator gives it."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taichi_rods import runtime
from taichi_rods.runtime.backend import ti
from taichi_rods.solver import kernels, stages
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.solver.simulator import Simulator
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine, Tabulated
from taichi_rods.solver import lanes as L
from taichi_rods.solver import workspace as WS
from taichi_rods.errors import InputError, InstabilityError
from taichi_rods.swimmer.build import build_full, build_reduced
from taichi_rods.swimmer.design import SwimmerDesign


@pytest.fixture(scope="module", autouse=True)
def taichi():
    runtime.init("cpu", 1)


@pytest.mark.parametrize("n", L.WIDTHS)
def test_lane_layout_round_trips(n):
    a = np.arange(4 * n * 5 * 3, dtype=float).reshape(4 * n, 5, 3)
    lanes = L.to_lanes(a, n)
    assert lanes.shape == (4, 5, 3, n) and lanes[1, 2, 0, n - 1] == a[n + n - 1, 2, 0]
    assert np.array_equal(L.from_lanes(lanes), a)


@pytest.mark.parametrize("n", L.WIDTHS)
def test_lane_rotations_are_the_scalar_ones_in_every_lane(n):
    """stages.rotation and stages.relative_rotation at the lanes' width against the same stages at
    width 1, lane by lane, and both against scipy's rotations: lanes mixing the series and the
    closed forms (8 cases, in groups of the lanes' width)."""
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(3, 8)) * np.array([1e-4, 1e-3, 5e-3, 2e-2, 0.1, 0.5, 1e-6, 0.0])
    qa = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(8)])
    qa = np.stack([q * np.sign(np.linalg.det(q)) for q in qa])
    axes = rng.normal(size=(8, 3))
    angles = np.array([1e-4, 1e-3, 1e-2, 5e-2, 0.2, 0.6, 1.0, 0.0])  # the series below about 0.05 rad
    rotvec = axes / np.linalg.norm(axes, axis=1)[:, None] * angles[:, None]
    turn = Rotation.from_rotvec(rotvec).as_matrix()
    qb = np.einsum("kij,kjl->kil", turn, qa)
    assert 8 % n == 0
    lanes = ti.types.vector(n, ti.f64)

    @ti.kernel
    def run(p: ti.types.ndarray(dtype=lanes, ndim=1), qn: ti.types.ndarray(dtype=lanes, ndim=3),
            r: ti.types.ndarray(dtype=lanes, ndim=1), vv: ti.types.ndarray(dtype=lanes, ndim=1),
            qsc: ti.types.ndarray(dtype=ti.math.mat3, ndim=2), rr: ti.types.ndarray(dtype=ti.f64, ndim=2),
            rv: ti.types.ndarray(dtype=ti.f64, ndim=2)):
        for _ in range(1):
            out = stages.rotation([p[0], p[1], p[2]], n)
            for k in ti.static(range(9)):
                r[k] = out[k]
            vec = stages.relative_rotation(qn, 0, 1, 0, n)
            for c in ti.static(range(3)):
                vv[c] = vec[c]
            for k in ti.static(range(n)):
                m = stages.rotation([p[0][k], p[1][k], p[2][k]], 1)
                for i in ti.static(range(9)):
                    rr[k, i] = m[i]
                u = stages.relative_rotation(qsc, k, 0, 1, 1)
                for c in ti.static(range(3)):
                    rv[k, c] = u[c]

    got_rot, got_vec, want_rot, want_vec = [], [], [], []
    for lo in range(0, 8, n):
        cut = slice(lo, lo + n)
        p_in = ti.ndarray(dtype=lanes, shape=(3,))
        p_in.from_numpy(np.ascontiguousarray(phi[:, cut]))
        two = ti.ndarray(dtype=lanes, shape=(1, 2, 9))  # element 0: qa, element 1: qb, lane by lane
        two.from_numpy(np.stack([qa[cut].reshape(n, 9).T, qb[cut].reshape(n, 9).T], axis=0)[None])
        qs = ti.ndarray(dtype=ti.math.mat3, shape=(n, 2))
        qs.from_numpy(np.stack([qb[cut], qa[cut]], axis=1))
        rot_out, vec_out = ti.ndarray(dtype=lanes, shape=(9,)), ti.ndarray(dtype=lanes, shape=(3,))
        ref_rot, ref_vec = ti.ndarray(dtype=ti.f64, shape=(n, 9)), ti.ndarray(dtype=ti.f64, shape=(n, 3))
        run(p_in, two, rot_out, vec_out, qs, ref_rot, ref_vec)
        got_rot.append(rot_out.to_numpy().T)
        got_vec.append(vec_out.to_numpy().T)
        want_rot.append(ref_rot.to_numpy())
        want_vec.append(ref_vec.to_numpy())
    got_rot, got_vec = np.concatenate(got_rot), np.concatenate(got_vec)
    np.testing.assert_allclose(got_rot, np.concatenate(want_rot), rtol=0, atol=1e-15)
    np.testing.assert_allclose(got_vec, np.concatenate(want_vec), rtol=0, atol=1e-14)
    # exp(-[phi]x) is scipy's rotation by -phi; the rotation vector of Qb Qa^T = turn is -rotvec
    np.testing.assert_allclose(got_rot.reshape(8, 3, 3), Rotation.from_rotvec(-phi.T).as_matrix(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(got_vec, -rotvec, rtol=0, atol=1e-14)
    assert np.abs(got_vec[5]).max() > 0.3  # a lane far beyond the series


def _tails(n: int, fluid: bool, load_n: float = 2e-9, spheres: bool = False) -> Model:
    systems = []
    for k in range(n):
        s = System()
        rod = s.add_rod(cantilever_tail(length_m=1e-3, width_m=100e-6, thickness_m=10e-6, n_elements=12,
                                        youngs_modulus_pa=1.7e6, density_kg_m3=965.0))
        if k % 3 == 0:
            s.clamp(rod, 0)
        else:
            s.prescribe_end(rod, 0, Sine(20e-6 * k, 40.0 + 5 * k), direction=(0.0, 0.0, 1.0))
        if fluid:
            s.add_slender_body_drag(rod, 1e-3)
        if spheres:
            s.add_stokes_sphere(rod, -1, 30e-6 * (1 + k % 4), 1e-3)
        s.add_point_force(rod, -1, (0.0, 1.0, 0.3), Tabulated(0.0, 2e-3, (0.0, load_n * (1 + k))))
        s.set_damping(30.0 * k)
        systems.append(s)
    return Model.stack(systems)


def _pair(model: Model, dt: float, **run):
    """The same run in both kernels: (lane simulator, its records, scalar simulator, its records)."""
    out = []
    for use in (True, False):
        sim = Simulator(model, dt, use_lanes=use)
        out += [sim, sim.run(**run)]
    return out


# the two batches of 17 and 11 take the longest (10-40 s each, more where the kernel cache is cold): slow;
# the batch of 3 keeps the comparison in the development loop
LONG = pytest.mark.slow


@pytest.mark.parametrize("n, fluid, load_n, spheres", [pytest.param(17, False, 2e-9, False, marks=LONG),
                                                       pytest.param(11, True, 2e-9, True, marks=LONG),
                                                       (3, True, 2e-7, False)])
def test_lane_kernel_advances_the_scalar_kernels_tails(n, fluid, load_n, spheres):
    """Ragged batches (padded to whole groups: 17 in 3 groups of 8, 11 and 3 in groups of 4), clamped and driven bases, damping, S8, Stokes spheres,
    and tip loads up to bends that take the rotation vector's acos branch: every record of
    positions, velocities and directors of 3000 steps against the scalar kernel's, to round-off."""
    model = _tails(n, fluid, load_n, spheres)
    dt = 0.5 * Simulator(model, 1e-9).stable_dt_s
    lane, rec, ref, rec_ref = _pair(model, dt, n_steps=3000, record_every=500, record_directors=True)
    assert lane.uses_lanes and not ref.uses_lanes
    assert np.array_equal(rec.times_s, rec_ref.times_s) and rec.positions_m.shape == (n, 6, model.n_nodes, 3)
    moved = np.abs(rec_ref.positions_m - model.positions[:, None]).max()
    assert moved > 1e-6
    assert np.abs(rec.positions_m - rec_ref.positions_m).max() <= 1e-10 * moved
    assert np.abs(rec.velocities_m_per_s - rec_ref.velocities_m_per_s).max() <= 1e-9 * np.abs(rec_ref.velocities_m_per_s).max()
    assert np.abs(rec.directors - rec_ref.directors).max() <= 1e-10
    for name in ("x", "v", "q", "w"):
        got, want = getattr(lane.state, name), getattr(ref.state, name)
        assert np.abs(got - want).max() <= 1e-9 * max(np.abs(want).max(), 1e-30), name
    assert lane.state.step == ref.state.step == 3000


def test_lane_launches_cut_at_records_give_the_bits_of_one_launch():
    model = _tails(9, True, spheres=True)
    dt = 0.5 * Simulator(model, 1e-9).stable_dt_s
    one = Simulator(model, dt, use_lanes=True)
    rec_one = one.run(n_steps=1200, record_every=200)
    cut = Simulator(model, dt, use_lanes=True)
    parts = [cut.run(n_steps=n, record_every=200) for n in (200, 600, 400)]
    assert np.array_equal(np.concatenate([p.positions_m for p in parts], axis=1), rec_one.positions_m)
    assert np.array_equal(cut.state.x, one.state.x) and np.array_equal(cut.state.w, one.state.w)


def test_batches_sharing_a_workspace_interleaved_give_the_bits_of_each_alone():
    """Two models of one size class (so one Workspace of fields, loaded with one model's static
    arrays at a time) launched in turn: each gives the bits it gives run alone; the class holds
    the larger model, and the Workspace is made again after Taichi is initialised again."""
    a, b = _tails(9, True, spheres=True), _tails(12, False)
    la, lb = L.LaneBatch(a), L.LaneBatch(b)
    assert la.width == lb.width and WS.capacity(la.groups) == WS.capacity(lb.groups)
    assert WS.capacity(a.n_nodes) == WS.capacity(b.n_nodes)
    dt = 0.5 * min(Simulator(m, 1e-9).stable_dt_s for m in (a, b))
    alone = []
    for m in (a, b):
        sim = Simulator(m, dt, use_lanes=True)
        alone.append(np.concatenate([sim.run(n_steps=300, record_every=100).positions_m for _ in range(3)], axis=1))
    sims = [Simulator(m, dt, use_lanes=True) for m in (a, b)]
    parts = [[], []]
    for _ in range(3):
        for k in (0, 1):
            parts[k].append(sims[k].run(n_steps=300, record_every=100).positions_m)
    for k in (0, 1):
        assert np.array_equal(np.concatenate(parts[k], axis=1), alone[k])
    make = L.WORKSPACES[la.width]
    space = WS.of_class(make, la.groups, a.n_nodes, a.waveform_params.shape[1])
    assert space is WS.of_class(make, lb.groups, b.n_nodes, b.waveform_params.shape[1])
    try:  # Taichi initialised again (here for 2 threads): its fields are gone, and new ones are made
        runtime.init("cpu", 2)
        again = Simulator(a, dt, use_lanes=True).run(n_steps=300, record_every=100).positions_m
        assert WS.of_class(make, la.groups, a.n_nodes, a.waveform_params.shape[1]) is not space
        assert np.array_equal(again, alone[0][:, :3])
    finally:
        runtime.init("cpu", 1)
    assert WS.capacity(8) == 8 and WS.capacity(9) == 16 and WS.capacity(64) == 64 and WS.capacity(65) == 128


def test_a_lane_run_that_goes_unstable_says_which_system_and_when():
    model = _tails(10, False)
    stable = Simulator(model, 1e-9).stable_dt_s
    sim = Simulator(model, 40 * stable, allow_unstable_dt=True, use_lanes=True)
    with pytest.raises(InstabilityError) as err:
        sim.run(n_steps=20000, record_every=10)
    e = err.value
    assert 0 <= e.system < 10 and 0 < e.step <= 20000 and e.stable_dt_s == stable
    assert e.records is not None and np.all(e.records.times_s < e.time_s)
    assert np.all(np.isfinite(e.records.positions_m))


def test_the_simulator_gives_the_lane_kernel_what_it_models():
    assert Simulator(_tails(L.MIN_BATCH, True, spheres=True), 1e-9).uses_lanes
    assert not Simulator(_tails(L.MIN_BATCH - 1, True), 1e-9).uses_lanes  # fewer than MIN_BATCH systems
    assert L.width_for(8) == L.width_for(15) == 4 and L.width_for(16) == 8  # the batch alone sets the width
    assert Simulator(_tails(16, True), 1e-9).lane_width == 8 and Simulator(_tails(8, True), 1e-9).lane_width == 4
    assert not Simulator(_tails(8, True), 1e-9, parts=1, use_lanes=False).uses_lanes
    assert Simulator(_tails(3, True), 1e-9, use_lanes=True).uses_lanes
    with pytest.raises(InputError, match="use_lanes"):
        Simulator(_tails(3, True), 1e-9, use_lanes="yes")


def _swimmers(base_motion: str, n: int = 9) -> Model:
    """Reduced two-tail swimmers of several tail lengths: a head rod with its Stokes sphere and two
    tails on driven joints (displacement: the drive moves the base; leg-tip: it also turns it)."""
    designs = [SwimmerDesign().replace(swimmer_base_motion=base_motion, tail_length_m=0.6e-3 + 0.1e-3 * k,
                                       tail_elements=10, head_elements=6) for k in range(n)]
    return Model.stack([build_reduced(d)[0] for d in designs])


def _jointed_rods(n: int = 8) -> Model:
    """Two rods held end to end by a rigid joint (position and orientation springs) under a tip load."""
    systems = []
    for k in range(n):
        s = System()
        a, b = (s.add_rod(cantilever_tail(length_m=1e-3, width_m=100e-6, thickness_m=10e-6, n_elements=6,
                                          youngs_modulus_pa=1.7e6, density_kg_m3=965.0, base_m=(x, 0.0, 0.0),
                                          name=name))
                for name, x in (("a", 0.0), ("b", 1e-3)))
        s.clamp(a, 0)
        s.add_joint(a, -1, b, 0)
        s.add_point_force(b, -1, (0.0, 0.3, 1.0), Tabulated(0.0, 2e-3, (0.0, 2e-9 * (1 + k))))
        s.add_slender_body_drag(a, 1e-3)
        s.add_slender_body_drag(b, 1e-3)
        systems.append(s)
    return Model.stack(systems)


@pytest.mark.parametrize("which", ["displacement", "leg-tip", "rigid"])
def test_lane_kernel_advances_the_scalar_kernels_joints(which):
    """Driven joints that move (displacement) and move and turn (leg-tip) the tail bases of reduced
    swimmers, and a rigid joint holding two rods end to end, against the scalar kernel.

    The joint springs are stiff, so round-off in the velocities grows to about 1e-9 of their scale
    within these 4000 steps in the scalar kernel itself: the velocities are held to the scalar
    kernel's own change when its initial positions move by 1e-15 of themselves."""
    model = _jointed_rods() if which == "rigid" else _swimmers(which)
    assert model.n_joints > 0 and L.supports(model)
    dt = 0.5 * Simulator(model, 1e-9).stable_dt_s
    run = dict(n_steps=4000, record_every=500, record_directors=True)
    lane, rec, ref, rec_ref = _pair(model, dt, **run)
    assert lane.uses_lanes and not ref.uses_lanes
    nudged = Simulator(model, dt, use_lanes=False)
    nudged.state.x[...] *= 1.0 + 1e-15
    rec_nudged = nudged.run(**run)
    moved = np.abs(rec_ref.positions_m - model.positions[:, None]).max()
    assert moved > 1e-6
    assert np.abs(rec.positions_m - rec_ref.positions_m).max() <= 1e-10 * moved
    scale = np.abs(rec_ref.velocities_m_per_s).max()
    spread = np.abs(rec_nudged.velocities_m_per_s - rec_ref.velocities_m_per_s).max()
    assert 0.0 < spread <= 1e-8 * scale
    assert np.abs(rec.velocities_m_per_s - rec_ref.velocities_m_per_s).max() <= 3.0 * spread
    assert np.abs(rec.directors - rec_ref.directors).max() <= 1e-10


def _pressed_rods(n: int = 9) -> Model:
    """Two clamped rods side by side, overlapping by a little more in each system, so that Eq. S7
    pushes them apart from the first step, with a point load pressing one back against the other."""
    systems = []
    for k in range(n):
        s = System()
        kw = dict(length_m=1e-3, width_m=100e-6, thickness_m=10e-6, n_elements=7, youngs_modulus_pa=1.7e6,
                  density_kg_m3=965.0, normal=(0.0, 1.0, 0.0))
        a = s.add_rod(cantilever_tail(base_m=(0.0, 0.0, 0.0), name="a", **kw))
        r = s.rods[a].radius_m[0]
        b = s.add_rod(cantilever_tail(base_m=(0.0, (2.0 - 0.05 * (1 + k)) * r, 0.0), name="b", **kw))
        s.clamp(a, 0)
        s.clamp(b, 0)
        s.add_contact(a, b, elements_a=(1, 7), elements_b=(1, 7), stiffness_kg_per_s2=2.0 + k, damping_kg_per_s=1e-6)
        s.add_point_force(b, -1, (0.0, -1.0, 0.0), Tabulated(0.0, 1e-4, (0.0, 1e-7)))
        s.add_slender_body_drag(a, 1e-3)
        s.add_slender_body_drag(b, 1e-3)
        systems.append(s)
    return Model.stack(systems)


def _full_swimmers(n: int = 8) -> Model:
    """Full swimmers (legs, tails, muscle bundle (S5-S6), contact (S7)) of several muscle forces."""
    designs = [SwimmerDesign().replace(swimmer_model="full", tail_elements=6, legs_elements=4, muscle_elements=6,
                                       muscle_peak_force_n=(1.0 + 0.1 * k) * 7.64e-6, muscle_ramp_s=1e-4)
               for k in range(n)]
    return Model.stack([build_full(d)[0] for d in designs])


@pytest.mark.slow  # two compilations of each kernel with muscles and contact, and three runs each: about a minute
@pytest.mark.parametrize("which", ["contact", "full"])
def test_lane_kernel_advances_the_scalar_kernels_muscles_and_contact(which):
    """Eq. S7 between rods pressed together, and full swimmers whose muscle bundles (S5-S6) pull
    on the legs with contact among them, against the scalar kernel: every record, to round-off.

    Contact switches on and off with the overlap and bends the pressed rods by tens of degrees,
    so round-off grows in the scalar kernel itself: every record is held to the scalar kernel's
    own change when its initial positions move by 1e-15 of themselves (positions relative to how
    far they moved)."""
    model = _pressed_rods() if which == "contact" else _full_swimmers()
    assert model.n_contacts and (which == "contact" or model.n_muscles)
    dt = 0.5 * Simulator(model, 1e-9).stable_dt_s
    run = dict(n_steps=3000, record_every=500, record_directors=True)
    lane, rec, ref, rec_ref = _pair(model, dt, **run)
    assert lane.uses_lanes and not ref.uses_lanes
    nudged = Simulator(model, dt, use_lanes=False)
    nudged.state.x[...] *= 1.0 + 1e-15
    rec_nudged = nudged.run(**run)
    moved = np.abs(rec_ref.positions_m - model.positions[:, None]).max()
    assert moved > 1e-9  # the contact (and the muscles) moved the rods
    for key, floor in (("positions_m", 1e-12), ("velocities_m_per_s", 1e-9), ("directors", 1e-12)):
        got, ref_, own = (getattr(r, key) for r in (rec, rec_ref, rec_nudged))
        scale = moved if key == "positions_m" else np.abs(ref_).max()
        spread = max(np.abs(own - ref_).max(), floor * scale)  # the scalar kernel's own round-off
        assert scale > 0 and spread <= 1e-6 * scale
        assert np.abs(got - ref_).max() <= 3.0 * spread, key
    if which == "contact":  # each system pressed by its own overlap and stiffness: no two lanes alike
        tip = rec_ref.positions_m[:, -1, model.rod_nodes("b"), 1].mean(axis=1)
        assert np.min(np.abs(np.subtract.outer(tip, tip))[~np.eye(len(tip), dtype=bool)]) > 1e-9


def test_the_simulator_runs_full_swimmers_in_lanes_when_the_batch_pays():
    model = Model.stack([build_full(SwimmerDesign().replace(swimmer_model="full"))[0]] * L.MIN_BATCH)
    assert model.n_muscles and model.n_contacts and L.supports(model)
    assert Simulator(model, 1e-9).uses_lanes
    assert not Simulator(Model.stack([build_full(SwimmerDesign().replace(swimmer_model="full"))[0]] * (L.MIN_BATCH - 1)),
                         1e-9).uses_lanes