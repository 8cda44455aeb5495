"""Shared fixtures: the paper's PDMS tail, small enough for quick tests, and the `fast`
validation suite, run once per session for every test that reads it."""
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


@pytest.fixture(scope="session")
def fast_suite(tmp_path_factory):
    """The whole `fast` validation suite, in this process, as CI runs it: (its folder, its exit
    code). test_validation_cases.py judges it; test_validate_dask.py compares Dask runs of two of
    its cases with it."""
    from taichi_rods_validation.runner import run_cases

    out = tmp_path_factory.mktemp("fast-suite")
    return out, run_cases(None, "fast", out)
