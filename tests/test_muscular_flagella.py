"""PyElastica's muscular flagellum (the `muscular-flagella` case): the model pieces it added (a rod's
section set directly, a muscle that keeps its elasticity, a muscle anchored beside another rod,
one rod's own damping, S8's mass-weighted element velocity), the case's measures, and the model
against PyElastica 1.0 running the same example over a short window."""
import math

import numpy as np
import pandas as pd
import pytest

from taichi_rods.errors import InputError
from taichi_rods.model.layouts import ELEMENT, MUSCLE, MUSCLE_INDEX, SPHERE, VORONOI
from taichi_rods.model.rod import Rod
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine
from taichi_rods.solver.simulator import Simulator
from taichi_rods_validation import flagellum_model as F
from taichi_rods_validation import muscular_flagella as C


def test_the_tail_takes_its_section_from_the_reference_radius_and_its_mass_from_its_own():
    model = F.flagellum_model(0.01)
    ep, vp = model.element_params[0], model.voronoi_params[0]
    body = model.rod_elements("body")
    plain = Rod.straight(n_elements=F.N_BODY, length_m=F.BODY_LENGTH_M, radius_m=F.TAIL_RADIUS_M,
                         density_kg_m3=F.BODY_DENSITY_KG_M3, youngs_modulus_pa=F.BODY_YOUNGS_MODULUS_PA,
                         shear_modulus_pa=F.shear_modulus(F.BODY_YOUNGS_MODULUS_PA))
    ratio2 = (F.REFERENCE_RADIUS_M / F.TAIL_RADIUS_M) ** 2
    tail = slice(body.start + F.N_HEAD, body.stop)
    np.testing.assert_allclose(ep[tail, ELEMENT.s + 2], plain.shear_stretch_stiffness_n[F.N_HEAD:, 2] * ratio2)
    np.testing.assert_allclose(ep[tail, ELEMENT.s], plain.shear_stretch_stiffness_n[F.N_HEAD:, 0] * ratio2
                               * F.TAIL_SHEAR_CORRECTION / (27.0 / 28.0))
    np.testing.assert_allclose(ep[tail, ELEMENT.j], plain.mass_second_moment_kg_m2[F.N_HEAD:, 0] * ratio2 ** 2)
    np.testing.assert_allclose(vp[F.N_HEAD:F.N_BODY - 1, VORONOI.b], plain.voronoi_bend_stiffness_n_m2[F.N_HEAD:, 0]
                               * ratio2 ** 2)
    # the head-tail region keeps the mean of its two elements' own values; the mass is the radius'
    head = F.body_rod().element_bend_stiffness_n_m2
    assert vp[F.N_HEAD - 1, VORONOI.b] == pytest.approx(0.5 * (head[F.N_HEAD - 1, 0] + head[F.N_HEAD, 0]))
    np.testing.assert_allclose(model.node_mass[0, model.rod_nodes("body")], Rod.straight(
        n_elements=F.N_BODY, length_m=F.BODY_LENGTH_M, radius_m=F.body_rod().radius_m,
        density_kg_m3=F.BODY_DENSITY_KG_M3, youngs_modulus_pa=1.0).node_mass_kg)


def test_a_section_of_the_wrong_shape_or_sign_is_refused():
    rod = Rod.straight(n_elements=4, length_m=1e-3, radius_m=1e-5, density_kg_m3=1e3, youngs_modulus_pa=1e6)
    with pytest.raises(InputError, match="shear_stretch_n"):
        rod.with_section(shear_stretch_n=np.ones((3, 3)))
    with pytest.raises(InputError, match="bend_twist_n_m2"):
        rod.with_section(bend_twist_n_m2=np.ones((4, 3)))
    with pytest.raises(InputError, match="inertia_kg_m2"):
        rod.with_section(inertia_kg_m2=-np.ones((4, 3)))
    assert rod.with_section(inertia_kg_m2=np.ones((4, 3))).mass_second_moment_kg_m2[0, 0] == 1.0


