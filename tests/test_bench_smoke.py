"""`taichi-rods bench --quick` end to end: one JSON file with every section, both codes' rows for
the single tail with positive rates, and tip agreement with PyElastica within 1e-6."""
import json

import pytest

pytestmark = pytest.mark.slow  # the bench against PyElastica

pytest.importorskip("elastica")

from taichi_rods_benchmarks.runner import run_bench  # noqa: E402

KEYS = ("machine", "versions", "results", "ratios", "limit", "projection", "agreement", "skipped")
ROW_KEYS = ("workload", "code", "n_elements", "batch", "arch", "threads", "steps_per_s", "element_steps_per_s",
            "compile_s", "peak_rss_mb")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    code = run_bench([1, 2], "cpu", True, out)
    return code, out


def test_exit_code_and_one_file(bench):
    code, out = bench
    assert code == 0
    assert [p.name for p in out.parent.iterdir()] == ["bench.json"]  # no temporary left behind


def test_sections_and_single_tail_rows(bench):
    data = json.loads(bench[1].read_text())
    for key in KEYS:
        assert key in data, key
    single = [r for r in data["results"] if r["workload"] == "1_single_tail"]
    for code in ("taichi_rods", "pyelastica"):
        rows = [r for r in single if r["code"] == code]
        assert {r["threads"] for r in rows} == {1, 2}, code
        for r in rows:
            assert all(k in r for k in ROW_KEYS)
            assert r["steps_per_s"] > 0 and r["element_steps_per_s"] > 0
            assert r["element_steps_per_s"] == pytest.approx(r["steps_per_s"] * 50)
            assert r["compile_s"] >= 0 and r["peak_rss_mb"] > 0
    assert any(r["workload"] == "1_single_tail" and r["ratio"] > 0 for r in data["ratios"])
    assert any(s["workload"] == "5_two_tail_swimmer" and s["code"] == "pyelastica" and s["reason"]
               for s in data["skipped"])
    swimmer = [r for r in data["results"] if r["workload"] == "5_two_tail_swimmer"]
    assert swimmer and all(r["code"] == "taichi_rods" and r["swimmer_model"] == "reduced" and r["steps_per_s"] > 0
                           for r in swimmer)


def test_agreement_with_pyelastica(bench):
    ag = json.loads(bench[1].read_text())["agreement"]
    assert ag["pass"] is True
    assert 0 <= ag["max_relative_difference"] <= 1e-6
    assert all(e["tip_deflection_m"] > 0 for e in ag["by_threads"].values())


def test_limit_and_projection(bench):
    data = json.loads(bench[1].read_text())
    assert data["limit"]["flops"]["per_element_step"] > 100
    assert all(p["gflop_per_s"] > 0 for p in data["limit"]["fp64_peak"].values())
    assert 0 < data["limit"]["fraction_single_tail"] < 1
    codes = {e["code"] for e in data["projection"]["estimates"]}
    assert codes == {"taichi_rods", "pyelastica"}
    assert all(e["wall_hours"] > 0 for e in data["projection"]["estimates"])


def test_cuda_without_gpu_is_a_message_not_a_traceback(tmp_path, capsys):
    from taichi_rods import runtime

    try:
        runtime.init("cuda", None)
        has_cuda = True
    except RuntimeError:
        has_cuda = False
    finally:
        runtime.init("cpu", None)
    if has_cuda:
        pytest.skip("a CUDA device is present")
    out = tmp_path / "cuda.json"
    code = run_bench([1], "cuda", True, out)
    text = capsys.readouterr().out
    assert code != 0 and not out.exists()
    assert "cuda" in text.lower() and "Traceback" not in text


def test_report_renders_the_bench_file(bench, tmp_path):
    """The comparison report takes this file as its throughput section (HTML and PDF)."""
    build = pytest.importorskip("taichi_rods_reports.build")
    results = tmp_path / "results"
    results.mkdir()
    html, pdf = build.build_report(results, bench[1], tmp_path / "out")
    text = html.read_text(encoding="utf-8")
    assert "Speed-up: taichi_rods over PyElastica" in text and pdf.stat().st_size > 0
