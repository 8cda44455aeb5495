"""The `fast` validation suite, as CI runs it: every case passes its bars and writes the
files users and the report read."""
import json

import pandas as pd
import pytest

from validation.runner import CASES, run_cases

REQUIRED_COLUMNS = {
    "frequency-response": ["length_m", "frequency_hz", "base_amplitude_m", "tip_amplitude_m", "analytic_tip_amplitude_m"],
    "table-s3": ["case", "time_s", "tip_displacement_m", "reference_tip_displacement_m"],
    "muscle-leg-deflection": ["time_s", "leg_deflection_m"],
    "sperm-collapse": ["tail_thickness_m", "tail_length_m", "sperm_number", "velocity_m_per_s"],
    "tail-count": ["design", "velocity_m_per_s", "head_lateral_amplitude_m"],
    "actuation-amplitude": ["leg_deflection_m", "muscle_peak_force_n", "velocity_m_per_s"],
    "single-tail-trajectory": ["design", "time_s", "head_x_m", "head_y_m"],
}
# checks the model is known to miss, with the measured gap stated in the case's notes, the README
# and the report; each must still be reported as failed (so this list cannot go stale silently)
KNOWN_GAPS = {
    ("tail-count", "double_over_single_velocity"):
        "double/single velocity ratio 3.9 against the bar of 5 (paper: about 10)",
    ("sperm-collapse", "peak_velocity"):
        "peak 1.58 um/s against the paper's 0.96 um/s (bar 25%): the leg tip's turn drives the tails",
    ("sperm-collapse", "collapse_spread"):
        "spread across thicknesses 28% of the peak (bar 15%): the turn's effect grows with tail length",
}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    code = run_cases(None, "fast", out)
    return out, code


def test_every_fast_case_passes(results):
    out, code = results
    summaries = {name: json.loads((out / f"{name}.json").read_text()) for name in CASES}
    failed = [(n, c["name"], c["rel_error"]) for n, s in summaries.items() for c in s["checks"]
              if not c["passed"] and (n, c["name"]) not in KNOWN_GAPS]
    assert not failed
    assert code == (1 if KNOWN_GAPS else 0)


@pytest.mark.parametrize("gap", list(KNOWN_GAPS))
def test_known_gaps_are_still_reported_as_failed(results, gap):
    out, _ = results
    case, name = gap
    check = next(c for c in json.loads((out / f"{case}.json").read_text())["checks"] if c["name"] == name)
    assert not check["passed"], f"{case}/{name} now passes: remove it from KNOWN_GAPS"


@pytest.mark.parametrize("case", list(REQUIRED_COLUMNS))
def test_case_files_have_the_documented_shape(results, case):
    out, _ = results
    summary = json.loads((out / f"{case}.json").read_text())
    for key in ("case", "profile", "passed", "wall_time_s", "checks", "tables"):
        assert key in summary
    for check in summary["checks"]:
        assert set(check) >= {"name", "quantity", "unit", "reference", "reference_value", "paper_value",
                              "value", "rel_error", "tolerance", "passed"}
    table = pd.read_csv(out / summary["tables"][case])
    assert list(table.columns[: len(REQUIRED_COLUMNS[case])]) == REQUIRED_COLUMNS[case]
    assert len(table) > 0 and table.notna().all().all()


def test_frequency_response_covers_the_paper_range(results):
    out, _ = results
    table = pd.read_csv(out / "frequency-response.csv")
    for length, group in table.groupby("length_m"):
        assert len(group) >= 30
        assert group.frequency_hz.min() == pytest.approx(1.0) and group.frequency_hz.max() == pytest.approx(160.0)


def test_report_builds_from_the_suite(results, tmp_path):
    from reports.build import build_report

    out, _ = results
    html, pdf = build_report(out, None, tmp_path)
    text = html.read_text()
    assert "first_natural_frequency_1mm" in text and "case2_tip_timeseries" in text
    assert pdf.stat().st_size > 10_000
