"""The State beside the Model: made by the model, advanced by the simulator, saved and loaded by
checkpoints; a run continued from a copied State gives the same bits as one run."""
from __future__ import annotations

import numpy as np
import pytest

from taichi_rods.errors import InputError
from taichi_rods.model.rod import Rod
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.state import State
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine


def _model(batch: int = 2) -> Model:
    systems = []
    for k in range(batch):
        s = System()
        s.prescribe_end(s.add_rod(Rod.straight(n_elements=12, length_m=1e-3, radius_m=17.8e-6, density_kg_m3=965.0,
                                               youngs_modulus_pa=1.78e5 * (1 + 0.1 * k))), 0,
                        Sine(10e-6, 60.0), (0, 0, 1))
        systems.append(s)
    return Model.stack(systems)


def test_model_makes_the_initial_state():
    m = _model()
    st = m.state()
    assert st.shapes() == {"x": (2, 13, 3), "v": (2, 13, 3), "q": (2, 12, 3, 3), "w": (2, 12, 3)}
    assert np.array_equal(st.x, m.positions) and np.array_equal(st.q, m.directors)
    assert not st.v.any() and not st.w.any() and st.step == 0 and st.time_s == 0.0
    assert st.status.shape == (2, 2) and not st.unstable_systems().size
    st.x[0, 0, 0] = 1.0
    assert m.positions[0, 0, 0] == 0.0  # the state owns its arrays


def test_a_run_continued_from_a_saved_state_is_bit_identical():
    m = _model()
    dt = 0.5 * stable_dt(m)
    whole = Simulator(m, dt)
    whole.run(n_steps=3000, record_every=1000)  # cuts on record intervals give the same bits (simulator.py)
    first = Simulator(m, dt)
    first.run(n_steps=1000, record_every=1000)
    saved = {k: np.array(v) for k, v in first.state.to_arrays().items()}  # as np.load gives them back
    second = Simulator(m, dt)
    second.load_state(State.from_arrays(saved, second.state))
    second.run(n_steps=2000, record_every=1000)
    for name in ("x", "v", "q", "w"):
        assert np.array_equal(getattr(whole.state, name), getattr(second.state, name)), name
    assert second.state.step == 3000 and second.state.time_s == whole.state.time_s == 3000 * dt


def test_a_state_that_does_not_fit_is_refused_naming_the_field():
    m = _model()
    like = m.state()
    good = like.to_arrays()
    with pytest.raises(InputError, match=r"ck: missing w"):
        State.from_arrays({k: v for k, v in good.items() if k != "w"}, like, "ck")
    with pytest.raises(InputError, match=r"ck\.x: expected shape \(2, 13, 3\)"):
        State.from_arrays({**good, "x": np.zeros((1, 13, 3))}, like, "ck")
    with pytest.raises(InputError, match=r"ck\.v: must be finite"):
        State.from_arrays({**good, "v": np.full((2, 13, 3), np.nan)}, like, "ck")
    with pytest.raises(InputError, match=r"ck\.step: got -1; allowed: an integer >= 0"):
        State.from_arrays({**good, "step": np.array(-1)}, like, "ck")
    with pytest.raises(InputError, match=r"ck\.step"):
        State.from_arrays({**good, "step": np.array(2.5)}, like, "ck")
    sim = Simulator(m, 0.5 * stable_dt(m))
    other = _model(batch=3).state()
    with pytest.raises(InputError, match=r"state\.x: expected shape"):
        sim.load_state(other)
