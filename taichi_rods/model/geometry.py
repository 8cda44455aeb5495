"""Closed-form relations of the paper: beam-to-rod conversion (S3-S4), drag coefficients
(S8-S9), Sperm number (S10) and frequency Reynolds number (Table S3). All SI."""
from __future__ import annotations

import math

from ..checks import positive
from ..errors import InputError


def rectangular_beam_to_rod(width_m: float, thickness_m: float, youngs_modulus_pa: float) -> tuple[float, float]:
    """Eqs. S3-S4: the rod (radius_m, youngs_modulus_pa) with the beam's area and bending stiffness.

    r = sqrt(b h / pi) keeps the area (mass per length); E_rod = b h^3 E / (3 pi r^4) keeps
    E I about the beam's thin axis, E b h^3 / 12.
    """
    b = positive("width_m", width_m, unit="m")
    h = positive("thickness_m", thickness_m, unit="m")
    e = positive("youngs_modulus_pa", youngs_modulus_pa, unit="Pa")
    r = math.sqrt(b * h / math.pi)
    return r, b * h**3 * e / (3.0 * math.pi * r**4)


def beam_bending_stiffness(width_m: float, thickness_m: float, youngs_modulus_pa: float) -> float:
    """E b h^3 / 12 in N m^2: the rectangular beam's stiffness about its thin axis."""
    return youngs_modulus_pa * width_m * thickness_m**3 / 12.0


def slender_body_perpendicular_drag(viscosity_pa_s: float, length_m: float, radius_m: float) -> float:
    """Eq. S8: zeta_perp = 4 pi mu / ln(L / r), in N s / m^2 (force per length per velocity)."""
    mu = positive("viscosity_pa_s", viscosity_pa_s, unit="Pa s")
    ratio = positive("length_m", length_m, unit="m") / positive("radius_m", radius_m, unit="m")
    if ratio <= math.e:
        raise InputError(f"length_m / radius_m = {ratio:.3g}: slender body theory needs L/r > e")
    return 4.0 * math.pi * mu / math.log(ratio)


def stokes_drag_coefficient(viscosity_pa_s: float, sphere_radius_m: float) -> float:
    """Eq. S9: 6 pi mu R, in N s / m."""
    return 6.0 * math.pi * viscosity_pa_s * sphere_radius_m


def stokes_rotational_drag_coefficient(viscosity_pa_s: float, sphere_radius_m: float) -> float:
    """Rotational Stokes drag of a sphere, 8 pi mu R^3, in N m s."""
    return 8.0 * math.pi * viscosity_pa_s * sphere_radius_m**3


def sperm_number(length_m: float, bending_stiffness_n_m2: float, perpendicular_drag_n_s_m2: float,
                 frequency_hz: float) -> float:
    """Eq. S10: Sp = L / (E I / (zeta_perp omega))^(1/4), omega = 2 pi f."""
    omega = 2.0 * math.pi * frequency_hz
    return length_m / (bending_stiffness_n_m2 / (perpendicular_drag_n_s_m2 * omega)) ** 0.25


def frequency_reynolds_number(fluid_density_kg_m3: float, amplitude_m: float, frequency_hz: float,
                              length_m: float, viscosity_pa_s: float) -> float:
    """Table S3: Re_f = rho A f L / mu."""
    return fluid_density_kg_m3 * amplitude_m * frequency_hz * length_m / viscosity_pa_s
