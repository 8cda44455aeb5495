"""The 8-lane step (benchmarks/lane_step.py) against the production kernel on the same inputs:
its rotations lane by lane (both branches of each), and whole runs of driven, damped, loaded
tails in and out of a fluid, ragged batches padded to whole groups."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taichi_rods import runtime
from taichi_rods.backend import ti
from taichi_rods import kernels
from taichi_rods.builders import cantilever_tail
from taichi_rods.simulator import Simulator
from taichi_rods.system import Model, System
from taichi_rods.waveforms import Sine, Tabulated
from taichi_rods_benchmarks import lane_step as L


@pytest.fixture(scope="module", autouse=True)
def taichi():
    runtime.init("cpu", 1)


def test_lane_layout_round_trips():
    a = np.arange(16 * 5 * 3, dtype=float).reshape(16, 5, 3)
    lanes = L.to_lanes(a)
    assert lanes.shape == (2, 5, 3, 8) and lanes[1, 2, 0, 3] == a[8 + 3, 2, 0]
    assert np.array_equal(L.from_lanes(lanes), a)


def test_lane_rotations_are_the_scalar_ones_in_every_lane():
    """exp(-[phi]x) and the rotation vector of Qn Qp^T, lanes mixing the series and the libm branch."""
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(3, 8)) * np.array([1e-4, 1e-3, 5e-3, 2e-2, 0.1, 0.5, 1e-6, 0.0])
    qa = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(8)])
    qa = np.stack([q * np.sign(np.linalg.det(q)) for q in qa])
    axes = rng.normal(size=(8, 3))
    angles = np.array([1e-4, 1e-3, 1e-2, 5e-2, 0.2, 0.6, 1.0, 0.0])  # the series below about 0.05 rad
    turn = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1)[:, None] * angles[:, None]).as_matrix()
    qb = np.einsum("kij,kjl->kil", turn, qa)
    p_in = ti.ndarray(dtype=L.lanes, shape=(3,))
    qa_in, qb_in = ti.ndarray(dtype=L.lanes, shape=(1, 1, 9)), ti.ndarray(dtype=L.lanes, shape=(1, 1, 9))
    rot_out, vec_out = ti.ndarray(dtype=L.lanes, shape=(9,)), ti.ndarray(dtype=L.lanes, shape=(3,))
    ref_rot, ref_vec = ti.ndarray(dtype=ti.f64, shape=(8, 9)), ti.ndarray(dtype=ti.f64, shape=(8, 3))
    p_in.from_numpy(phi)
    qa_in.from_numpy(qa.reshape(8, 9).T.reshape(1, 1, 9, 8))
    qb_in.from_numpy(qb.reshape(8, 9).T.reshape(1, 1, 9, 8))
    qs = ti.ndarray(dtype=ti.math.mat3, shape=(8, 2))
    qs.from_numpy(np.stack([qb, qa], axis=1))

    @ti.kernel
    def run(p: ti.types.ndarray(dtype=L.lanes, ndim=1), qn: ti.types.ndarray(dtype=L.lanes, ndim=3),
            r: ti.types.ndarray(dtype=L.lanes, ndim=1), vv: ti.types.ndarray(dtype=L.lanes, ndim=1),
            qsc: ti.types.ndarray(dtype=ti.math.mat3, ndim=2), rr: ti.types.ndarray(dtype=ti.f64, ndim=2),
            rv: ti.types.ndarray(dtype=ti.f64, ndim=2)):
        for _ in range(1):
            out = L.lane_rotation(p[0], p[1], p[2])
            for k in ti.static(range(9)):
                r[k] = out[k]
            vec = L.lane_rotation_vector(qn, 0, 0, 0)
            for c in ti.static(range(3)):
                vv[c] = vec[c]
            for k in ti.static(range(8)):
                m = kernels.rotation(ti.math.vec3(p[0][k], p[1][k], p[2][k]))
                for i, j in ti.static(ti.ndrange(3, 3)):
                    rr[k, 3 * i + j] = m[i, j]
                u = kernels.rotation_vector(qsc[k, 0], qsc[k, 1])
                for c in ti.static(range(3)):
                    rv[k, c] = u[c]

    # the lane rotation vector reads Qn and Qp from one array: element 0 is both here, so give it
    # Qn = qb and compare with the rotation vector of qb qa^T through a second call below
    two = ti.ndarray(dtype=L.lanes, shape=(1, 2, 9))
    two.from_numpy(np.stack([qa.reshape(8, 9).T, qb.reshape(8, 9).T], axis=0)[None])

    @ti.kernel
    def pair(qn: ti.types.ndarray(dtype=L.lanes, ndim=3), vv: ti.types.ndarray(dtype=L.lanes, ndim=1)):
        for _ in range(1):
            vec = L.lane_rotation_vector(qn, 0, 1, 0)
            for c in ti.static(range(3)):
                vv[c] = vec[c]

    run(p_in, qa_in, rot_out, vec_out, qs, ref_rot, ref_vec)
    assert np.abs(vec_out.to_numpy()).max() < 1e-12  # Q Q^T: no rotation
    pair(two, vec_out)
    got_rot, got_vec = rot_out.to_numpy().T, vec_out.to_numpy().T
    np.testing.assert_allclose(got_rot, ref_rot.to_numpy(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(got_vec, ref_vec.to_numpy(), rtol=0, atol=1e-14)
    assert np.abs(ref_vec.to_numpy()[5]).max() > 0.3  # a lane far beyond the series


def _tails(n: int, fluid: bool, load_n: float = 2e-9) -> Model:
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
        s.add_point_force(rod, -1, (0.0, 1.0, 0.3), Tabulated(0.0, 2e-3, (0.0, load_n * (1 + k))))
        s.set_damping(30.0 * k)
        systems.append(s)
    return Model.stack(systems)


@pytest.mark.parametrize("n, fluid, load_n", [(8, False, 2e-9), (11, True, 2e-9), (3, True, 2e-7)])
def test_lane_step_advances_the_production_kernels_tails(n, fluid, load_n):
    """Ragged batches (padded to 16 lanes), clamped and driven bases, damping, S8, and tip loads up
    to bends that take the rotation vector's acos branch: positions after 3000 steps in three
    launches against the production kernel's, to round-off."""
    model = _tails(n, fluid, load_n)
    dt = 0.5 * Simulator(model, 1e-9).stable_dt_s
    lane = L.LaneBatch(model, dt)
    for _ in range(3):
        lane.run(1000)
    sim = Simulator(model, dt)
    sim.run(n_steps=3000, record_every=1000)
    ref = sim.state.x
    moved = np.abs(ref - model.positions).max()
    assert moved > 1e-6
    assert np.abs(lane.positions_m() - ref).max() <= 1e-10 * moved
    assert np.abs(lane.velocities_m_per_s() - sim.state.v).max() <= 1e-9 * np.abs(sim.state.v).max()


def test_lane_step_refuses_what_it_does_not_model():
    s = System()
    rod = s.add_rod(cantilever_tail(length_m=1e-3, width_m=100e-6, thickness_m=10e-6, n_elements=6,
                                    youngs_modulus_pa=1.7e6, density_kg_m3=965.0))
    s.add_stokes_sphere(rod, 0, 1e-4, 1e-3)
    with pytest.raises(ValueError, match="Stokes spheres"):
        L.LaneBatch(Model.stack([s]), 1e-8)
