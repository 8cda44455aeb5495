"""`taichi-rods fit`: parsing and refusing bad input before anything runs, the alignment and the
covariance, and (slow) small real fits: a target, a noise-free track, Ctrl-C and resume."""
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from taichi_rods.cli import main
from taichi_rods.errors import InputError
from taichi_rods.swimmer import fit, fit_inputs
from taichi_rods.swimmer.design import SwimmerDesign

# the quick swimmer of tests/test_sweep.py: 20 Hz contractions, short 8-element tails
QUICK_TOML = ("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
              "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n"
              "steady_start_periods = 1.0\nduration_s = 0.25\n")
PERIOD_S = 1 / 20.0
F_FREE = "--free=muscle.peak_force_n=1e-6:3e-5"


@pytest.fixture
def quick(tmp_path):
    path = tmp_path / "quick.toml"
    path.write_text(QUICK_TOML)
    return path


def write_track(path, times, x, y, header="time_s,x_um,y_um"):
    rows = [header] + [f"{t},{a},{b}" for t, a, b in zip(times, x, y)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture
def good_track(tmp_path):
    t = np.linspace(0, 3 * PERIOD_S, 31)
    return write_track(tmp_path / "track.csv", t, 1e3 + t, 2.0 + 0 * t)


# -- parsing --------------------------------------------------------------------------------------
def test_free_start_and_target_parse_to_the_loaders_values():
    fr = fit_inputs.parse_free("muscle.peak_force_n=2e-6:2e-5")
    assert (fr.column, fr.low, fr.high, fr.width) == ("muscle_peak_force_n", 2e-6, 2e-5, 2e-5 - 2e-6)
    frees = fit_inputs.parse_frees(["muscle.peak_force_n=2e-6:2e-5", "material.pdms_youngs_modulus_pa=5e5:4e6"])
    starts = fit_inputs.parse_starts(["material.pdms_youngs_modulus_pa=1e6"], frees, SwimmerDesign())
    assert starts == {"muscle_peak_force_n": 7.64e-6, "material_pdms_youngs_modulus_pa": 1e6}
    t = fit_inputs.parse_target("velocity_m_per_s=8.5e-7+-2e-8")
    assert (t.column, t.value, t.sigma, t.sigma_given) == ("velocity_m_per_s", 8.5e-7, 2e-8, True)
    t = fit_inputs.parse_target("velocity_m_per_s=8.5e-7")
    assert t.sigma == pytest.approx(8.5e-9) and not t.sigma_given


@pytest.mark.parametrize("text, words", [
    ("tail.elements=4:8", ["tail.elements", "integer", "real number"]),
    ("swimmer.model=1:2", ["swimmer.model", "text"]),
    ("muscle.frequency_hz=1:5", ["muscle.frequency_hz", "cannot be free"]),
    ("run.dt_s=0:1e-6", ["run.dt_s", "cannot be free"]),
    ("muscle.peak_force_n=2e-5:2e-6", ["muscle.peak_force_n", "LOW", "below HIGH"]),
    ("muscle.peak_force_n=2e-6:2e-6", ["muscle.peak_force_n", "LOW", "below HIGH"]),
    ("muscle.peak_force_n=2e-6:1", ["muscle.peak_force_n", "allowed range"]),
    ("muscle.peak_force_n=2e-6", ["muscle.peak_force_n", "LOW:HIGH"]),
    ("muscle.peak_force_n=a:b", ["muscle.peak_force_n", "expected a number"]),
    ("muscle.peak_forse_n=1:2", ["muscle.peak_forse_n", "unknown field"]),
    ("muscle.peak_force_n", ["SECTION.FIELD=LOW:HIGH"]),
])
def test_bad_free_fields_name_the_field(text, words):
    with pytest.raises(InputError) as exc:
        fit_inputs.parse_free(text)
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_a_free_field_given_twice_or_none_is_refused():
    with pytest.raises(InputError, match="muscle.peak_force_n: given twice"):
        fit_inputs.parse_frees(["muscle.peak_force_n=1e-6:2e-5", "muscle.peak_force_n=2e-6:3e-5"])
    with pytest.raises(InputError, match="at least one"):
        fit_inputs.parse_frees([])


def test_starts_outside_the_bounds_are_refused():
    frees = fit_inputs.parse_frees(["muscle.peak_force_n=1e-5:2e-5"])
    with pytest.raises(InputError, match=r"muscle.peak_force_n: 7.64e-06 \(the design's value"):
        fit_inputs.parse_starts([], frees, SwimmerDesign())
    with pytest.raises(InputError, match="muscle.peak_force_n: 3e-05 .*outside the bounds"):
        fit_inputs.parse_starts(["muscle.peak_force_n=3e-5"], frees, SwimmerDesign())
    with pytest.raises(InputError, match="tail.length_m: not a free field"):
        fit_inputs.parse_starts(["tail.length_m=1e-3"], frees, SwimmerDesign())


@pytest.mark.parametrize("text, words", [
    ("speed_m_per_s=1e-6", ["speed_m_per_s", "not a column", "velocity_m_per_s"]),
    ("velocity_m_per_s=fast", ["velocity_m_per_s", "VALUE+-SIGMA"]),
    ("velocity_m_per_s=1e-6+-0", ["velocity_m_per_s", "SIGMA", "> 0"]),
    ("velocity_m_per_s=0", ["velocity_m_per_s", "SIGMA", "give +-SIGMA"]),
    ("velocity_m_per_s=nan", ["velocity_m_per_s", "finite"]),
])
def test_bad_targets_name_the_column(text, words):
    with pytest.raises(InputError) as exc:
        fit_inputs.parse_target(text)
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_a_contraction_peak_gives_the_drive_phase_at_the_first_sample():
    from taichi_rods.swimmer.build import muscle_force

    d = SwimmerDesign()
    period = 1 / d.muscle_frequency_hz
    pulse = muscle_force(d)
    peak = 5.5 * period   # a pulse train peaks at (n - 1/2) T
    t = np.linspace(peak - 0.2 * period, peak + 0.2 * period, 4001)
    assert t[np.argmax(pulse(t))] == pytest.approx(peak, abs=1e-4 * period)
    # a track whose first sample is at data time 0.2 T, the peak (model 5.5 T) at data time 3.0 T
    assert fit.drive_phase(0.2 * period, 3.0 * period, period) == pytest.approx(0.7 * period)
    assert fit.drive_phase(3.0 * period, 3.0 * period, period) == pytest.approx(0.5 * period)


# -- tracks ---------------------------------------------------------------------------------------
def test_a_track_is_read_in_si_and_drift_corrects_output_gives_its_corrected_columns(tmp_path, good_track):
    tr = fit_inputs.load_track(good_track, PERIOD_S)
    assert tr.xy_m[0] == pytest.approx([1e-3, 2e-6]) and tr.span_s == pytest.approx(3 * PERIOD_S)
    t = np.linspace(0, 3 * PERIOD_S, 31)
    corrected = tmp_path / "drift_corrected.csv"
    corrected.write_text("time_s,x_m,y_m,x_cor_m,y_cor_m,r_m,r_cor_m\n"
                         + "".join(f"{v},1,2,{v * 2},3,0,0\n" for v in t))
    tr = fit_inputs.load_track(corrected, PERIOD_S)
    assert tr.xy_m[:, 0] == pytest.approx(2 * t) and np.all(tr.xy_m[:, 1] == 3)
    tr = fit_inputs.load_track(good_track, PERIOD_S, window=(0.0, 2.5 * PERIOD_S))
    assert tr.times_s[-1] <= 2.5 * PERIOD_S


def bad_tracks(tmp_path):
    t = np.linspace(0, 3 * PERIOD_S, 31)
    x = 1e3 + t
    nan = x.copy()
    nan[7] = np.nan
    unsorted = t.copy()
    unsorted[[4, 5]] = unsorted[[5, 4]]
    dup = t.copy()
    dup[5] = dup[4]
    short = np.linspace(0, 1.5 * PERIOD_S, 16)
    return {
        "nan": (write_track(tmp_path / "nan.csv", t, nan, x), ["x_um", "nan", "row 8"]),
        "unsorted": (write_track(tmp_path / "unsorted.csv", unsorted, x, x), ["time", "not strictly increasing",
                                                                             "goes back"]),
        "duplicate": (write_track(tmp_path / "dup.csv", dup, x, x), ["time", "not strictly increasing", "repeats"]),
        "short": (write_track(tmp_path / "short.csv", short, short, short), ["time", "drive period", "at least 2"]),
        "sparse": (write_track(tmp_path / "sparse.csv", t[::5], x[::5], x[::5]), ["time", "4 samples"]),
        "no units": (write_track(tmp_path / "nounit.csv", t, x, x, header="t,x,y"), ["'x'", "without a unit"]),
    }


@pytest.mark.parametrize("case", ["nan", "unsorted", "duplicate", "short", "sparse", "no units"])
def test_bad_tracks_are_refused_naming_the_column(tmp_path, case):
    path, words = bad_tracks(tmp_path)[case]
    with pytest.raises(InputError) as exc:
        fit_inputs.load_track(path, PERIOD_S)
    assert all(w in str(exc.value) for w in words), str(exc.value)


# -- the command line refuses bad input in one line, exit 2, nothing run -----------------------------
def cli_cases(tmp_path, quick, good_track):
    tracks = bad_tracks(tmp_path)
    return {
        "track with NaNs": ([str(quick), "--track", str(tracks["nan"][0]), F_FREE], "x_um"),
        "unsorted times": ([str(quick), "--track", str(tracks["unsorted"][0]), F_FREE], "time"),
        "duplicate times": ([str(quick), "--track", str(tracks["duplicate"][0]), F_FREE], "time"),
        "under two periods": ([str(quick), "--track", str(tracks["short"][0]), F_FREE], "time"),
        "lengths without units": ([str(quick), "--track", str(tracks["no units"][0]), F_FREE], "'x'"),
        "free not numeric": ([str(quick), "--track", str(good_track), "--free=tail.elements=4:8"], "tail.elements"),
        "free twice": ([str(quick), "--track", str(good_track), F_FREE, F_FREE], "muscle.peak_force_n"),
        "low >= high": ([str(quick), "--track", str(good_track), "--free=muscle.peak_force_n=3e-5:1e-6"],
                        "muscle.peak_force_n"),
        "start outside": ([str(quick), "--track", str(good_track), F_FREE, "--start=muscle.peak_force_n=5e-5"],
                          "muscle.peak_force_n"),
        "unknown target": ([str(quick), "--target=speed_m_per_s=1e-6", F_FREE], "speed_m_per_s"),
        "track and target": ([str(quick), "--track", str(good_track), "--target=velocity_m_per_s=1e-6", F_FREE],
                             "--track"),
        "neither": ([str(quick), F_FREE], "--track"),
        "no free": ([str(quick), "--target=velocity_m_per_s=1e-6"], "--free"),
    }


CLI_CASES = ["track with NaNs", "unsorted times", "duplicate times", "under two periods", "lengths without units",
             "free not numeric", "free twice", "low >= high", "start outside", "unknown target", "track and target",
             "neither", "no free"]


@pytest.mark.parametrize("case", CLI_CASES)
def test_bad_input_is_one_line_exit_2_and_nothing_runs(tmp_path, quick, good_track, case):
    args, word = cli_cases(tmp_path, quick, good_track)[case]
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["fit", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and word in lines[0], res.output
    assert not (out / "points").exists() and not (out / "fit.json").exists()


# -- the pieces of the method ---------------------------------------------------------------------
def test_align_finds_the_rotation_mirror_and_offset():
    rng = np.random.default_rng(0)
    model = rng.normal(size=(50, 2))
    c, s = math.cos(0.7), math.sin(0.7)
    rot = np.array([[c, -s], [s, c]])
    data = model @ rot.T + [3.0, -1.0]
    aligned, info = fit.align(data, model)
    assert np.allclose(aligned, data) and info["rotation_rad"] == pytest.approx(0.7) and not info["mirrored"]
    mirrored = (model * [1, -1]) @ rot.T
    aligned, info = fit.align(mirrored, model)
    assert np.allclose(aligned, mirrored) and info["mirrored"]


def test_covariance_is_s2_inverse_normal_matrix_and_unseen_directions_are_unbounded():
    rng = np.random.default_rng(1)
    jac = rng.normal(size=(40, 2)) * [1e3, 1e-3]
    r = rng.normal(size=40)
    cov, _ = fit.covariance(jac, r, dof_used=2, sigma_known=False)
    expected = np.linalg.inv(jac.T @ jac) * (r @ r) / 38
    assert np.allclose(cov, expected, rtol=1e-10)
    cov, _ = fit.covariance(jac, r, dof_used=2, sigma_known=True)
    assert np.allclose(cov, np.linalg.inv(jac.T @ jac), rtol=1e-10)
    singular = np.column_stack([jac[:, 0], 2 * jac[:, 0], jac[:, 1]])
    cov, sv = fit.covariance(singular, r, dof_used=3, sigma_known=True)
    assert np.isinf(cov[0, 0]) and np.isinf(cov[1, 1]) and np.isfinite(cov[2, 2]) and sv[-1] < 1e-6


# -- small real fits ------------------------------------------------------------------------------
def simulated_velocity(design_path) -> float:
    from taichi_rods.swimmer.run import SwimmerBatch

    batch = SwimmerBatch(SwimmerDesign.from_toml(design_path), threads=1)
    batch.run()
    return batch.results()[0].summary["velocity_m_per_s"]


@pytest.mark.slow
def test_a_velocity_target_gives_a_design_that_swims_at_it_and_a_rerun_recomputes_nothing(tmp_path, quick):
    out = tmp_path / "out"
    args = ["fit", str(quick), "--target=velocity_m_per_s=1.0e-6+-1e-8", F_FREE, "--out", str(out), "--threads", "1"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "fit.json").read_text())
    assert doc["mode"] == "targets" and doc["unconstrained"] == [] and doc["ran_this_time"] == len(doc["evaluations"])
    assert all(e["status"] == "ok" for e in doc["evaluations"])
    assert 0 < doc["standard_errors"]["muscle_peak_force_n"] <= 3e-5 - 1e-6
    assert simulated_velocity(out / "design-fitted.toml") == pytest.approx(1.0e-6, rel=5e-3)
    assert (out / "fit.png").stat().st_size > 0 and "velocity_m_per_s" in (out / "fit.csv").read_text()
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 0 and "ran 0 design(s)" in again.output, again.output
    assert json.loads((out / "fit.json").read_text())["best"] == doc["best"]


@pytest.mark.slow
def test_a_noise_free_track_gives_back_the_force_and_modulus_it_came_from(tmp_path, quick):
    from taichi_rods.swimmer.run import SwimmerBatch
    from taichi_rods.tracking.synthetic import lab_track, write_track as write_lab_track

    truth = {"muscle_peak_force_n": 5e-6, "material_pdms_youngs_modulus_pa": 1.2e6}
    design = SwimmerDesign.from_toml(quick).replace(**truth, run_duration_s=0.6)
    batch = SwimmerBatch(design, threads=1)
    batch.run()
    run = batch.results()[0]
    t, xy = lab_track(run.times_s, run.head_m[:, :2], 1.3 * PERIOD_S, 8 * PERIOD_S, rotation_rad=0.5,
                      offset_m=(1e-3, -2e-4))
    track = write_lab_track(tmp_path / "track.csv", t, xy)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["fit", str(quick), "--track", str(track), F_FREE,
                                    "--free=material.pdms_youngs_modulus_pa=5e5:4e6",
                                    "--start=muscle.peak_force_n=7.5e-6", "--start=material.pdms_youngs_modulus_pa=0.6e6",
                                    "--out", str(out), "--threads", "1"])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "fit.json").read_text())
    for name, value in truth.items():
        assert doc["best"][name] == pytest.approx(value, rel=1e-2), doc["best"]  # the bar
    assert doc["alignment"]["rotation_rad"] == pytest.approx(0.5, abs=1e-3) and not doc["alignment"]["mirrored"]
    # the track starts 1.3 periods into the run: 0.3 periods after a period start, where --drive-peak
    # at data time 0.2 periods (the peak half a period in) would put it
    assert doc["phase"]["drive_phase_at_first_sample_s"] == pytest.approx(0.3 * PERIOD_S, abs=1e-3 * PERIOD_S)
    assert doc["track"]["residual_rms_m"] < 1e-8
    assert (out / "fit.csv").read_text().startswith("time_s,x_m,y_m,model_x_m,model_y_m")


