"""Faults, round two: signals, shared output folders, full disks and file size limits, sizes the
machine cannot hold, sweeps that must run what they are asked, a report that trusts none of its
inputs, and a hostile environment. Each ends in one line with a documented exit code
(docs/faults.md), or in a valid run with nothing lost."""
from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from taichi_rods.runtime import interrupts
from taichi_rods.io.atomic import Staged, write_atomic
from taichi_rods.cli import main
from taichi_rods.runtime.threads import check_threads, max_threads
from taichi_rods.io.out_folder import check_not_overwritten
from taichi_rods.errors import InputError
from taichi_rods.io.folder_lock import FolderBusy, FolderLock
from taichi_rods.swimmer import sweep
from taichi_rods.swimmer.design import SwimmerDesign

# a reduced swimmer with 6-element tails: 20 Hz contractions, 10 records a period
SMALL = ("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
         "[tail]\nelements = 6\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\nduration_s = 0.02\n")


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def one_error_line(output: str) -> str:
    """The output's one line starting "error: " (and no traceback)."""
    assert "Traceback" not in output, output
    errors = [line for line in output.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, output
    return errors[0]


def _cli(*args, env=None, preexec_fn=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "taichi_rods.cli", *map(str, args)], capture_output=True, text=True,
                          env=None if env is None else {**os.environ, **env}, preexec_fn=preexec_fn, timeout=timeout)


def _file_limit(n_bytes: int):
    def preexec():  # the shell's ulimit -f, in the child only
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    return preexec


# -- signals ----------------------------------------------------------------------------------------
def test_sigterm_is_deferred_like_ctrl_c_and_exits_143():
    with interrupts.DeferredInterrupt() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert stop.requested
    assert interrupts.exit_code() == 143 and interrupts.stopped_by() == "terminated (SIGTERM)"
    with interrupts.DeferredInterrupt() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
    assert stop.requested and interrupts.exit_code() == 130
    before = signal.getsignal(signal.SIGTERM)
    try:
        interrupts.terminate_as_interrupt()
        with pytest.raises(KeyboardInterrupt):  # Terminated: kept where Ctrl-C's work is kept
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.5)
    finally:
        signal.signal(signal.SIGTERM, before)


def test_a_signal_in_a_batchs_last_launch_stops_the_batches_after_it():
    """Ctrl-C while the last launch of a batch runs lets that batch finish and keeps it, then
    stops: no later batch starts (a fit or sweep would have gone on to its next evaluation)."""
    import tomllib

    designs = [SwimmerDesign.from_dict(tomllib.loads(SMALL)).replace(tail_length_m=length)
               for length in (0.6e-3, 0.5e-3)]
    kept = []

    def at_the_end(fraction, text):
        if fraction >= 0.5 and not kept:  # the first batch's last progress call, inside its last launch's deferral
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)

    with pytest.raises(KeyboardInterrupt):
        sweep.run_in_batches(designs, max_size=1, progress=at_the_end, on_batch=kept.append)
    assert len(kept) == 1 and kept[0].finished
    assert not interrupts.take_deferred()  # acted on


@pytest.mark.slow
def test_sigterm_during_simulate_keeps_the_records_and_exits_143(small, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "taichi_rods.cli", "simulate", str(small), "--duration", "100",
                             "--checkpoint-every", "1", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "200"})
    deadline = time.time() + 240
    while not (out / "checkpoint.npz").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)  # the first checkpoint (after 1 s of wall time) says stepping has begun
    proc.send_signal(signal.SIGTERM)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 143, output
    assert "terminated (SIGTERM); resume with:" in output and "Traceback" not in output
    s = json.loads((out / "summary.json").read_text())["summary"]
    assert s["interrupted"] is True and 0 < s["simulated_time_s"] < 100
    assert (out / "trajectory.csv").exists() and (out / "checkpoint.npz").exists()


def test_a_command_that_does_not_catch_sigterm_ends_in_one_line_and_143(tmp_path, monkeypatch):
    """report keeps nothing half-made: SIGTERM while it renders discards its staged files."""
    import taichi_rods_reports.build as build

    results = _good_report(tmp_path)
    before = (results / "comparison.html").read_bytes()

    def terminated(*args, **kwargs):
        interrupts.note(signal.SIGTERM)
        raise interrupts.Terminated

    monkeypatch.setattr(build, "build_report", terminated)
    res = CliRunner().invoke(main, ["report", "--results", str(results)])
    assert res.exit_code == 143 and res.output.strip() == ("terminated (SIGTERM): stopped before its files were "
                                                           "complete; none of them was replaced"), res.output
    assert (results / "comparison.html").read_bytes() == before


