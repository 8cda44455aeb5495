"""The small-amplitude reference (validation/linear_theory.py) against identities and limits
derived apart from it: boundary conditions, quadrature of the shape, the thrust as boundary
terms (integrating zeta h_t = -E I h_xxxx by parts), the Sp^4 rise, the large-Sp plateau
zeta omega y0^2 / 8 of a heaved tail, and the Fourier series of the S6 pulse train."""
import math

import numpy as np
import pytest

from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.model.waveforms import GaussianPulseTrain
from taichi_rods_validation import linear_theory as lt

ZETA = 2.9e-3     # N s / m^2, about the paper's tail in 1.15 mPa s
EI = 1.42e-14     # N m^2, 100 um x 10 um PDMS
OMEGA = 2 * math.pi * 4.2


def length_for(sp: float) -> float:
    return sp / (OMEGA * ZETA / EI) ** 0.25


@pytest.mark.parametrize("heave, pitch", [(20e-6, 0.0), (0.0, 0.06), (20e-6, 0.06), (20e-6, -0.06)])
def test_shape_meets_the_boundary_conditions(heave, pitch):
    length = length_for(2.0)
    x = np.array([0.0, length])
    h = [lt.tail_shape(OMEGA, ZETA, EI, length, heave, pitch, x, k) for k in range(4)]
    scale = abs(heave) + abs(pitch) * length
    assert abs(h[0][0] - heave) < 1e-12 * scale
    assert abs(h[1][0] - pitch) < 1e-12 * scale / length
    assert abs(h[2][1]) < 1e-10 * scale / length**2
    assert abs(h[3][1]) < 1e-10 * scale / length**3


@pytest.mark.parametrize("sp", [0.8, 2.0, 5.0])
@pytest.mark.parametrize("heave, pitch", [(20e-6, 0.0), (20e-6, 0.06), (20e-6, -0.06)])
def test_thrust_integral_equals_quadrature_and_boundary_terms(sp, heave, pitch):
    length = length_for(sp)
    t = lt.mean_thrust_n(OMEGA, ZETA, EI, length, heave, pitch)
    x = np.linspace(0.0, length, 20001)
    hh = lt.tail_shape(OMEGA, ZETA, EI, length, heave, pitch, x)
    hx = lt.tail_shape(OMEGA, ZETA, EI, length, heave, pitch, x, 1)
    quad = -(ZETA / 2) * np.trapezoid(0.5 * np.real(1j * OMEGA * hh * np.conj(hx)), x)
    # int <h_t h_x> = (E I / zeta) <h_xxx h_x - h_xx^2 / 2> at the base (free tip), so
    # T = -(E I / 2) (Re[H''' conj(H')] - |H''|^2 / 2) / 2 there
    b = [lt.tail_shape(OMEGA, ZETA, EI, length, heave, pitch, np.array([0.0]), k)[0] for k in (1, 2, 3)]
    boundary = -(EI / 2) * 0.5 * (np.real(b[2] * np.conj(b[0])) - 0.5 * abs(b[1]) ** 2)
    assert t == pytest.approx(quad, rel=1e-6)
    assert t == pytest.approx(boundary, rel=1e-9)


def test_heaved_tail_thrust_rises_as_sp4_and_plateaus_at_zeta_omega_y0_squared_over_8():
    y0 = 20e-6
    t1, t2 = (lt.mean_thrust_n(OMEGA, ZETA, EI, length_for(sp), y0, 0.0) for sp in (0.1, 0.12))
    assert math.log(t2 / t1) / math.log(0.12 / 0.1) == pytest.approx(4.0, abs=0.01)
    plateau = ZETA * OMEGA * y0**2 / 8  # semi-infinite tail: |H''(0)| = q^2 y0
    assert lt.mean_thrust_n(OMEGA, ZETA, EI, length_for(15.0), y0, 0.0) == pytest.approx(plateau, rel=1e-6)
    assert lt.mean_thrust_n(OMEGA, ZETA, EI, length_for(2.0), y0, 0.0) > 0.0


