"""The GPU check's parts that run without a GPU: the table comparison, the helper's arguments,
the bench's workload selection, the subset's designs, the reference's staleness, and what
happens on a machine with no CUDA device (benchmarks/gpu_check.sh, benchmarks/gpu_compare.py)."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from taichi_rods_benchmarks import gpu_cases, gpu_compare
from taichi_rods_benchmarks import workloads as W
from taichi_rods_benchmarks.runner import run_bench
from taichi_rods_benchmarks.table_compare import compare_folders, compare_frames, summary_lines
from taichi_rods.errors import InputError
from taichi_rods_validation.result import CaseResult, Check, write_result

ROOT = Path(__file__).resolve().parent.parent


def frame(scale: float = 1.0) -> pd.DataFrame:
    t = np.linspace(0.0, 1.0, 41)
    return pd.DataFrame({"case": 1, "time_s": t, "tip_displacement_m": 2e-5 * np.sin(2 * np.pi * t) * scale,
                         "label": ["a"] * 41})


def result_folder(path: Path, table: pd.DataFrame, value: float = 0.5) -> Path:
    check = Check("amplitude", "tip amplitude", "m", "analytic", 1.0, value, 0.1)
    write_result(path, CaseResult("demo", "fast", [check], 1.0), {"demo": table})
    return path


# -- the comparison -----------------------------------------------------------------------------
def test_identical_tables_agree():
    r = compare_frames("demo", frame(), frame())
    assert r["pass"] and r["worst_rel_diff"] == 0.0
    assert set(r["columns"]) == {"case", "time_s", "tip_displacement_m", "label"}


def test_a_perturbed_column_fails_and_is_named():
    new = frame()
    new.loc[7, "tip_displacement_m"] *= 1.0 + 1e-6
    r = compare_frames("demo", frame(), new, tolerance=1e-9)
    assert not r["pass"] and r["worst_column"] == "tip_displacement_m"
    col = r["columns"]["tip_displacement_m"]
    assert not col["pass"] and col["worst_row"] == 7 and 1e-7 < col["max_rel_diff"] < 1e-6
    assert all(r["columns"][c]["pass"] for c in ("case", "time_s", "label"))
    text = "\n".join(summary_lines({"tables": [r], "tolerance": 1e-9, "pass": False}))
    assert "column tip_displacement_m" in text and "row 7" in text


def test_differences_are_relative_to_the_column_scale():
    """A sine's sample next to its zero crossing, moved by 1e-12 of the amplitude: within 1e-9,
    although it is far more than 1e-9 of that sample's own value."""
    new = frame()
    k = 20  # sin(pi) ~ 1e-16 of the amplitude
    new.loc[k, "tip_displacement_m"] += 1e-12 * 2e-5
    r = compare_frames("demo", frame(), new, tolerance=1e-9)
    assert r["pass"] and 0.0 < r["columns"]["tip_displacement_m"]["max_rel_diff"] <= 1.1e-12


def test_nan_must_sit_in_the_same_rows_and_text_must_match():
    ref, same, moved = frame(), frame(), frame()
    ref.loc[3, "time_s"] = same.loc[3, "time_s"] = moved.loc[4, "time_s"] = math.nan
    assert compare_frames("demo", ref, same)["pass"]
    r = compare_frames("demo", ref, moved)
    assert not r["columns"]["time_s"]["pass"] and r["columns"]["time_s"]["note"] == "NaN in different rows"
    text = frame()
    text.loc[0, "label"] = "b"
    assert not compare_frames("demo", frame(), text)["columns"]["label"]["pass"]


def test_other_columns_or_shapes_are_clear_errors():
    with pytest.raises(InputError, match=r"table demo: columns differ .*only in the results: \['extra'\]"):
        compare_frames("demo", frame(), frame().assign(extra=1.0))
    with pytest.raises(InputError, match=r"table demo: columns differ .*only in the reference: \['label'\]"):
        compare_frames("demo", frame(), frame().drop(columns="label"))
    with pytest.raises(InputError, match=r"table demo: shape \(40, 4\) in the results, \(41, 4\) in the reference"):
        compare_frames("demo", frame(), frame().iloc[:40])