@pytest.mark.slow
def test_ctrl_c_keeps_finished_evaluations_and_the_rerun_recomputes_none_of_them(tmp_path, quick):
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "taichi_rods.cli", "fit", str(quick), "--target=velocity_m_per_s=1.0e-6+-1e-8",
           F_FREE, "--out", str(out), "--threads", "1"]
    # SIGINT as at a terminal: a job started with & by a non-interactive shell (as a CI script may
    # start this one) inherits it ignored, and then only the launches' deferral would hear it
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=dict(os.environ,
                            PYTHONUNBUFFERED="1"), text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = ""
    while "evaluation 2:" not in seen:
        line = proc.stdout.readline()
        if not line:
            break
        seen += line
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, seen + rest
    assert "go on with" in rest
    stored = {p.stem for p in (out / "points").glob("*.json")}
    assert len(stored) >= 4   # the two launches of 2 designs reported before the signal
    interrupted = json.loads((out / "fit.json").read_text())
    assert interrupted["interrupted"] is True and not (out / "design-fitted.toml").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    doc = json.loads((out / "fit.json").read_text())
    keys = {e["key"] for e in doc["evaluations"]}
    assert stored <= keys
    assert doc["ran_this_time"] == len(keys - stored)


@pytest.mark.slow
def test_a_track_fit_on_dask_stores_and_gives_the_same_bits_as_in_process(tmp_path, quick):
    from taichi_rods.swimmer.scheduler import dask_available
    from taichi_rods.swimmer.run import SwimmerBatch
    from taichi_rods.tracking.synthetic import lab_track, write_track as write_lab_track

    if not dask_available():
        pytest.skip("dask is not installed")
    batch = SwimmerBatch(SwimmerDesign.from_toml(quick).replace(muscle_peak_force_n=5e-6, run_duration_s=0.45),
                         threads=1)
    batch.run()
    run = batch.results()[0]
    t, xy = lab_track(run.times_s, run.head_m[:, :2], 1.3 * PERIOD_S, 5 * PERIOD_S, noise_m=1e-7, seed=3)
    track = write_lab_track(tmp_path / "track.csv", t, xy)
    docs = []
    for name, extra in (("here", []), ("dask", ["--scheduler", "local:1"])):
        out = tmp_path / name
        res = CliRunner().invoke(main, ["fit", str(quick), "--track", str(track), F_FREE, "--max-evaluations", "2",
                                        "--out", str(out), "--threads", "1", *extra])
        assert res.exit_code == 0, res.output
        docs.append(json.loads((out / "fit.json").read_text()))
        assert all("head_track" in json.loads(p.read_text())["summary"] for p in (out / "points").glob("*.json"))
    assert docs[0]["best"] == docs[1]["best"] and docs[0]["residuals"] == docs[1]["residuals"]
    assert docs[1]["provenance"]["scheduler"]["scheduler"] == "local:1"


@pytest.mark.slow
def test_a_field_the_data_do_not_see_is_named_in_one_warning_line(tmp_path, quick):
    """The fluid density enters only Re_f, not the velocity: its Jacobian column is zero."""
    out = tmp_path / "out"
    res = CliRunner().invoke(main, [
        "fit", str(quick), "--target=velocity_m_per_s=1.0e-6+-1e-8", F_FREE, "--free=fluid.density_kg_m3=900:1100",
        "--max-evaluations", "1", "--out", str(out), "--threads", "1"])
    assert res.exit_code == 0, res.output + res.stderr
    warnings = [ln for ln in res.stderr.splitlines() if "do not constrain" in ln]
    assert len(warnings) == 1 and "fluid.density_kg_m3" in warnings[0] and "muscle.peak_force_n" not in warnings[0]
    doc = json.loads((out / "fit.json").read_text())
    assert doc["unconstrained"] == ["fluid.density_kg_m3"]
    assert math.isfinite(doc["standard_errors"]["muscle_peak_force_n"])
