"""Small-amplitude elastohydrodynamics of base-driven tails: an independent reference for the
double-tail swimmer's velocity (the Sp curve of Fig. S10), written without the rod solver.

One tail along x in [0, L] with lateral displacement h(x, t), Eq. S8's drag (zeta_par =
zeta_perp / 2) as resistive force theory, inertia neglected, linearised (Wiggins & Goldstein,
PRL 80, 3879, 1998):

    zeta_perp h_t = -E I h_xxxx,   h(0) = y0(t), h_x(0) = theta0(t), h_xx(L) = h_xxx(L) = 0,

with y0 and theta0 the leg tip's heave (across the tail) and turn. A harmonic h = Re[H e^(i w t)]
solves H'''' = -i (w zeta_perp / E I) H. To second order the mean force the tail puts on the body,
along the tail towards its base (positive = propulsive), is

    T = -(zeta_perp - zeta_par) int_0^L <h_t h_x> dx,   <h_t h_x> = Re[i w H conj(H')] / 2.

Harmonics of different frequency do not mix in the mean, so T sums over the harmonics of Eq. S6's
pulse train, whose periodic part has amplitudes a_k = 2 F_peak f sqrt(pi / C) exp(-(k w)^2 / 4C).
The swimmer's velocity balances N symmetric tails' thrust against the S9 sphere and the tails'
own drag when carried along the swimming axis at an angle alpha (opening angle plus the mean
load's turn of the base):

    U = N T cos(alpha) / (6 pi mu R + N L (zeta_par cos^2 alpha + zeta_perp sin^2 alpha)).

A single tail makes the body sway and yaw at first order; this reference covers N = 2 only.
"""
from __future__ import annotations

import math

import numpy as np

from taichi_rods import geometry
from taichi_rods.swimmer import base_turn_rad_per_n, leg_compliance, mean_pulse_force_n
from taichi_rods.swimmer_design import SwimmerDesign
from taichi_rods.swimmer_run import tail_properties

# simulated vs this theory, per swimmer: the theory drops terms of relative order (tail slope)^2,
# a few 1e-3, and the body's recoil, and `fast` resolves a tail with 20 elements and fits the
# velocity over 4 periods; 10% is the bar of an independent check
AGREEMENT_TOLERANCE = 0.10
HARMONICS = 12  # a_12 / a_1 = exp(-0.31 (144 - 1)) ~ 1e-19 at the paper's f and C


def _roots(omega: float, zeta_perp: float, ei: float) -> np.ndarray:
    """The four roots m of m^4 = -i w zeta_perp / E I."""
    q = (omega * zeta_perp / ei) ** 0.25
    return q * np.exp(-1j * np.pi / 8) * np.array([1.0, 1j, -1.0, -1j])


def tail_coefficients(omega: float, zeta_perp: float, ei: float, length_m: float, heave_m: float,
                      pitch_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(c, m) with H(x) = sum_j c_j exp(m_j x) for base heave H(0) and pitch H'(0), free tip."""
    m = _roots(omega, zeta_perp, ei)
    tip = np.exp(m * length_m)
    a = np.array([np.ones(4), m, m**2 * tip, m**3 * tip])
    c = np.linalg.solve(a, np.array([heave_m, pitch_rad, 0.0, 0.0], dtype=complex))
    return c, m


def tail_shape(omega: float, zeta_perp: float, ei: float, length_m: float, heave_m: float, pitch_rad: float,
               x_m: np.ndarray, derivative: int = 0) -> np.ndarray:
    """The complex amplitude H (or its derivative-th x derivative) at x_m."""
    c, m = tail_coefficients(omega, zeta_perp, ei, length_m, heave_m, pitch_rad)
    return np.exp(np.outer(np.asarray(x_m, dtype=float), m)) @ (c * m**derivative)


def mean_thrust_n(omega: float, zeta_perp: float, ei: float, length_m: float, heave_m: float,
                  pitch_rad: float) -> float:
    """T for one harmonic of angular frequency omega, the integral taken in closed form."""
    c, m = tail_coefficients(omega, zeta_perp, ei, length_m, heave_m, pitch_rad)
    dc = np.conj(c * m)
    # exponent of exp(m_j x) conj(exp(m_k x)); never 0: the roots' angles are -pi/8 + k pi/2, so
    # no m_k equals -conj(m_j)
    s = m[:, None] + np.conj(m)[None, :]
    integral = (np.exp(s * length_m) - 1.0) / s
    h_hx = np.sum(c[:, None] * dc[None, :] * integral)   # int_0^L H conj(H') dx
    return float(-(zeta_perp - 0.5 * zeta_perp) * 0.5 * np.real(1j * omega * h_hx))


def pulse_harmonics(peak_n: float, frequency_hz: float, width_constant_1_per_s2: float,
                    n: int = HARMONICS) -> np.ndarray:
    """Amplitudes a_1..a_n (N) of the periodic part of Eq. S6's Gaussian pulse train."""
    k = np.arange(1, n + 1)
    omega = 2.0 * math.pi * frequency_hz
    c = width_constant_1_per_s2
    return 2.0 * peak_n * frequency_hz * math.sqrt(math.pi / c) * np.exp(-(k * omega) ** 2 / (4.0 * c))


def base_angle_rad(d: SwimmerDesign) -> float:
    """alpha: the tail's angle from the swimming axis, outward positive, at the mean muscle load
    (the reduced model starts its tails there)."""
    mean_load = d.muscle_rest_force_n + mean_pulse_force_n(d)
    return math.radians(d.tail_opening_angle_deg) - base_turn_rad_per_n(d) * mean_load


def double_tail_velocity_m_per_s(d: SwimmerDesign) -> float:
    """U of the module docstring for a two-tail design (reduced model's base motion)."""
    if d.swimmer_tail_count != 2:
        raise ValueError("swimmer.tail_count: the linear theory here covers the symmetric two-tail swimmer only")
    comp = leg_compliance(d)
    tail = tail_properties(d)
    zeta, ei = tail["zeta_perp_n_s_per_m2"], tail["bending_stiffness_n_m2"]
    alpha = base_angle_rad(d)
    turn = base_turn_rad_per_n(d)
    omega = 2.0 * math.pi * d.muscle_frequency_hz
    amplitudes = pulse_harmonics(d.muscle_peak_force_n, d.muscle_frequency_hz, d.muscle_width_constant_1_per_s2)
    thrust = sum(mean_thrust_n(k * omega, zeta, ei, d.tail_length_m, a * comp.deflection_m_per_n * math.cos(alpha),
                               a * turn) for k, a in enumerate(amplitudes, start=1))
    drag = geometry.stokes_drag_coefficient(d.fluid_viscosity_pa_s, 0.5 * d.head_sphere_diameter_m) + \
        2.0 * d.tail_length_m * zeta * (0.5 * math.cos(alpha) ** 2 + math.sin(alpha) ** 2)
    return 2.0 * thrust * math.cos(alpha) / drag