# -- shared folders ---------------------------------------------------------------------------------
def test_a_locked_folder_refuses_every_command_naming_the_holder(small, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "table-s3.json").write_text('{"case": "table-s3", "checks": []}')
    with FolderLock(out, "simulate"):
        with pytest.raises(FolderBusy, match=f"pid {os.getpid()}: taichi-rods simulate"):
            FolderLock(out, "sweep").acquire()
        for args in (["simulate", small, "--out", out], ["sweep", small, "--vary", "tail.length_m=0.6e-3", "--out", out],
                     ["validate", "--case", "table-s3", "--out", out], ["report", "--results", out],
                     ["fit", small, "--target", "velocity_m_per_s=8.5e-7", "--free", "muscle.peak_force_n=2e-6:2e-5",
                      "--out", out]):
            res = CliRunner().invoke(main, [str(a) for a in args])
            line = one_error_line(res.output)
            assert res.exit_code == 2 and f"--out {out}: in use by another run (pid {os.getpid()}" in line, res.output
        assert sorted(p.name for p in out.iterdir()) == [".taichi-rods.lock", "table-s3.json"]
    FolderLock(out, "sweep").acquire().release()  # released: free again


def test_the_lock_of_a_process_that_died_blocks_nothing(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom taichi_rods.io.folder_lock import FolderLock\n"
                               "FolderLock(sys.argv[1], 'validate').acquire()\nprint('held', flush=True)\ntime.sleep(60)",
                               str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(FolderBusy, match=f"pid {holder.pid}: taichi-rods validate"):
        FolderLock(tmp_path, "report").acquire()
    holder.kill()
    holder.wait()
    FolderLock(tmp_path, "report").acquire().release()


def test_an_output_is_never_written_over_an_input(small, tmp_path):
    design = tmp_path / "design.toml"
    design.write_text("# my own notes\n" + SMALL)
    res = CliRunner().invoke(main, ["simulate", str(design), "--out", str(tmp_path)])
    line = one_error_line(res.output)
    assert res.exit_code == 2 and "would overwrite the input" in line and "design.toml" in line
    assert design.read_text().startswith("# my own notes")
    with pytest.raises(InputError, match="would overwrite"):
        check_not_overwritten(tmp_path / "." / "", ["comparison.pdf"], [tmp_path / "comparison.pdf"])
    check_not_overwritten(tmp_path / "elsewhere", ["design.toml"], [design])  # another folder: fine


# -- full disks and file limits ---------------------------------------------------------------------
def test_staged_files_are_all_published_or_none(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.json"
    a.write_text("old a")
    b.write_text("old b")

    def full_disk(fh):
        fh.write(b"part")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError), Staged() as staged:
        staged.remove(b)
        staged.write(a, lambda fh: fh.write(b"new a"))
        staged.write(b, full_disk)
        staged.commit()
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.json"]  # no temporary left
    with Staged() as staged:
        staged.write(a, lambda fh: fh.write(b"new a"))
        staged.remove(b)
        staged.commit()
    assert a.read_text() == "new a" and not b.exists()


def test_a_write_over_the_file_size_limit_leaves_the_earlier_file(tmp_path):
    """ulimit -f in a child process (in this one it would also cap pytest's own output, when that
    goes to a file already past the limit)."""
    target = tmp_path / "big.bin"
    write_atomic(target, lambda fh: fh.write(b"A" * 1000))
    code = ("import errno, sys\nfrom taichi_rods.io.atomic import write_atomic\n"
            "try:\n    write_atomic(sys.argv[1], lambda fh: fh.write(b'B' * 10000))\n"
            "except OSError as exc:\n    print(errno.errorcode[exc.errno])\n")
    res = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, timeout=60,
                         preexec_fn=_file_limit(4096))
    assert res.stdout.strip() == "EFBIG", res.stderr
    assert target.read_bytes() == b"A" * 1000 and [p.name for p in tmp_path.iterdir()] == ["big.bin"]


def _good_report(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "table-s3.json").write_text(json.dumps({"case": "table-s3", "passed": True, "checks": [
        {"name": "re_f_case1", "value": 1.0, "reference_value": 1.0, "rel_error": 0.0, "tolerance": 0.05,
         "passed": True}]}))
    res = CliRunner().invoke(main, ["report", "--results", str(results)])
    assert res.exit_code == 0, res.output
    return results


