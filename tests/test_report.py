"""The comparison report: built from small results this test writes, checked in its HTML and PDF."""
from __future__ import annotations

import json
import re
from dataclasses import asdict
from datetime import datetime, timedelta, timezone

import numpy as np
import pandas as pd
import pytest
from pypdf import PdfReader

from taichi_rods_validation.catalog import CASES
from taichi_rods_reports import bars, scoreboard
from taichi_rods_reports.build import build_report
from taichi_rods_reports.scoreboard import check_cells
from taichi_rods_reports.units import column_label, column_unit, display_unit, magnitude, show, sig, title, with_unit
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.result import CaseResult, Check, write_result
from taichi_rods_validation.swimmer_common import at_least_check

PROV = {"git_commit": "0123456789abcdef0123456789abcdef01234567", "git_dirty": True, "python": "3.11.7",
        "packages": {"taichi": "1.7.4", "numpy": "2.0.0", "pyelastica": None}, "cpu": "Test CPU",
        "cpu_count": 4, "threads": 2, "platform": "Linux", "date_utc": "2025-01-01T00:00:00+00:00"}


def _frequency_response(out, when=None) -> CaseResult:
    f = np.array([1.0, 10.0, 40.0, 80.0, 160.0])
    rows = [dict(length_m=L, frequency_hz=fi, base_amplitude_m=10e-6, tip_amplitude_m=10e-6 * (1 + fi / 50 / L / 1e3),
                 analytic_tip_amplitude_m=10e-6 * (1 + fi / 52 / L / 1e3)) for L in (1e-3, 2e-3) for fi in f]
    checks = [Check("tip_amplitude_l1_f40", "tip amplitude at 40 Hz", "m", "analytic", 1.77e-05, 1.8e-05, 0.05),
              Check("resonance_frequency", "first resonance", "Hz", "analytic", 123.4, 121.0, 0.05)]
    result = CaseResult("frequency-response", "quick", checks, 12.5, provenance=PROV,
                        inputs={"base_amplitude": {"value": 10e-6, "unit": "m", "paper_key": "fea_base_amplitude"},
                                "dt": {"value": 1e-6, "unit": "s", "paper_key": "time_step"},
                                "n_elements": {"value": 40, "unit": "1", "paper_key": None}})
    if when:
        result.created_utc = when
    write_result(out, result, {"frequency_response": pd.DataFrame(rows)})
    return result


def _table_s3(out) -> CaseResult:
    t = np.linspace(0, 1.6, 30)
    tri = 2 * np.abs(((t * 1.25) % 1) - 0.5) - 0.5
    rows = [dict(case=c, time_s=ti, tip_displacement_m=a * v * 1.02, reference_tip_displacement_m=a * v)
            for c, a in ((1, 20e-6), (2, 33e-6)) for ti, v in zip(t, tri)]
    checks = [Check("re_f_case1", "frequency Reynolds number", "1", "Table S3", paper_value("re_f_case1"),
                    0.0412, 0.05, paper_value=paper_value("re_f_case1")),
              Check("re_f_case2", "frequency Reynolds number", "1", "Table S3", paper_value("re_f_case2"),
                    0.0801, 0.05, paper_value=paper_value("re_f_case2")),
              Check("case1_tip_amplitude", "tip amplitude", "m", "FEA reference", 20e-6, 20.4e-6, 0.05,
                    paper_value=paper_value("case1_tip_amplitude"))]
    result = CaseResult("table-s3", "quick", checks, 30.0, provenance=PROV, notes=["see https://example.org"])
    write_result(out, result, {"table_s3": pd.DataFrame(rows)})
    return result


def _actuation(out) -> CaseResult:
    """A case whose result words its bar as the place it was first written down ("issue bar")."""
    checks = [Check("velocity_ratio_40um_over_20um", "velocity at 40 um over velocity at 20 um (bar: at least 2.5)",
                    "1", "issue bar; paper Fig. S11: several times higher velocity", 2.5, 3.2, 2.5,
                    rel_error=0.0, passed=True),
              Check("velocity_at_40um", "swimming velocity at 40 um leg deflection", "m/s", "linear theory",
                    1.6e-06, 1.583e-06, 0.05)]
    table = pd.DataFrame({"leg_deflection_m": [10e-6, 20e-6, 40e-6], "velocity_m_per_s": [1e-7, 4e-7, 1.583e-6]})
    result = CaseResult("actuation-amplitude", "quick", checks, 5.0, provenance=PROV,
                        notes=["Bar (from the issue): 40 um gives at least 2.5x the velocity at 20 um; the "
                               "issue's bar is met."],
                        inputs={"leg_deflections": {"value": [10e-6, 20e-6, 40e-6], "unit": "m", "paper_key": None}})
    write_result(out, result, {"actuation-amplitude": table})
    return result


