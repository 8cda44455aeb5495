"""Ready-made rods for common set-ups, in SI units.

Where a rod's end is held (clamped or prescribed), the held element's directors are fixed,
and the discrete clamp acts at that element's centre (the slope is fixed over the whole held
element). `cantilever_tail` therefore places the held element so its midpoint is at the base
point: the free length from base to tip is then exactly `length_m`, and tip deflections and
frequencies converge at second order in the element length instead of first.
"""
from __future__ import annotations

import numpy as np

from . import geometry
from ..checks import finite, positive
from ..errors import InputError
from .rod import Rod


def cantilever_tail(*, length_m: float, width_m: float, thickness_m: float, n_elements: int,
                    youngs_modulus_pa: float, density_kg_m3: float, base_m=(0.0, 0.0, 0.0),
                    direction=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name: str = "tail") -> Rod:
    """A rectangular b x h tail converted to a rod (Eqs. S3-S4), held at node 0.

    The held first element straddles the base point, so the rod spans from
    base - l0/2 to base + length_m along direction, with l0 = length_m / (n_elements - 1/2).
    `normal` is d1, the direction of the beam's thickness (its soft bending direction).
    """
    if not isinstance(n_elements, (int, np.integer)) or n_elements < 3:
        raise InputError(f"{name}.n_elements: got {n_elements!r}; allowed: an integer >= 3")
    length = positive(f"{name}.length_m", length_m, unit="m")
    radius, e_rod = geometry.rectangular_beam_to_rod(width_m, thickness_m, youngs_modulus_pa)
    positive(f"{name}.density_kg_m3", density_kg_m3, unit="kg/m^3")
    d = finite(f"{name}.direction", direction, shape=(3,))
    d = d / np.linalg.norm(d)
    l0 = length / (n_elements - 0.5)
    start = finite(f"{name}.base_m", base_m, shape=(3,)) - 0.5 * l0 * d
    return Rod.straight(n_elements=int(n_elements), length_m=length + 0.5 * l0, radius_m=radius,
                        density_kg_m3=density_kg_m3, youngs_modulus_pa=e_rod, start_m=start,
                        direction=d, normal=normal, name=name)