def test_pulse_harmonics_rebuild_the_s6_pulse_train():
    f, c, peak = 4.2, 556.0, 7.64e-6
    train = GaussianPulseTrain(rest=0.0, peak=peak, frequency_hz=f, width_constant_1_per_s2=c)
    t = np.linspace(5.0 / f, 6.0 / f, 401)        # a period far from the first pulse
    exact = np.asarray(train(t), dtype=float)
    a = lt.pulse_harmonics(peak, f, c)
    k = np.arange(1, len(a) + 1)
    series = peak * f * math.sqrt(math.pi / c) + np.cos(np.outer(2 * math.pi * f * (t - 0.5 / f), k)) @ a
    assert np.max(np.abs(series - exact)) < 1e-9 * peak


def test_velocity_needs_two_tails_and_scales_with_amplitude_squared():
    d = SwimmerDesign()
    with pytest.raises(ValueError, match="tail_count"):
        lt.double_tail_velocity_m_per_s(d.replace(swimmer_tail_count=1))
    u = lt.double_tail_velocity_m_per_s(d)
    assert u > 0
    # twice the muscle's active force: base heave and turn double, the mean load's turn changes
    # alpha only slightly, so the velocity grows about fourfold
    u2 = lt.double_tail_velocity_m_per_s(d.replace(muscle_peak_force_n=2 * d.muscle_peak_force_n))
    assert u2 / u == pytest.approx(4.0, rel=0.03)


def test_theory_inputs_written_apart_from_the_model_agree_with_it():
    """The theory derives rod, drag and leg compliance from the raw fields in its own code; the
    model's versions of the same formulas must give the same numbers."""
    from taichi_rods.swimmer.build import leg_compliance, mean_pulse_force_n
    from taichi_rods.swimmer.run import tail_properties

    for d in (SwimmerDesign(), SwimmerDesign(tail_thickness_m=7.5e-6, tail_length_m=0.6e-3, legs_length_m=0.7e-3,
                                              legs_thickness_m=60e-6, fluid_viscosity_pa_s=2e-3)):
        zeta, ei = lt.tail_drag_and_stiffness(d)
        props = tail_properties(d)
        assert zeta == pytest.approx(props["zeta_perp_n_s_per_m2"], rel=1e-12)
        assert ei == pytest.approx(props["bending_stiffness_n_m2"], rel=1e-12)
        deflection, rotation = lt.leg_tip_compliance(d)
        c = leg_compliance(d)
        assert deflection == pytest.approx(c.deflection_m_per_n, rel=1e-12)
        assert rotation == pytest.approx(c.rotation_rad_per_n, rel=1e-12)
        assert lt.mean_pulse_force_n(d) == pytest.approx(mean_pulse_force_n(d), rel=1e-12)


def test_triangle_drive_harmonics_rebuild_the_triangle_wave():
    from taichi_rods.model.waveforms import Triangle

    d = SwimmerDesign(swimmer_base_motion="displacement", swimmer_drive_waveform="triangle")
    a = d.swimmer_drive_amplitude_m
    f = d.muscle_frequency_hz
    t = np.linspace(0.0, 1.0 / f, 257)
    harmonics = lt.base_harmonics(d)
    assert all(turn == 0.0 for _, _, turn in harmonics)
    series = sum((-1) ** ((k - 1) // 2) * heave * np.sin(2 * math.pi * k * f * t) for k, heave, _ in harmonics)
    exact = Triangle(amplitude=a, frequency_hz=f)(t)
    assert np.max(np.abs(series - exact)) < 2e-3 * a   # the series' tail beyond k = 401


def test_displacement_drive_is_one_sine_of_the_amplitude_and_scales_as_its_square():
    d = SwimmerDesign(swimmer_base_motion="displacement")
    assert lt.base_harmonics(d) == [(1, d.swimmer_drive_amplitude_m, 0.0)]
    assert lt.base_angle_rad(d) == 0.0   # no mean-load turn without the muscle
    u = lt.double_tail_velocity_m_per_s(d)
    assert u > 0
    assert lt.double_tail_velocity_m_per_s(d.replace(swimmer_drive_amplitude_m=40e-6)) == pytest.approx(4 * u, rel=1e-12)
    # a triangle of the same peak has the smaller fundamental (8 / pi^2) and so less thrust
    tri = lt.double_tail_velocity_m_per_s(d.replace(swimmer_drive_waveform="triangle"))
    assert (8 / math.pi**2) ** 2 * u < tri < u