def _other(out) -> CaseResult:
    result = CaseResult("mystery-case", "full", [Check("mystery_ratio", "a ratio", "1", "guess", 2.0, 2.01, 0.1)],
                        1.0, provenance=PROV)
    write_result(out, result, {"mystery": pd.DataFrame({"a": [1, 2, 3], "b": ["x", "y", "z"]})})
    return result


BENCH = {
    "machine": {"cpu": "Test CPU", "cores": 4}, "versions": {"taichi": "1.7.4", "pyelastica": "1.0.0"},
    "limit": {"note": "steps capped", "max_steps": 1000}, "projection": {"paper_run_hours": 3.5},
    "results": [
        {"workload": "cantilever", "code": code, "n_elements": n, "batch": b, "arch": arch, "threads": 4,
         "steps_per_s": sps / (n * b), "element_steps_per_s": sps, "compile_s": 1.5, "peak_rss_mb": 300.0}
        for code, arch, scale in (("taichi_rods", "cpu", 40.0), ("pyelastica", "numpy", 1.0))
        for n, b in ((50, 1), (50, 16), (50, 256), (100, 16))
        for sps in [scale * 1e6 * (b ** 0.5)]
    ],
}


def _text(reader: PdfReader) -> str:
    return "\n".join(page.extract_text() or "" for page in reader.pages)


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def write_small_results(root) -> tuple[list[CaseResult], object]:
    """A small results folder under root (three catalog cases, one unknown case; the rest MISSING)
    and a bench file beside it: (the case results written, the bench file's path)."""
    results = root / "results"
    cases = [_frequency_response(results), _table_s3(results), _actuation(results), _other(results)]
    bench = root / "bench.json"
    bench.write_text(json.dumps(BENCH))
    return cases, bench


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("full")
    cases, bench = write_small_results(root)
    html, pdf = build_report(root / "results", bench, root / "out")
    return cases, html.read_text(encoding="utf-8"), PdfReader(str(pdf))


def test_outputs_written(full_report):
    cases, html, reader = full_report
    assert html.startswith("<!DOCTYPE html>") and len(reader.pages) >= 3


def test_scoreboard_has_every_check(full_report):
    cases, html, _ = full_report
    board = html.split('class="scoreboard"', 1)[1].split("</table>", 1)[0]
    for case in cases:
        for check in case.checks:
            assert f">{check.name}<" in board
            assert f'title="{title(check.value, check.unit)}">{show(check.value, check.unit)}<' in board
            if check.reference_value is not None:
                assert f'title="{title(check.reference_value, check.unit)}">{show(check.reference_value, check.unit)}' \
                    in board
    assert "FAIL" in board and "PASS" in board
    assert board.index("re_f_case2") < board.index("re_f_case1")  # failures first


def test_values_in_the_papers_units(full_report):
    """Checks and inputs show um/s, um, Hz, ...; the SI value stays at full precision in the title."""
    _, html, reader = full_report
    board = html.split('class="scoreboard"', 1)[1].split("</table>", 1)[0]
    # tip_amplitude_l1_f40: 1.8e-05 m ours, 1.77e-05 m reference
    assert '<td title="in the result files: m">µm</td>' in board
    assert '<td title="1.8e-05 m">18</td>' in board and '<td title="1.77e-05 m">17.7<span' in board
    assert '<td title="1.583e-06 m/s">1.583</td>' in board and ">µm/s<" in board
    assert '<td title="121.0 Hz">121</td>' in board  # Hz stays Hz
    assert '<td title="3.2">3.2</td>' in board  # dimensionless stays plain
    shown = re.sub(r' title="[^"]*"', "", board)
    assert not re.search(r">[^<]*\d e-0\d", shown) and "e-05" not in shown and "e-06" not in shown
    inputs = html.split('class="inputs"', 1)[1].split("</table>", 1)[0]
    assert "frequency-response: 10 µm" in inputs
    assert '<td title="1e-05 m">10</td><td title="in the result files: m">µm</td>' in inputs  # fea_base_amplitude
    other = html.split("Other inputs the runs used", 1)[1].split("</table>", 1)[0]
    assert "<td>leg_deflections</td><td title=\"1e-05, 2e-05, 4e-05 m\">10, 20, 40</td>" in other
    pdf = _squash(_text(reader))
    assert "µm/s" in pdf and "1.583" in pdf and "1.583e-06" not in pdf


