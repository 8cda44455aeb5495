"""The paper-step subset: which points it runs, and how it compares the two steps (no simulation)."""
from __future__ import annotations

import numpy as np
import pytest

from taichi_rods_validation import frequency_response as fr
from taichi_rods_validation import paper_step_check as psc
from taichi_rods_validation import sperm_collapse as sc
from taichi_rods_validation.common import Tail
from taichi_rods_validation.references.beam_analytic import cantilever_natural_frequencies_hz


@pytest.mark.parametrize("length_m", fr.LENGTHS_M)
def test_the_frequency_subset_is_both_ends_of_the_grid_and_the_points_around_f1(length_m):
    tail = Tail(length_m=length_m)
    res = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2, tail.mass_per_length_kg_per_m, 4)
    grid = fr.frequencies_hz(res, 40)
    sub = psc.subset_frequencies_hz(res, 40)
    assert set(sub) <= set(grid) and sub[0] == grid[0] and sub[-1] == grid[-1]
    near = sub[1:-1]
    assert len(near) == len(psc.RESONANCE_POINTS)
    assert np.allclose(near / res[0], psc.RESONANCE_POINTS, rtol=1e-5)


def test_the_swimmer_subset_is_both_ends_of_the_sperm_number_grid_and_its_point_nearest_the_peak():
    nearest = min(sc.SPERM_NUMBERS, key=lambda sp: abs(np.log(sp / 1.81)))  # the S10 peak sperm-collapse finds
    assert sorted(psc.SWIMMER_SPERM_NUMBERS) == [min(sc.SPERM_NUMBERS), nearest, max(sc.SPERM_NUMBERS)]


def test_compare_pairs_rows_and_measures_the_relative_difference():
    row = {"case": "x", "observable": "v", "unit": "m/s", "length_m": 1e-3, "frequency_hz": 4.2, "sperm_number": 2.0}
    stable = [{**row, "value": 1.01, "dt_s": 5e-7}, {**row, "frequency_hz": 8.4, "value": 2.0, "dt_s": 5e-7}]
    exact = [{**row, "value": 1.0, "dt_s": 1e-7}, {**row, "frequency_hz": 8.4, "value": -2.0, "dt_s": 1e-7}]
    t = psc.compare(stable, exact)
    assert list(t["relative_difference"]) == pytest.approx([0.01, 2.0])
    assert list(t["profile_dt_s"]) == [5e-7, 5e-7] and list(t["paper_dt_s"]) == [1e-7, 1e-7]
    with pytest.raises(ValueError, match="frequency_hz"):
        psc.compare(stable, exact[::-1])
