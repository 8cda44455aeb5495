"""Shared fixtures: the paper's PDMS tail, small enough for quick tests."""
import numpy as np
import pytest

from taichi_rods.model import geometry

WIDTH, THICKNESS, E_PDMS, RHO_PDMS = 100e-6, 10e-6, 1.7e6, 965.0


@pytest.fixture
def tail_props():
    radius, e_rod = geometry.rectangular_beam_to_rod(WIDTH, THICKNESS, E_PDMS)
    return {"radius_m": radius, "youngs_modulus_pa": e_rod, "density_kg_m3": RHO_PDMS,
            "EI": geometry.beam_bending_stiffness(WIDTH, THICKNESS, E_PDMS),
            "rhoA": RHO_PDMS * WIDTH * THICKNESS}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