def test_unit_choice():
    assert with_unit(1.583e-06, "m/s") == "1.583 µm/s"
    assert with_unit(2.06e-05, "m") == "20.6 µm"
    assert with_unit(67.73973008507019, "Hz") == "67.74 Hz"
    assert with_unit(7.64e-06, "N") == "7.64 µN"
    assert with_unit(1.15e-3, "Pa s") == "1.15 mPa s" and with_unit(0.6e-3, "Pa.s") == "0.6 mPa s"
    assert with_unit(0.07253217, "1") == "0.07253" and with_unit(54, "1") == "54" and with_unit(2.5, "") == "2.5"
    assert with_unit([10e-6, 40e-6], "m") == "10, 40 µm"
    assert with_unit(965.0, "kg/m^3") == "965 kg/m^3"  # a unit with no other display unit stays as it is
    assert with_unit("0.9 x stable estimate", "s") == "0.9 x stable estimate"
    assert with_unit(None, "m") == "—" and with_unit(float("nan"), "m") == "nan"
    assert show(1e-3, "m") == "1000" and show(1.5e-09, "N") == "0.0015" and show(0.0, "m/s") == "0"
    assert sig(1.0e-7) == "1e-07" and sig(123456.0) == "123456" and sig(-3.14159) == "-3.142" and sig(9.99996) == "10"
    assert title(1.583e-06, "m/s") == "1.583e-06 m/s" and title(2.0, "1") == "2.0" and title("x", "m") == ""


def test_forces_take_the_prefix_of_their_size():
    assert with_unit(1.04e-12, "N") == "1.04 pN" and with_unit(3.2e-9, "N") == "3.2 nN"
    assert display_unit("N", magnitude(1.04e-12, 1.05e-12)) == ("pN", 1e12)
    assert display_unit("N") == ("µN", 1e6)  # no size given: the paper's unit
    check = asdict(Check("force_balance", "tail force against head drag", "N", "momentum balance", 1.05e-12,
                         1.04e-12, 0.01))
    cells = [c.text for c in check_cells(check)]
    assert cells[1] == "pN" and cells[3] == "1.05" and cells[4] == "1.04"


def test_bars_are_worded_by_their_kind():
    relative = asdict(Check("tip", "tip amplitude", "m", "paper", 2e-5, 1.94e-5, 0.1))
    at_most = asdict(Check("spread", "spread over the peak", "1", "bar", None, 0.113, 0.15, rel_error=0.113))
    at_least = asdict(at_least_check("ratio", "double over single", "paper ~10", 10.0, 6.11, 5.0))
    short = asdict(at_least_check("ratio", "double over single", "paper ~10", 10.0, 4.0, 5.0))
    assert (bars.bar(relative), bars.measured(relative)) == ("within 10%", "3% off")
    assert (bars.bar(at_most), bars.measured(at_most)) == ("at most 0.15", "0.113")
    assert (bars.bar(at_least), bars.measured(at_least)) == ("at least 5", "6.11")
    assert at_least["passed"] and not short["passed"] and bars.bar(short) == "at least 5"
    cells = [c.text for c in check_cells(at_least)]
    assert "at least 5" in cells and "rel. error" not in scoreboard.HEADER


def test_column_units():
    assert column_unit("velocity_m_per_s") == ("velocity", "m/s")
    assert column_unit("linear_theory_velocity_m_per_s") == ("linear_theory_velocity", "m/s")
    assert column_unit("viscosity_pa_s") == ("viscosity", "Pa s") and column_unit("time_s") == ("time", "s")
    assert column_unit("thrust_n") == ("thrust", "N") and column_unit("frequency_hz") == ("frequency", "Hz")
    assert column_unit("damping_rate_1_per_s") == ("damping_rate", "1/s")
    assert column_unit("steps_per_s") == ("steps_per_s", "") and column_unit("sperm_number") == ("sperm_number", "")
    assert column_label("head_lateral_amplitude_m") == "head lateral amplitude (µm)"
    assert column_label("tip_amplitude_m", spaces=False) == "tip_amplitude (µm)"


