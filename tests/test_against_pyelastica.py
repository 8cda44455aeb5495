"""The same rod, end load and time step in PyElastica (an independent implementation of the
same Ref. 4 scheme) and here agree to round-off. SI inputs at the scale PyElastica accepts."""
import numpy as np
import pytest

elastica = pytest.importorskip("elastica")

from taichi_rods.model.rod import Rod  # noqa: E402
from taichi_rods.solver.simulator import Simulator  # noqa: E402
from taichi_rods.model.system import Model, System  # noqa: E402
from taichi_rods.model.waveforms import Tabulated  # noqa: E402

pytestmark = pytest.mark.slow  # 20,000 steps in PyElastica

N, LENGTH, RADIUS, DENSITY, E = 20, 1.0, 0.025, 1000.0, 1e6
FORCE = np.array([0.0, 1.0, 3.0])  # N, end load ramped over RAMP
RAMP, DT, STEPS = 0.05, 2e-5, 20000


def pyelastica_tip():
    from elastica import (BaseSystemCollection, Constraints, CosseratRod, EndpointForces, Forcing,
                          OneEndFixedBC, PositionVerlet)

    class Sim(BaseSystemCollection, Constraints, Forcing):
        pass

    sim = Sim()
    rod = CosseratRod.straight_rod(N, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), LENGTH, RADIUS,
                                   DENSITY, youngs_modulus=E, shear_modulus=E / 3.0)
    sim.append(rod)
    sim.constrain(rod).using(OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(EndpointForces, np.zeros(3), FORCE, ramp_up_time=RAMP)
    sim.finalize()
    stepper, t = PositionVerlet(), 0.0
    for _ in range(STEPS):
        t = stepper.step(sim, t, DT)
    return rod.position_collection[:, -1].copy(), rod.director_collection[..., -1].copy()


def taichi_rods_tip():
    rod = Rod.straight(n_elements=N, length_m=LENGTH, radius_m=RADIUS, density_kg_m3=DENSITY, youngs_modulus_pa=E,
                       shear_modulus_pa=E / 3.0, direction=(1, 0, 0), normal=(0, 0, 1))
    s = System()
    i = s.add_rod(rod)
    s.clamp(i, 0)
    mag = float(np.linalg.norm(FORCE))
    s.add_point_force(i, -1, FORCE / mag, Tabulated(0.0, RAMP, (0.0, mag)))
    sim = Simulator(Model.stack(s), DT)
    sim.run(n_steps=STEPS, record_every=STEPS)
    return sim.state.x[0, -1].copy(), sim.state.q[0, -1].copy()


def test_tip_position_and_directors_agree_with_pyelastica():
    x_ref, q_ref = pyelastica_tip()
    x, q = taichi_rods_tip()
    deflection = np.linalg.norm(x_ref - np.array([LENGTH, 0, 0]))
    assert deflection > 0.05 * LENGTH  # a real, nonlinear deflection, not a trivial state
    assert np.linalg.norm(x - x_ref) / deflection < 1e-10
    np.testing.assert_allclose(q, q_ref, atol=1e-8)