def _two_rods() -> tuple[System, int, int]:
    s = System()
    a = s.add_rod(Rod.straight(n_elements=6, length_m=1e-3, radius_m=1e-5, density_kg_m3=1e3,
                               youngs_modulus_pa=1e6, name="a"))
    b = s.add_rod(Rod.straight(n_elements=2, length_m=1e-4, radius_m=1e-5, density_kg_m3=1e3,
                               youngs_modulus_pa=1e4, start_m=(2e-4, 1e-5, 0.0), name="b"))
    return s, a, b


def test_muscle_rows_say_whether_it_cancels_its_elasticity_and_where_it_is_anchored():
    model = F.flagellum_model(0.01)
    assert model.n_muscles == 1
    row, par = model.muscle_index[0], model.muscle_params[0, 0]
    body = model.rod_elements("body")
    assert (row[MUSCLE_INDEX.anchor_0], row[MUSCLE_INDEX.anchor_1]) == (body.start + 4, body.start + 5)
    assert par[MUSCLE.cancel] == 0.0 and par[MUSCLE.anchor_k] == F.ANCHOR_STIFFNESS_N_PER_M
    assert par[MUSCLE.anchor_arm] == F.ANCHOR_ARM_M
    np.testing.assert_array_equal(par[MUSCLE.slice("anchor_normal")], (0.0, 0.0, 1.0))
    s, a, b = _two_rods()
    s.add_muscle(b, Sine(1e-6, 2.0))
    m = Model.stack(s)
    assert m.muscle_params[0, 0, MUSCLE.cancel] == 1.0 and m.muscle_index[0, MUSCLE_INDEX.anchor_0] == -1


def test_bad_anchors_and_dampers_are_refused():
    s, a, b = _two_rods()
    with pytest.raises(InputError, match="not a muscle"):
        s.anchor_muscle(b, a, (1, 2), stiffness_n_per_m=1.0, arm_m=1e-6)
    s.add_muscle(b, Sine(1e-6, 2.0), cancel_elasticity=False)
    with pytest.raises(InputError, match="elements"):
        s.anchor_muscle(b, a, (1, 6), stiffness_n_per_m=1.0, arm_m=1e-6)
    with pytest.raises(InputError, match="itself"):
        s.anchor_muscle(b, b, (0, 1), stiffness_n_per_m=1.0, arm_m=1e-6)
    with pytest.raises(InputError, match="arm_m"):
        s.anchor_muscle(b, a, (1, 2), stiffness_n_per_m=1.0, arm_m=0.0)
    with pytest.raises(InputError, match="cancel_elasticity"):
        s.add_muscle(b, Sine(1e-6, 2.0), cancel_elasticity=1)
    with pytest.raises(InputError, match="rotational_n_m_s"):
        s.add_rod_damping(b, 1.0, -1.0)
    with pytest.raises(InputError, match="element_velocity"):
        s.add_slender_body_drag(a, 1e-3, element_velocity="node")


def test_a_rods_damping_is_one_implicit_damper_per_node_and_element():
    s, a, b = _two_rods()
    s.add_rod_damping(b, 3.0, (1e-20, 2e-20))
    m = Model.stack(s)
    assert m.n_spheres == 3
    nodes = m.rod_nodes("b")
    np.testing.assert_allclose(m.sphere_params[0, :, SPHERE.translational], 3.0 * m.node_mass[0, nodes])
    np.testing.assert_allclose(m.sphere_params[0, :, SPHERE.rotational], (1e-20, 2e-20, 0.0))


def test_the_drag_weighs_the_nodes_by_mass_only_when_asked():
    s, a, b = _two_rods()
    s.add_slender_body_drag(a, 1e-3)
    s.add_slender_body_drag(b, 1e-3, element_velocity="mass")
    m = Model.stack(s)
    w = m.element_params[0, :, ELEMENT.drag_w]
    assert np.all(w[m.rod_elements("a")] == 0.5)
    np.testing.assert_allclose(w[m.rod_elements("b")], (1.0 / 3.0, 2.0 / 3.0))