def test_html_is_offline(full_report):
    _, html, _ = full_report
    assert "http://" not in html and "https://" not in html
    assert "<script" not in html and "<link" not in html
    assert "data:image/png;base64," in html


def test_pdf_text_has_check_names(full_report):
    cases, _, reader = full_report
    text = _text(reader)
    for case in cases:
        for check in case.checks:
            assert check.name in text
    assert "1. Scoreboard" in text and "TableS3reproduced" in _squash(text)


def test_sections_and_order(full_report):
    _, html, _ = full_report
    order = [html.index(s) for s in ("1. Scoreboard", "2. Cases", "3. Inputs", "4. Throughput", "5. Provenance")]
    assert order == sorted(order)
    assert "Table S3 reproduced" in html and "Fig. S3b" in html
    assert "Table S2" in html and "fea_base_amplitude" in html
    assert "0123456789ab" in html and "dirty" in html
    assert "preview" in html  # the unknown case's table


_OUTSIDE_WORDS = re.compile(r"(?i)\b(issues?|sessions?|tools?|agents?)\b")


def _visible(html: str) -> str:
    """The page's text without its inline PNGs (whose base64 could spell anything)."""
    return re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", html)


def test_report_speaks_as_the_project(full_report):
    _, html, reader = full_report
    for text in (_visible(html), _text(reader)):
        assert not _OUTSIDE_WORDS.findall(text)
    assert "acceptance bar; paper Fig. S11" in html and "Bar: 40 um gives" in html
    assert "the acceptance bar is met" in html
    assert "acceptancebar;paperFig.S11" in _squash(_text(reader))


def test_voice_rewrites_only_the_bar_wording():
    from taichi_rods_reports.fmt import voice

    assert voice("issue bar; paper Fig. S11") == "acceptance bar; paper Fig. S11"
    assert voice("Bars (from the issue): peak") == "Bars: peak"
    assert voice("The issue's bars") == "The acceptance bars"
    assert voice("Issue bar") == "Acceptance bar"
    assert voice("tissue barrier, the bar: 2.5") == "tissue barrier, the bar: 2.5"


def test_contents_numbering(full_report):
    """Sections count 1, 2, 3, ...; the cases are numbered under their section (2.1, 2.2, ...)."""
    _, html, reader = full_report
    nav = html.split("<nav>", 1)[1].split("</nav>", 1)[0]
    assert "list-style: none" in html  # no browser numbers on top of the report's own
    outer = re.findall(r"<li><a href=\"#(?!case-)[^\"]+\">([^<]+)</a>", nav)
    assert outer == ["1. Scoreboard", "2. Cases", "3. Inputs", "4. Throughput", "5. Provenance"]
    inner = nav.split("2. Cases", 1)[1].split("3. Inputs", 1)[0]
    cases = re.findall(r"<li><a href=\"#case-[^\"]+\">([^<]+)</a></li>", inner)
    assert [c.split(" ", 1)[0] for c in cases] == [f"2.{i}" for i in range(1, len(cases) + 1)]
    assert cases[0] == "2.1 frequency-response: PASSED" and len(cases) == len(CASES) + 1  # the catalog + mystery-case
    assert '<h3 id="case-table-s3">2.2 table-s3: FAILED</h3>' in html and '<h2 id="inputs">3. Inputs</h2>' in html
    # the PDF's outline: the same numbers, the cases nested under their section
    top = [item for item in reader.outline if not isinstance(item, list)]
    assert [item.title for item in top] == outer
    nested = next(item for item in reader.outline if isinstance(item, list))
    assert [item.title for item in nested] == cases
    text = _text(reader)
    assert "2.1 frequency-response: PASSED" in text and "3. Inputs" in text


def test_throughput_tables(full_report):
    _, html, reader = full_report
    assert "All benchmark rows" in html and "Speed-up: taichi_rods over PyElastica" in html
    assert "40x" in html  # the ratio ours/PyElastica
    assert "max_steps" in html and "paper_run_hours" in html
    assert "Speed-up" in _text(reader)


