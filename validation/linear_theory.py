"""Small-amplitude elastohydrodynamics of base-driven tails: an independent reference for the
double-tail swimmer's velocity (the Sp curve of Fig. S10), written without the rod solver.

One tail along x in [0, L] with lateral displacement h(x, t), Eq. S8's drag (zeta_par =
zeta_perp / 2) as resistive force theory, inertia neglected, linearised (Wiggins & Goldstein,
PRL 80, 3879, 1998):

    zeta_perp h_t = -E I h_xxxx,   h(0) = y0(t), h_x(0) = theta0(t), h_xx(L) = h_xxx(L) = 0,

with y0 and theta0 the base's heave (across the tail) and turn: the muscle-loaded leg tip's
(base_motion "leg-tip"; "heave-only" drops the turn), or a prescribed displacement (base_motion
"displacement": a sine of amplitude A, or a triangle, whose odd harmonics k have amplitudes
8 A / (pi k)^2, and no turn). A harmonic h = Re[H e^(i w t)]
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

Everything the design feeds in is derived here from its raw fields, not taken from the model it
checks: the equivalent rod (Eqs. S3-S4), zeta_perp (S8), the sphere's drag (S9), and the leg's
tip compliance as a Timoshenko cantilever of the equivalent rod (the same physics as the rod
solver's, written apart from it).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from taichi_rods.swimmer.design import SwimmerDesign

# simulated vs this theory, per swimmer: the theory drops terms of relative order (tail slope)^2,
# a few 1e-3, and the body's recoil, and `fast` resolves a tail with 20 elements and fits the
# velocity over 4 periods; 10% is the bar of an independent check
AGREEMENT_TOLERANCE = 0.10
HARMONICS = 12  # a_12 / a_1 = exp(-0.31 (144 - 1)) ~ 1e-19 at the paper's f and C
TRIANGLE_HARMONICS = 401  # odd k up to 401: the thrust of k falls as k^-3.5, the tail is below 1e-8
POISSON_RATIO = 0.5  # PDMS, incompressible (the rod solver's default too)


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


def equivalent_rod(width_m: float, thickness_m: float, youngs_modulus_pa: float) -> tuple[float, float, float]:
    """(r, E_rod, E I) of a rectangular b x h beam bending across h: r = sqrt(b h / pi) keeps the
    area (Eq. S3), E I = E b h^3 / 12 is kept (Eq. S4), so E_rod = E I / (pi r^4 / 4)."""
    r = math.sqrt(width_m * thickness_m / math.pi)
    ei = youngs_modulus_pa * width_m * thickness_m**3 / 12.0
    return r, ei / (0.25 * math.pi * r**4), ei


def tail_drag_and_stiffness(d: SwimmerDesign) -> tuple[float, float]:
    """(zeta_perp, E I) of the tail: Eq. S8's 4 pi mu / ln(L / r) with the equivalent radius."""
    r, _, ei = equivalent_rod(d.tail_width_m, d.tail_thickness_m, d.material_pdms_youngs_modulus_pa)
    return 4.0 * math.pi * d.fluid_viscosity_pa_s / math.log(d.tail_length_m / r), ei


class LegTipCompliance(NamedTuple):
    """How far a leg's tip moves and turns per newton of tip load."""

    deflection_m_per_n: float
    rotation_rad_per_n: float


def leg_tip_compliance(d: SwimmerDesign) -> LegTipCompliance:
    """(deflection, rotation) of a leg's tip per newton of tip load: a Timoshenko cantilever,
    L^3 / 3 E I + L / (kappa G A) and L^2 / 2 E I, of the legs' equivalent rod (G = E_rod / 2 (1 + nu),
    kappa = 6 (1 + nu)^2 / (7 + 12 nu + 4 nu^2), Timoshenko's for a circle)."""
    r, e_rod, ei = equivalent_rod(d.legs_width_m, d.legs_thickness_m, d.material_pdms_youngs_modulus_pa)
    nu = POISSON_RATIO
    kappa = 6.0 * (1.0 + nu) ** 2 / (7.0 + 12.0 * nu + 4.0 * nu**2)
    shear = kappa * e_rod / (2.0 * (1.0 + nu)) * math.pi * r**2
    length = d.legs_length_m
    return LegTipCompliance(length**3 / (3.0 * ei) + length / shear, length**2 / (2.0 * ei))


def mean_pulse_force_n(d: SwimmerDesign) -> float:
    """The mean of Eq. S6's pulse train: the 0th Fourier coefficient, F_peak f sqrt(pi / C)."""
    return d.muscle_peak_force_n * d.muscle_frequency_hz * math.sqrt(math.pi / d.muscle_width_constant_1_per_s2)


def base_angle_rad(d: SwimmerDesign) -> float:
    """alpha: the tail's angle from the swimming axis, outward positive; for the muscle-driven
    motions at the mean muscle load (the reduced model starts its tails there)."""
    alpha = math.radians(d.tail_opening_angle_deg)
    if d.swimmer_base_motion == "leg-tip":
        alpha -= leg_tip_compliance(d).rotation_rad_per_n * (d.muscle_rest_force_n + mean_pulse_force_n(d))
    return alpha


def base_harmonics(d: SwimmerDesign) -> list[tuple[int, float, float]]:
    """(k, heave across the tail in m, turn in rad) of the base motion's k-th harmonic, k >= 1."""
    if d.swimmer_base_motion == "displacement":
        a = d.swimmer_drive_amplitude_m
        if d.swimmer_drive_waveform == "sine":
            return [(1, a, 0.0)]
        return [(k, 8.0 * a / (math.pi * k) ** 2, 0.0) for k in range(1, TRIANGLE_HARMONICS + 1, 2)]
    deflection, rotation = leg_tip_compliance(d)
    turn = rotation if d.swimmer_base_motion == "leg-tip" else 0.0
    across = math.cos(base_angle_rad(d))  # the leg tip moves along y; the tail is at alpha to x
    forces = pulse_harmonics(d.muscle_peak_force_n, d.muscle_frequency_hz, d.muscle_width_constant_1_per_s2)
    return [(k, f * deflection * across, f * turn) for k, f in enumerate(forces, start=1)]


def double_tail_velocity_m_per_s(d: SwimmerDesign) -> float:
    """U of the module docstring for a two-tail design (the reduced model's base motion)."""
    if d.swimmer_tail_count != 2:
        raise ValueError("swimmer.tail_count: the linear theory here covers the symmetric two-tail swimmer only")
    zeta, ei = tail_drag_and_stiffness(d)
    alpha = base_angle_rad(d)
    omega = 2.0 * math.pi * d.muscle_frequency_hz
    thrust = sum(mean_thrust_n(k * omega, zeta, ei, d.tail_length_m, heave, turn)
                 for k, heave, turn in base_harmonics(d))
    drag = 6.0 * math.pi * d.fluid_viscosity_pa_s * 0.5 * d.head_sphere_diameter_m + \
        2.0 * d.tail_length_m * zeta * (0.5 * math.cos(alpha) ** 2 + math.sin(alpha) ** 2)
    return 2.0 * thrust * math.cos(alpha) / drag