def test_the_cases_measures_on_known_series():
    t = np.arange(0.0, 6.5 + 1e-9, 0.02)
    w = 2.0 * math.pi * 3.6
    ref = pd.DataFrame({"time_s": t, "com_x_m": -12e-6 * t + 3e-6 * np.sin(w * t) + 1e-6 * np.cos(2 * w * t),
                        "com_y_m": 5e-6 * np.sin(w * t)})
    assert C.swimming_velocity(ref) == pytest.approx(-12e-6, rel=1e-9)
    shifted = ref.assign(com_y_m=ref["com_y_m"] + math.sqrt(2.0) * 1e-7 * np.sin(w * t))  # RMS 1e-7, 0 at the start
    rms, net, rel = C.relative_rms(shifted, ref)
    assert net == pytest.approx(abs(ref["com_x_m"].iloc[-1] - ref["com_x_m"].iloc[0]))
    assert rms == pytest.approx(1e-7, rel=0.02) and rel == pytest.approx(rms / net)
    dt = C.record_step(8.0185e-8)
    assert dt <= 8.0185e-8 and C.RECORD_S / dt == pytest.approx(round(C.RECORD_S / dt), abs=1e-6)


def test_the_stored_references_cover_the_run():
    cpp = C.load_cpp()
    assert len(cpp) == 326 and cpp["time_s"].iloc[-1] == pytest.approx(6.5)
    assert cpp["com_x_m"].iloc[0] == pytest.approx(F.BODY_LENGTH_M / 2)  # the middle node, at the start
    pye, meta = C.load_pyelastica()
    assert pye["time_s"].iloc[-1] == pytest.approx(meta["time_reached_s"])
    assert meta["time_step_s"] == F.PEER_TIME_STEP_S and meta["cpu_time_s"] > 0
    np.testing.assert_allclose(pye.iloc[0][["com_x_m", "com_y_m"]], cpp.iloc[0][["com_x_m", "com_y_m"]])


WINDOW_S = 0.01


@pytest.mark.slow  # PyElastica steps the example 2e5 times (20-40 s)
def test_the_model_follows_pyelastica_running_the_example():
    from taichi_rods_validation.references.pyelastica_flagella import run as pyelastica_run

    pytest.importorskip("elastica")
    ref = pyelastica_run(WINDOW_S, every_s=0.002)
    model = F.flagellum_model(WINDOW_S)
    sim = Simulator(model, F.PEER_TIME_STEP_S, parts=1)
    rec = sim.run(n_steps=int(round(WINDOW_S / F.PEER_TIME_STEP_S)),
                  record_every=int(round(0.002 / F.PEER_TIME_STEP_S)))
    mid = rec.positions_m[0, :, F.MID_NODE]
    moved = np.abs(ref[1:, 1:3] - ref[0, 1:3]).max()
    assert moved > 1e-7  # the muscle has pulled the body well off its start
    # the same model stepped the same way: 0.1 nm apart in 1.5 um (6e-5; the muscle's stiff spring
    # mode, rung by its pre-stretch at the start, carries the round-off), held to 1e-3
    assert np.abs(mid[:, :2] - ref[1:, 1:3]).max() <= 1e-3 * moved
    com = (rec.positions_m[0, -1, model.rod_nodes("body")] * model.node_mass[0, model.rod_nodes("body"), None]).sum(0) \
        / model.node_mass[0, model.rod_nodes("body")].sum()
    np.testing.assert_allclose(com, ref[-1, 4:7], rtol=0, atol=1e-3 * moved)


@pytest.mark.slow  # both kernels compiled with muscles and anchors
def test_the_lane_kernel_advances_the_flagellum_as_the_scalar_kernel_does():
    model = Model.stack([F.flagellum_system(0.002) for _ in range(8)])
    model.muscle_params[:, 0, MUSCLE.anchor_k] *= 1.0 + 0.05 * np.arange(8)
    run = dict(n_steps=4000, record_every=1000, record_directors=True)
    lane = Simulator(model, F.PEER_TIME_STEP_S, use_lanes=True)
    ref = Simulator(model, F.PEER_TIME_STEP_S, use_lanes=False)
    rec, rec_ref = lane.run(**run), ref.run(**run)
    assert lane.uses_lanes and not ref.uses_lanes
    moved = np.abs(rec_ref.positions_m - model.positions[:, None]).max()
    assert moved > 1e-9
    assert np.abs(rec.positions_m - rec_ref.positions_m).max() <= 1e-9 * moved
    assert np.abs(rec.directors - rec_ref.directors).max() <= 1e-9