@pytest.mark.slow
def test_report_under_a_file_size_limit_is_one_line_and_keeps_the_old_report(tmp_path):
    results = _good_report(tmp_path)
    before = {n: (results / n).read_bytes() for n in ("comparison.html", "comparison.pdf")}
    res = _cli("report", "--results", results, preexec_fn=_file_limit(30 * 1024), timeout=120)
    line = one_error_line(res.stderr)
    assert res.returncode == 1 and "cannot write the report" in line and "left as it was" in line, res.stderr
    assert {n: (results / n).read_bytes() for n in before} == before
    assert not [p for p in results.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_simulate_under_a_file_size_limit_leaves_the_earlier_run_whole(small, tmp_path):
    out = tmp_path / "out"
    res = _cli("simulate", small, "--duration", "0.06", "--out", out)
    assert res.returncode == 0, res.stderr
    names = ("trajectory.csv", "summary.json", "trajectory.png", "design.toml", "checkpoint.npz")
    before = {n: (out / n).read_bytes() for n in names}
    for limit in (24 * 1024, 10 * 1024):  # the ulimit -f 24 and 10 (the final checkpoint fails)
        res = _cli("simulate", small, "--duration", "0.1", "--out", out, preexec_fn=_file_limit(limit))
        line = one_error_line(res.stderr)
        assert res.returncode == 1 and "cannot write the results" in line, res.stderr
        assert {n: (out / n).read_bytes() for n in names} == before
        assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_validate_and_report_check_out_before_any_work(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    results = _good_report(tmp_path)
    for args in (["validate", "--case", "table-s3", "--out", blocker / "sub"],
                 ["report", "--results", results, "--out", blocker / "sub"]):
        t0 = time.perf_counter()
        res = CliRunner().invoke(main, [str(a) for a in args])
        line = one_error_line(res.output)
        assert res.exit_code == 2 and line.startswith(f"error: --out {blocker / 'sub'}: cannot write there"), res.output
        assert time.perf_counter() - t0 < 5


# -- sizes the machine cannot hold ------------------------------------------------------------------
@pytest.mark.parametrize("threads", [0, -1, max_threads() + 1, 3000, 100000])
def test_thread_counts_beyond_the_bound_are_refused_by_every_command(small, tmp_path, threads):
    for args in (["simulate", small], ["sweep", small, "--vary", "tail.length_m=0.6e-3"],
                 ["validate", "--case", "table-s3"]):
        res = CliRunner().invoke(main, [*map(str, args), "--threads", str(threads), "--out", str(tmp_path / "o")])
        line = one_error_line(res.output)
        assert res.exit_code == 2 and f"--threads: got {threads}; allowed range 1..{max_threads()}" in line, res.output
    res = CliRunner().invoke(main, ["bench", "--quick", "--threads", str(threads), "--out", str(tmp_path / "b.json")])
    assert res.exit_code == 2 and res.output.strip() == (f"bench: --threads: got {threads}; allowed range "
                                                         f"1..{max_threads()} (4 x the {max_threads() // 4} core(s) "
                                                         "this process may use)"), res.output
    assert check_threads(None) is None and check_threads(1) == 1 and check_threads(max_threads()) == max_threads()


def test_local_workers_beyond_the_bound_are_refused_before_any_start(small, tmp_path):
    for args in (["sweep", str(small), "--vary", "tail.length_m=0.6e-3"], ["validate", "--case", "table-s3"]):
        res = CliRunner().invoke(main, [*args, "--scheduler", f"local:{max_threads() + 1}", "--out", str(tmp_path / "o")])
        line = one_error_line(res.output)
        assert res.exit_code == 2 and f"N must be an integer in 1..{max_threads()}" in line, res.output


def test_a_huge_grid_is_counted_and_refused_before_it_is_built(small, tmp_path):
    t0 = time.perf_counter()
    res = CliRunner().invoke(main, ["sweep", str(small), "--vary", "tail.length_m=1e-3:2e-3:100000", "--vary",
                                    "tail.thickness_m=5e-6:2e-5:100000", "--out", str(tmp_path / "o")])
    line = one_error_line(res.output)
    assert res.exit_code == 2 and "10,000,000,000 points" in line and f"at most {sweep.MAX_POINTS:,}" in line
    assert time.perf_counter() - t0 < 20
    res = CliRunner().invoke(main, ["sweep", str(small), "--vary", f"tail.length_m=1e-3:2e-3:{sweep.MAX_POINTS + 1}",
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and f"{sweep.MAX_POINTS + 1:,} points" in one_error_line(res.output)


def test_the_grid_is_built_a_chunk_at_a_time():
    axes = sweep.parse_axes(["tail.length_m=0.6e-3:1e-3:5", "tail.thickness_m=8e-6,10e-6"])
    points = sweep.iter_grid(SwimmerDesign(), axes)
    assert not isinstance(points, list)
    sizes = [len(c) for c in sweep.chunks(points, 4)]
    assert sizes == [4, 4, 2] and sweep.count_points(axes) == 10


def test_records_that_do_not_fit_in_memory_are_refused_before_compiling(tmp_path, monkeypatch):
    """The issue's 38 GB of records under a 3 GB cap: refused with the estimate and the fields."""
    import taichi_rods.swimmer.run as run

    monkeypatch.setattr(run, "available_bytes", lambda: 3 * 2**30)
    design = tmp_path / "long.toml"
    design.write_text("[run]\nduration_s = 1000\nrecords_per_period = 10000\n")
    t0 = time.perf_counter()
    res = CliRunner().invoke(main, ["simulate", str(design), "--out", str(tmp_path / "o")])
    line = one_error_line(res.output)
    assert res.exit_code == 2 and "need about" in line and "more than the 3 GB available" in line
    assert "run.duration_s" in line and "run.records_per_period" in line
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "o" / "checkpoint.npz").exists()


def test_available_memory_reads_the_address_space_limit():
    code = ("import resource\nfrom taichi_rods.runtime import memory\nlimit = 3 * 2**30\n"
            "resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))\n"
            "print(memory.available_bytes() <= limit)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.stdout.strip() == "True", res.stderr


# -- sweeps run what was asked ----------------------------------------------------------------------
def test_points_that_differ_in_duration_or_step_never_share_a_batch():
    base = SwimmerDesign()
    designs = [base.replace(run_duration_s=0.05), base.replace(run_duration_s=0.2),
               base.replace(run_dt_s=1e-6), base.replace(run_dt_s=1.5e-6), base.replace(run_duration_s=0.05)]
    assert sweep.split_batches(designs) == [[0, 4], [1], [2], [3]]


@pytest.mark.slow
def test_sweep_csv_says_the_duration_and_step_each_point_ran(small, tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(small), "--vary", "run.duration_s=0.01,0.03",
                                    "--vary", "run.dt_s=1e-6,1.5e-6", "--out", str(out)])
    assert res.exit_code == 0, res.output
    import pandas as pd

    frame = pd.read_csv(out / "sweep.csv")
    assert frame["simulated_time_s"].tolist() == pytest.approx(frame["run_duration_s"].tolist(), rel=1e-9)
    # the step is shortened slightly so that whole periods fall on records, never lengthened
    assert (frame["dt_s"] <= frame["run_dt_s"]).all() and (frame["dt_s"] > 0.95 * frame["run_dt_s"]).all()


@pytest.mark.slow
def test_maximize_writes_the_grid_first_and_refines_in_launches_of_four(small, tmp_path, monkeypatch):
    out = tmp_path / "out"
    real = sweep.maximize
    seen = {}

    def checking(base, grid_values, axes, column, evaluate, **kw):
        seen["files"] = sorted(p.name for p in out.iterdir() if p.suffix in (".csv", ".png", ".json"))
        grid_launches = len(evaluate.batches)
        opt = real(base, grid_values, axes, column, evaluate, **kw)
        seen["refinement launches"] = [len(keys) for keys in evaluate.batches[grid_launches:]]
        return opt

    monkeypatch.setattr(sweep, "maximize", checking)
    design = tmp_path / "two-periods.toml"  # long enough for a head amplitude, from the start
    design.write_text(SMALL.replace("duration_s = 0.02", "duration_s = 0.1\nsteady_start_periods = 0.0"))
    res = CliRunner().invoke(main, ["sweep", str(design), "--vary", "tail.length_m=0.5e-3:0.9e-3:3",
                                    "--maximize", "head_lateral_amplitude_m", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert seen["files"] == ["sweep.csv", "sweep.json", "sweep.png"]
    sizes = seen["refinement launches"]
    assert sizes and all(n >= 4 for n in sizes), seen
    assert res.output.count("refining tail.length_m: launch") == len(sizes)


def test_the_refinement_narrows_in_rounds_of_four_candidates():
    """maximize on a known curve (no simulation): every launch holds 4 candidates, the optimum
    is found within the tolerance, and each launch is announced."""
    base = SwimmerDesign()
    axes = sweep.parse_axes(["tail.length_m=0.5e-3:1.5e-3:5"])
    best = 0.83e-3

    class Curve:
        launches = 0

        def __call__(self, designs, extra=None):
            Curve.launches += 1
            sizes.append(len(designs))
            return [{"summary": {"velocity_m_per_s": -(d.tail_length_m - best) ** 2}} for d in designs]

    sizes, lines = [], []
    grid_values = [({"tail_length_m": x}, -(x - best) ** 2) for x in axes[0].values]
    opt = sweep.maximize(base, grid_values, axes, "velocity_m_per_s", Curve(), say=lines.append)
    assert sizes and all(n == 4 for n in sizes)
    assert abs(opt.fields["tail_length_m"] - best) < 0.01 * 0.5e-3
    assert len(lines) == len(sizes) and all(line.startswith("refining tail.length_m: launch") for line in lines)
    with pytest.raises(InputError, match="at least 4"):
        sweep.maximize(base, grid_values, axes, "velocity_m_per_s", Curve(), candidates=1)


# -- the report -------------------------------------------------------------------------------------
def _case(name, checks, **top):
    return json.dumps({"case": name, "checks": checks, **top})


CHECK = {"name": "c", "quantity": "q", "unit": "1", "value": 1.0, "reference_value": 1.0, "rel_error": 0.0,
         "tolerance": 0.05, "passed": True}


def test_verdicts_are_recomputed_and_disagreements_shown_as_errors():
    from taichi_rods_reports.verdict import judge

    assert judge(CHECK)["passed"] is True and judge(CHECK)["verdict_error"] == ""
    lie = judge({**CHECK, "rel_error": 4.0, "passed": True})    # the issue's: 4 against 0.05, "passed"
    assert lie["passed"] is False and "disagrees" in lie["verdict_error"]
    own = judge({**CHECK, "reference_value": None, "value": 4.0, "rel_error": 4.0, "passed": True, "metric": "own"})
    assert own["passed"] is False and "'passed': True disagrees with rel_error 4" in own["verdict_error"]
    tampered = judge({**CHECK, "value": 2.0, "rel_error": 0.0, "metric": "relative"})
    assert tampered["passed"] is False and "stored rel_error 0 disagrees" in tampered["verdict_error"]
    assert judge({**CHECK, "tolerance": float("nan")})["verdict_error"]
    text = judge({**CHECK, "value": "1.0"})
    assert text["passed"] is False and "no measured error" in text["verdict_error"]
    failed_measurement = judge({**CHECK, "value": None, "rel_error": None, "passed": False})
    assert failed_measurement["passed"] is False and failed_measurement["verdict_error"] == ""
    honest_fail = judge({**CHECK, "value": 2.0, "rel_error": 1.0, "passed": False})
    assert honest_fail["passed"] is False and honest_fail["verdict_error"] == ""


def test_the_report_shows_lies_as_errors_and_one_entry_per_case(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    failing = {**CHECK, "value": 2.0, "rel_error": 1.0, "passed": False}
    (results / "table-s3.json").write_text(_case("table-s3", [failing], passed=True))
    (results / "table-s3 (copy).json").write_text(_case("table-s3", [CHECK], passed=True))
    (results / "frequency-response.json").write_text(_case("table-s3", [CHECK]))
    (results / "convergence.json").write_text(_case("convergence", [{**CHECK, "rel_error": 4.0}], passed=True))
    from taichi_rods_reports.load import load_results

    entries = {e.name: e for e in load_results(results)}
    assert sum(e.name == "table-s3" for e in load_results(results)) == 1
    assert entries["table-s3"].status == "ERROR" and "conflict: 3 files" in entries["table-s3"].error
    assert "frequency-response.json holds case table-s3" in entries["frequency-response"].error
    assert entries["convergence"].status == "ERROR" and "disagrees" in entries["convergence"].error
    (results / "table-s3 (copy).json").unlink()
    (results / "frequency-response.json").unlink()
    entries = {e.name: e for e in load_results(results)}
    assert entries["table-s3"].status == "ERROR" and "stored 'passed': True disagrees with its checks (0/1" \
        in entries["table-s3"].error
    res = CliRunner().invoke(main, ["report", "--results", str(results)])
    assert res.exit_code == 0, res.output
    html = (results / "comparison.html").read_text()
    assert "table-s3: ERROR" in html and "convergence: ERROR" in html and ">PASS<" not in html


# -- the environment --------------------------------------------------------------------------------
def test_a_nonsense_backend_is_one_line_for_every_command():
    for args in (["--help"], ["simulate", "--help"], ["report", "--help"]):
        res = _cli(*args, env={"TAICHI_RODS_BACKEND": "nonsense"}, timeout=120)
        line = one_error_line(res.stderr)
        assert res.returncode == 2 and "TAICHI_RODS_BACKEND: got 'nonsense'" in line and not res.stdout


def test_an_unwritable_kernel_cache_folder_is_replaced_with_a_warning(monkeypatch, capsys):
    from taichi_rods.runtime import initialise as runtime

    monkeypatch.setattr(runtime, "_cache_checked", None)
    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", "/dev/null/ticache")
    folder = runtime.cache_folder()
    warning = capsys.readouterr().err.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("warning: Taichi's kernel cache folder /dev/null/ticache")
    assert folder is not None and os.access(folder, os.W_OK) and "taichi-rods-ticache" in folder.name


@pytest.mark.slow
def test_simulate_with_home_dev_null_runs_and_exits_cleanly(small, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("TI_OFFLINE_CACHE_FILE_PATH", "MPLCONFIGDIR")}
    res = subprocess.run([sys.executable, "-m", "taichi_rods.cli", "simulate", str(small), "--duration", "0.01",
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300,
                         env={**env, "HOME": "/dev/null"})
    assert res.returncode == 0, res.stderr[-2000:]   # it segfaulted at exit (-11)
    warnings = [line for line in res.stderr.splitlines() if "warning" in line.lower() or "matplotlib" in line.lower()]
    assert len(warnings) == 1 and warnings[0].startswith("warning: Taichi's kernel cache"), res.stderr
    assert (tmp_path / "out" / "summary.json").exists()


@pytest.mark.slow
def test_a_batch_refused_mid_sweep_keeps_what_finished(small, tmp_path, monkeypatch):
    """The second batch's records do not fit in memory: one line, exit 2, and sweep.csv lists
    the first point as run and the second as not run."""
    import pandas as pd

    import taichi_rods.swimmer.run as run

    monkeypatch.setattr(run, "available_bytes", lambda: 200 * 2**20)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(small), "--vary", "run.duration_s=0.01,50000", "--out", str(out)])
    line = one_error_line(res.output)
    assert res.exit_code == 2 and "more than the 0.195 GB available" in line, res.output
    frame = pd.read_csv(out / "sweep.csv")
    assert frame["status"].tolist()[1] == "not run" and frame["simulated_time_s"].iloc[0] == pytest.approx(0.01)


def test_a_signal_while_the_files_are_written_waits_for_them(tmp_path, monkeypatch):
    """SIGTERM in the middle of writing sweep's files: all three are written first, then the
    sweep stops as asked."""
    from types import SimpleNamespace

    axes = sweep.parse_axes(["tail.length_m=0.6e-3,0.8e-3"])
    real_plot = sweep.plot

    def plot_then_signal(frame, axes, fh):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        real_plot(frame, axes, fh)

    monkeypatch.setattr(sweep, "plot", plot_then_signal)
    with pytest.raises(KeyboardInterrupt):
        sweep._write_files(tmp_path, SwimmerDesign(), axes, sweep.frame_of([], axes), 2, [], None, False,
                           SimpleNamespace(ran=0, launches=0), None, None, None, None, None)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.csv", "sweep.json", "sweep.png"]
    assert interrupts.exit_code() == 143


@pytest.mark.slow
def test_a_full_disk_at_the_end_names_the_checkpoint_the_run_left(small, tmp_path, monkeypatch):
    """The results cannot be written (ENOSPC) after checkpoints were: one line says that the
    earlier files are whole but for the checkpoint, which now holds this run."""
    import taichi_rods.swimmer.output as output

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(output, "write_run", full_disk)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["simulate", str(small), "--duration", "0.05", "--checkpoint-every", "1e-3",
                                    "--out", str(out)])
    line = one_error_line(res.output)
    assert res.exit_code == 1 and "No space left on device" in line and "but for checkpoint.npz" in line, res.output
    assert "--resume goes on from there" in line and (out / "checkpoint.npz").exists()
    assert not (out / "summary.json").exists()