def test_folders_compare_every_table_and_the_checks(tmp_path):
    ref = result_folder(tmp_path / "ref", frame())
    assert compare_folders(ref, result_folder(tmp_path / "same", frame()))["pass"]
    r = compare_folders(ref, result_folder(tmp_path / "other", frame(), value=0.5 + 1e-6))
    by_name = {t["table"]: t for t in r["tables"]}
    assert set(by_name) == {"demo", "demo:checks"}
    assert by_name["demo"]["pass"] and not by_name["demo:checks"]["pass"]
    assert by_name["demo:checks"]["worst_column"] == "value" and not r["pass"]
    (tmp_path / "empty").mkdir()
    missing = compare_folders(ref, tmp_path / "empty")
    assert not missing["pass"] and all("missing in" in t["error"] for t in missing["tables"])
    with pytest.raises(InputError, match="no case results"):
        compare_folders(tmp_path / "empty", ref)


def test_compare_command_exit_codes_and_report(tmp_path, capsys):
    ref = result_folder(tmp_path / "ref", frame())
    gpu_cases.write_manifest(ref, gpu_cases.with_sources({"subset_motion": None}, ["taichi_rods/solver/layout.py"]))
    assert gpu_compare.main(["compare", "--reference", str(ref), "--results", str(result_folder(tmp_path / "a", frame()))]) == 0
    report = json.loads((tmp_path / "a" / "comparison.json").read_text())
    assert report["pass"] and report["reference_current"] and report["tolerance"] == 1e-9
    perturbed = frame()
    perturbed.loc[5, "tip_displacement_m"] *= 1.0 + 1e-8
    assert gpu_compare.main(["compare", "--reference", str(ref), "--results",
                             str(result_folder(tmp_path / "b", perturbed))]) == 1
    assert "FAIL demo" in capsys.readouterr().out
    assert gpu_compare.main(["compare", "--reference", str(tmp_path / "nowhere"), "--results", str(ref)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_a_reference_from_other_sources_is_reported_stale(tmp_path):
    ref = result_folder(tmp_path / "ref", frame())
    sources = gpu_cases.file_hashes(["taichi_rods/solver/layout.py", "taichi_rods/solver/kernels.py"])
    sources["taichi_rods/solver/kernels.py"] = "0" * 64
    gpu_cases.write_manifest(ref, {"sources": sources, "subset_motion": "leg-tip", "profile": "fast"})
    new = result_folder(tmp_path / "new", frame())
    gpu_cases.write_manifest(new, {"subset_motion": "heave-only", "profile": "fast"})
    s = gpu_compare.staleness(ref, new)
    assert not s["reference_current"] and s["changed_sources"] == ["taichi_rods/solver/kernels.py"]
    assert any("taichi_rods/solver/kernels.py changed" in n and "regenerate it on the CPU" in n for n in s["notes"])
    assert any(n.startswith("subset_motion: 'heave-only' in the results, 'leg-tip'") for n in s["notes"])


def test_reference_status_says_whether_the_reference_is_current(tmp_path, capsys):
    ref = result_folder(tmp_path / "ref", frame())
    gpu_cases.write_manifest(ref, gpu_cases.with_sources({}, ["taichi_rods/solver/layout.py"]))
    assert gpu_compare.main(["reference-status", "--reference", str(ref)]) == 0
    gpu_cases.write_manifest(ref, {"sources": {"taichi_rods/solver/layout.py": "0" * 64}})
    assert gpu_compare.main(["reference-status", "--reference", str(ref)]) == 1
    gpu_cases.write_manifest(ref, {})
    assert gpu_compare.main(["reference-status", "--reference", str(ref)]) == 1
    assert "is stale" in capsys.readouterr().out


def test_a_changed_or_missing_source_is_named(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 1\n")
    sources = gpu_cases.file_hashes(["a.py", "b.py"], tmp_path)
    assert gpu_cases.changed_sources(sources, tmp_path) == []
    (tmp_path / "a.py").write_text("x = 2\n")
    (tmp_path / "b.py").unlink()
    assert gpu_cases.changed_sources(sources, tmp_path) == ["a.py", "b.py"]


def test_the_sources_are_the_modules_the_runs_import():
    code = ("from taichi_rods_benchmarks import gpu_cases; import taichi_rods_validation.table_s3, taichi_rods.solver.simulator; "
            "print(chr(10).join(gpu_cases.loaded_sources()))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    files = done.stdout.split()
    assert {"taichi_rods/solver/kernels.py", "benchmarks/gpu_cases.py", "taichi_rods/paper/paper_values.toml"} <= set(files)
    assert "taichi_rods/tracking/drift_correction.py" not in files  # never imported by the compared runs
    assert not any(f.startswith("tests/") for f in files)


def test_a_folder_filled_case_by_case_keeps_every_case_the_sources_and_the_subset():
    a = {"arch": "cuda", "cases": ["table-s3"], "subset_motion": "displacement", "subset_periods": 4.0,
         "sources": {"taichi_rods/solver/kernels.py": "old"}}
    b = {"arch": "cuda", "cases": ["frequency-response"], "subset_motion": None, "subset_periods": None,
         "sources": {"taichi_rods/solver/layout.py": "old"}}
    m = gpu_cases.merged_manifest(a, b)
    assert m["cases"] == ["frequency-response", "table-s3"]
    assert (m["subset_motion"], m["subset_periods"]) == ("displacement", 4.0)
    assert m["sources"] == gpu_cases.file_hashes(["taichi_rods/solver/kernels.py", "taichi_rods/solver/layout.py"])
    assert gpu_cases.merged_manifest(dict(a, arch="cpu"), b) == b  # another architecture: start again


# -- arguments ----------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["compare", "--reference", "r", "--results", "x", "--tolerance", "0"],
    ["compare", "--reference", "r", "--results", "x", "--tolerance", "nan"],
    ["compare", "--reference", "r"],
    ["cases", "--arch", "tpu", "--out", "x"],
    ["cases", "--arch", "cpu", "--out", "x", "--case", "no-such-case"],
    ["cases", "--arch", "cpu", "--out", "x", "--subset", "wiggle"],
    ["cases", "--arch", "cpu", "--out", "x", "--periods", "-1"],
    ["frobnicate"],
])
def test_bad_helper_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        gpu_compare.main(argv)
    assert exc.value.code == 2 and "error:" in capsys.readouterr().err


def test_threads_are_for_the_cpu_only(capsys):
    assert gpu_compare.main(["cases", "--arch", "cuda", "--out", "x", "--threads", "2"]) == 2
    assert "--threads" in capsys.readouterr().err


def test_script_arguments():
    script = ROOT / "benchmarks" / "gpu_check.sh"
    assert subprocess.run(["bash", str(script), "--help"], capture_output=True, text=True).stdout.startswith("usage:")
    for argv, says in ((["--frobnicate"], "unknown argument"), (["--budget", "5"], "--budget"),
                       (["--arch", "tpu"], "--arch"), (["--out"], "--out")):
        done = subprocess.run(["bash", str(script), *argv], capture_output=True, text=True)
        assert done.returncode == 2 and says in done.stderr


# -- the bench's sizes --------------------------------------------------------------------------
def test_bench_selects_the_given_sizes_at_the_full_runs_time_steps():
    sel = W.selected([16, 256, 4096, 16384], [1000])
    assert [(w.workload, w.n_elements, w.batch) for w in sel] == \
        [(W.BATCH, 50, b) for b in (16, 256, 4096, 16384)] + [(W.RESOLUTION, 1000, 1)]
    full = {(w.workload, w.n_elements, w.batch): w.dt_s for w in W.workloads(quick=False) if w.workload in (W.BATCH, W.RESOLUTION)}
    assert sel[0].dt_s == full[(W.BATCH, 50, 16)] and sel[-1].dt_s == full[(W.RESOLUTION, 1000, 1)]
    with pytest.raises(InputError, match="batch"):
        W.selected([0], [])


def test_bench_refuses_bad_sizes_before_measuring(tmp_path):
    out = tmp_path / "bench.json"
    assert run_bench([1], "cpu", True, out, batches=[-3]) == 2
    assert not out.exists()


def test_a_stacked_batch_is_the_tail_repeated():
    m = W.taichi_model(W.Workload(W.BATCH, 10, 3, 1e-7))
    one = W.taichi_model(W.Workload(W.BATCH, 10, 1, 1e-7))
    assert m.batch == 3
    for name in ("positions", "directors", "element_params", "voronoi_params", "node_mass", "force_params",
                 "waveform_params"):
        assert all(np.array_equal(getattr(m, name)[b], getattr(one, name)[0]) for b in range(3)), name


# -- the subset ---------------------------------------------------------------------------------
def test_subset_designs_hit_their_sperm_numbers():
    from taichi_rods.swimmer.run import tail_properties

    motion = gpu_cases.default_motion()
    designs = gpu_cases.subset_designs(motion, periods=4.0)
    assert [round(tail_properties(d)["sperm_number"], 9) for d in designs] == list(gpu_cases.SUBSET_SPERM_NUMBERS)
    for d in designs:
        assert d.swimmer_base_motion == motion and d.tail_thickness_m == gpu_cases.SUBSET_THICKNESS_M
        assert math.isclose(d.run_duration_s * d.muscle_frequency_hz, 4.0)
    with pytest.raises(InputError, match="motion"):
        gpu_cases.subset_designs("wiggle")


# -- no CUDA device -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def no_cuda():
    done = subprocess.run([sys.executable, "-m", "taichi_rods_benchmarks.gpu_compare", "require-cuda"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    if done.returncode == 0:
        pytest.skip("a CUDA device is present")
    return done


def _messages(text: str) -> list[str]:
    """Lines that are not Taichi's own log lines."""
    return [ln for ln in text.splitlines() if ln.strip() and not ln.startswith(("[Taichi]", "[W ", "[I "))]


def test_require_cuda_says_so_in_one_line(no_cuda):
    assert no_cuda.returncode == gpu_compare.NO_CUDA
    lines = _messages(no_cuda.stderr)
    assert len(lines) == 1 and lines[0].startswith("gpu-check: no CUDA device: --arch cuda:")


def test_cases_on_cuda_without_a_device_stop_in_one_line(no_cuda, tmp_path):
    done = subprocess.run([sys.executable, "-m", "taichi_rods_benchmarks.gpu_compare", "cases", "--arch", "cuda", "--out",
                           str(tmp_path / "cuda")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3
    lines = _messages(done.stderr)
    assert len(lines) == 1 and lines[0].startswith("gpu-check: --arch cuda:")
    assert not (tmp_path / "cuda").exists()


def test_bench_on_cuda_without_a_device_measures_nothing(no_cuda, tmp_path):
    out = tmp_path / "bench.json"
    done = subprocess.run([sys.executable, "-m", "taichi_rods.cli", "bench", "--arch", "cuda", "--batch", "16",
                           "--ours-only", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3 and not out.exists()
    assert any("cuda" in ln.lower() for ln in _messages(done.stdout + done.stderr))


def test_the_script_stops_with_a_message_when_there_is_no_cuda_device(no_cuda, tmp_path):
    done = subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu_check.sh"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 3
    assert "gpu-check: no CUDA device: nothing was measured" in done.stdout + done.stderr
    steps = (tmp_path / "steps.tsv").read_text().splitlines()
    assert steps[-1].split("\t")[:2] == ["require-cuda", "3"]
    assert not list(tmp_path.glob("bench-*.json"))
