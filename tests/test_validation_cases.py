"""The `fast` validation suite, as CI runs it: every case of the catalog passes its bars and
writes the files users and the report read (its own table led by the columns its Case declares)."""
import json

import pandas as pd
import pytest

from taichi_rods_validation.catalog import CASES
from taichi_rods_validation.runner import load_case

pytestmark = pytest.mark.slow  # the whole `fast` validation suite


@pytest.fixture(scope="module")
def results(fast_suite):
    return fast_suite


def test_every_fast_case_passes(results):
    out, code, log = results
    summaries = {name: json.loads((out / f"{name}.json").read_text()) for name in CASES}
    failed = [(n, c["name"], c["rel_error"]) for n, s in summaries.items() for c in s["checks"] if not c["passed"]]
    assert not failed
    assert code == 0, log


@pytest.mark.parametrize("case", list(CASES))
def test_case_files_have_the_documented_shape(results, case):
    out, *_ = results
    summary = json.loads((out / f"{case}.json").read_text())
    for key in ("case", "profile", "passed", "wall_time_s", "checks", "tables"):
        assert key in summary
    for check in summary["checks"]:
        assert set(check) >= {"name", "quantity", "unit", "reference", "reference_value", "paper_value",
                              "value", "rel_error", "tolerance", "passed"}
    columns = list(load_case(case).table_columns)
    assert columns
    table = pd.read_csv(out / summary["tables"][case])
    assert list(table.columns[: len(columns)]) == columns
    assert len(table) > 0 and table.notna().all().all()


def test_frequency_response_covers_the_paper_range(results):
    out, *_ = results
    table = pd.read_csv(out / "frequency-response.csv")
    for length, group in table.groupby("length_m"):
        assert len(group) >= 30
        assert group.frequency_hz.min() == pytest.approx(1.0) and group.frequency_hz.max() == pytest.approx(160.0)


def test_report_builds_from_the_suite(results, tmp_path):
    from taichi_rods_reports.build import build_report

    out, *_ = results
    html, pdf = build_report(out, None, tmp_path)
    text = html.read_text()
    assert "first_natural_frequency_1mm" in text and "case2_tip_timeseries" in text
    assert pdf.stat().st_size > 10_000