def test_missing_and_failed_cases(tmp_path):
    results = tmp_path / "results"
    _table_s3(results)  # frequency-response missing, table-s3 fails one check
    html_path, pdf_path = build_report(results, None, tmp_path / "out")
    html = html_path.read_text(encoding="utf-8")
    assert "MISSING" in html and "FAILED" in html and "No bench file given" in html
    text = _text(PdfReader(str(pdf_path)))
    assert "MISSING" in text and "FAILED" in text and "frequency-response" in text


def test_broken_inputs_never_crash(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "broken.json").write_text("{not json")
    old = (datetime.now(timezone.utc) - timedelta(days=3)).isoformat(timespec="seconds")
    _table_s3(results)
    result = _frequency_response(results, when=old)
    (results / "frequency_response.csv").unlink()  # the JSON now names a CSV that is gone
    bench = tmp_path / "bench.json"
    bench.write_text("[]")
    html_path, pdf_path = build_report(results, bench, tmp_path / "out")
    html = html_path.read_text(encoding="utf-8")
    assert "ERROR" in html and "unreadable JSON" in html
    assert "file not found: frequency_response.csv" in html
    assert f"made at {result.created_utc}" in html
    assert "bench file" in html and "no &#39;results&#39; list" in html
    assert len(PdfReader(str(pdf_path)).pages) >= 1


def test_missing_results_folder(tmp_path):
    html_path, pdf_path = build_report(tmp_path / "nowhere", None, tmp_path / "out")
    html = html_path.read_text(encoding="utf-8")
    assert html.count("MISSING") >= 2 and pdf_path.stat().st_size > 0
    from taichi_rods_validation.catalog import CASES
    for name in CASES:  # every case the catalog expects is listed, none silently absent
        assert f"{name}: MISSING</h3>" in html and f"no {name}.json in the results folder" in html
    assert not list((tmp_path / "out").glob(".*.tmp"))


def test_every_known_case_draws(tmp_path):
    results = tmp_path / "results"
    t = np.linspace(0.0, 1.0, 20)
    tables = {
        "muscle-leg-deflection": {"leg": pd.DataFrame({"time_s": t, "leg_deflection_m": 2e-5 * np.sin(9 * t) ** 2})},
        "sperm-collapse": {"sweep": pd.DataFrame(
            [dict(drive=drive, tail_thickness_m=h, tail_length_m=L, sperm_number=L / h / 100,
                  velocity_m_per_s=1e-7 * L / h) for drive in ("displacement", "muscle-leg-tip")
             for h in (5e-6, 1e-5) for L in (5e-4, 1e-3, 2e-3)])},
        "tail-count": {"designs": pd.DataFrame(
            [dict(design=name, drive=drive, tail_thickness_m=h, tail_length_m=L, velocity_m_per_s=v * L / h,
                  head_lateral_amplitude_m=3e-5) for name, v in (("single tail", 1e-8), ("double tail", 8e-8))
             for drive in ("displacement", "muscle-leg-tip") for h in (5e-6, 1e-5) for L in (5e-4, 1e-3)])},
        "actuation-amplitude": {"amp": pd.DataFrame({"leg_deflection_m": [5e-6, 1e-5, 2e-5],
                                                     "velocity_m_per_s": [1e-8, 4e-8, 1.6e-7]})},
        "single-tail-trajectory": {
            "traj": pd.DataFrame({"design": "reference", "time_s": t, "head_x_m": 1e-5 * t, "head_y_m": 1e-6 * t}),
            "forces": pd.DataFrame({"design": "reference", "phase": t, "thrust_n": 1e-9 * t, "lateral_force_n": 2e-9 * t})},
        "frequency-response": {"wrong": pd.DataFrame({"length_m": [1e-3], "speed": [2.0]})},
    }
    for case, frames in tables.items():
        check = Check(f"{case.replace('-', '_')}_check", "something", "1", "ref", 1.0, 1.01, 0.1)
        write_result(results, CaseResult(case, "quick", [check], 1.0), frames)
    html_path, pdf_path = build_report(results, None, tmp_path / "out")
    html = html_path.read_text(encoding="utf-8")
    for caption in ("Fig. 3B", "Fig. S10", "Fig. S4", "Fig. 3D", "Fig. S11", "Fig. S5"):
        assert f"<figcaption>{caption}" in html
    assert "figure failed" not in html
    assert "no table with the columns" in html and "Table &#39;wrong&#39;" in html  # error line + preview
    preview = html.split("Table &#39;wrong&#39;", 1)[1].split("</table>", 1)[0]
    assert "<th>length (µm)</th><th>speed</th>" in preview and '<td title="0.001 m">1000</td>' in preview
    assert len(PdfReader(str(pdf_path)).pages) >= 6


