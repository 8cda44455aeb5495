"""Every validation case has the one skeleton of validation/case.py, the catalog is the one list of
cases, and reported inputs come from the design they describe. Cheap: nothing here simulates."""
import ast
from pathlib import Path

import pytest

from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods_validation import case as skeleton
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, run_case, used_input
from taichi_rods_validation.catalog import CASES
from taichi_rods_validation.runner import load_case

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", list(CASES))
def test_every_catalog_case_declares_the_skeleton(name):
    case = load_case(name)
    assert isinstance(case, Case) and case.name == name
    assert set(case.settings) == set(skeleton.PROFILES)
    assert set(case.settings["fast"]) == set(case.settings["paper"])
    for part in (case.simulate, case.measure, case.checks, case.notes, case.inputs):
        assert callable(part)
    assert case.table_columns


def test_the_case_names_are_written_only_in_the_catalog_and_each_case():
    """No other hand list of cases in validation/: a case's name is a string only in catalog.py
    and once, in its own Case(name=...)."""
    for path in sorted((ROOT / "validation").glob("*.py")):
        if path.name == "catalog.py":
            continue
        strings = [n.value for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Constant)
                   and isinstance(n.value, str)]
        named = [s for s in strings if s in CASES]
        own = [n for n, module in CASES.items() if module.rsplit(".", 1)[1] == path.stem]
        assert named == own, path.name


def test_an_unknown_or_mislabelled_case_is_refused():
    with pytest.raises(SystemExit, match="unknown case"):
        load_case("no-such-case")
    with pytest.raises(ValueError, match="profile"):
        load_case("table-s3").settings_for("quick")


def test_settings_name_the_same_things_in_every_profile():
    assert per_profile(fast={"n": 1}, paper={"n": 2}) == {"fast": {"n": 1}, "paper": {"n": 2}}
    with pytest.raises(ValueError, match="different settings"):
        per_profile(fast={"n": 1}, paper={"m": 2})
    with pytest.raises(ValueError, match="profiles"):
        per_profile(fast={"n": 1})


def test_inputs_from_a_design_take_value_unit_and_paper_key_from_it():
    d = SwimmerDesign(muscle_peak_force_n=9e-6, tail_elements=30)
    got = inputs_from(d, "muscle_peak_force_n", "tail_length_m", "swimmer_model", tail_elements="scaffold_elements")
    assert got == {
        "muscle_peak_force_n": {"value": 9e-6, "unit": "N", "paper_key": "muscle_peak_force"},
        "tail_length_m": {"value": 1.0e-3, "unit": "m", "paper_key": None},
        "swimmer_model": {"value": "reduced", "unit": None, "paper_key": None},
        "tail_elements": {"value": 30, "unit": "1", "paper_key": "scaffold_elements"},
    }
    with pytest.raises(KeyError, match="not a SwimmerDesign field"):
        inputs_from(d, "tail_length")
    with pytest.raises(KeyError, match="no_such_key"):
        inputs_from(d, tail_length_m="no_such_key")
    with pytest.raises(ValueError, match="unit"):
        inputs_from(d, tail_length_m="muscle_peak_force")  # m against the paper's N


def test_used_input_takes_the_papers_unit_and_checks_a_given_one():
    assert used_input(0.6e-3, paper_key="viscosity_fea_cases") == {"value": 0.6e-3, "unit": "Pa s",
                                                                   "paper_key": "viscosity_fea_cases"}
    assert used_input(32, "1") == {"value": 32, "unit": "1", "paper_key": None}
    with pytest.raises(ValueError, match="unit"):
        used_input(1.0)
    with pytest.raises(ValueError, match="unit"):
        used_input(1.0, "m", "time_step")


def test_run_case_times_writes_and_keeps_the_result_format(tmp_path):
    """A stub case through the shared runner: the JSON and tables as validation/result.py defines them."""
    import json

    import pandas as pd

    from taichi_rods_validation.result import Check

    calls = []

    def simulate(settings, progress):
        progress(0.5, "half")
        calls.append(("simulate", settings["n"]))
        return [1.0, 2.0][: settings["n"]]

    def measure(settings, runs):
        return Measured(pd.DataFrame({"x": runs}), {"stub-more": pd.DataFrame({"y": [3.0]})}, total=sum(runs))

    stub = Case(
        name="stub", settings=per_profile(fast={"n": 1}, paper={"n": 2}), simulate=simulate, measure=measure,
        checks=lambda s, m: [Check("total", "sum", "1", "by hand", 1.0, m.total, 0.0)],
        notes=lambda s, m, checks: [f"total {m.total:g}, {'pass' if checks[0].passed else 'fail'}"],
        inputs=lambda s, m: {"n": used_input(s["n"], "1")}, table_columns=("x",))
    seen = []
    result = run_case(stub, "fast", tmp_path, lambda f, note: seen.append((f, note)))
    assert calls == [("simulate", 1)] and seen == [(0.5, "half")]
    assert result.passed and result.notes == ["total 1, pass"]
    data = json.loads((tmp_path / "stub.json").read_text())
    assert data["tables"] == {"stub": "stub.csv", "stub-more": "stub-more.csv"}
    assert data["inputs"] == {"n": {"value": 1, "unit": "1", "paper_key": None}}
    assert data["wall_time_s"] >= 0 and data["provenance"] and data["profile"] == "fast"
    assert (tmp_path / "stub.csv").read_text() == "x\n1.0\n"
    assert run_case(stub, "paper").checks[0].value == 3.0  # no out_dir: nothing written