def test_the_s10_peak_swimmers_stroke_is_drawn_beside_fig_s10(tmp_path):
    sweep = pd.DataFrame([dict(drive="displacement", tail_thickness_m=h, tail_length_m=L, sperm_number=L / h / 100,
                               velocity_m_per_s=1e-7 * L / h) for h in (5e-6, 1e-5) for L in (5e-4, 1e-3, 2e-3)])
    s = np.linspace(0.0, 1e-3, 6)
    shapes = pd.DataFrame([dict(phase=k, time_s=0.1 * k, rod=rod, node=i, x_m=-x, y_m=side * 5e-4 + 2e-5 * np.sin(k) * x / 1e-3)
                           for k in range(8) for rod, side in (("tail0", 1), ("tail1", -1)) for i, x in enumerate(s)])
    shapes["swimmer_tail_thickness_m"], shapes["swimmer_tail_length_m"], shapes["swimmer_sperm_number"] = 1e-5, 1e-3, 1.8
    check = Check("peak_velocity", "peak", "m/s", "paper", 9.6e-7, 9.58e-7, 0.1)
    results = tmp_path / "with"
    write_result(results, CaseResult("sperm-collapse", "fast", [check], 1.0),
                 {"sperm-collapse": sweep, "sperm-collapse-stroke": shapes})
    html = build_report(results, None, tmp_path / "out")[0].read_text(encoding="utf-8")
    assert "<figcaption>Fig. S10" in html and "<figcaption>Beside Fig. S10: the stroke" in html
    assert "1 mm long tails, Sp 1.80" in html and "predate" not in html
    assert html.index("<figcaption>Fig. S10") < html.index("<figcaption>Beside Fig. S10")
    older = tmp_path / "older"  # results written before the stroke table: a note, not an error
    write_result(older, CaseResult("sperm-collapse", "fast", [check], 1.0), {"sperm-collapse": sweep})
    html = build_report(older, None, tmp_path / "out2")[0].read_text(encoding="utf-8")
    assert "the results predate it" in html and "Beside Fig. S10" not in html


def test_figure_functions_are_keyed_by_catalog_cases():
    from taichi_rods_reports import figures
    from taichi_rods_validation.catalog import CASES

    assert figures.FIGURES and set(figures.FIGURES) <= set(CASES)
    drawers = [draw for entries in figures.FIGURES.values() for _, draw in entries]
    assert len(drawers) == len(set(drawers)) and all(callable(d) for d in drawers)
    with pytest.raises(ValueError, match="not a case of taichi_rods_validation.catalog.CASES"):
        figures.draws("no-such-case", "time_s")
    assert figures.cases_without_figures() == [c for c in CASES if c not in figures.FIGURES]


def test_case_without_figure_function_is_reported(tmp_path, monkeypatch):
    from taichi_rods_reports import figures

    monkeypatch.delitem(figures.FIGURES, "actuation-amplitude")
    assert figures.cases_without_figures() == ["actuation-amplitude"]
    results = tmp_path / "results"
    _actuation(results)
    html = build_report(results, None, tmp_path / "out")[0].read_text(encoding="utf-8")
    assert "no figure function is registered for actuation-amplitude; its tables are plotted" in html
    section = html.split('id="case-actuation-amplitude"', 1)[1].split("<h3", 1)[0]
    assert "no paper figure is drawn for actuation-amplitude: no figure function is registered" in section
    assert "<figcaption>actuation-amplitude table &#39;actuation-amplitude&#39;" in section  # plotted generically
    assert "Table &#39;actuation-amplitude&#39; (3 rows" in section  # and previewed
    assert "<figcaption>Fig. S11" not in section


def test_pdf_squeezes_wide_tables():
    from taichi_rods_reports.model import Cell, Document, Table
    from taichi_rods_reports.pdf import render_pdf

    long = "word " * 30 + "a_very_long_identifier_without_any_spaces_at_all_" * 3
    table = Table([f"column {i}" for i in range(12)], [[Cell(long) for _ in range(12)] for _ in range(3)])
    reader = PdfReader(__import__("io").BytesIO(render_pdf(Document("wide", [], [table]))))
    assert "column 11" in _text(reader)
