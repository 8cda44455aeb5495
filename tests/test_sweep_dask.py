"""`taichi-rods sweep --scheduler`: a sweep run as Dask tasks (one batch each) gives the in-process
run's files to the byte, survives a worker killed mid-sweep with its finished points kept, and bad
--scheduler values are refused before anything starts. The Dask tests are skipped without Dask."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from taichi_rods.cli import main
from taichi_rods.swimmer import scheduler, sweep
from taichi_rods.swimmer.design import SwimmerDesign
from test_sweep import QUICK_TOML

pytestmark = pytest.mark.slow  # Dask clusters of worker processes


needs_dask = pytest.mark.skipif(not scheduler.dask_available(), reason="dask[distributed] is not installed")

# tests/test_sweep.py's quick swimmer, run a little longer so that a batch is still running when a
# worker is killed: 6 points in 4 batches of at most 2 (the element counts cannot share a launch)
DESIGN_TOML = QUICK_TOML.replace("duration_s = 0.15", "duration_s = 0.3")
GRID = ["--vary", "tail.length_m=0.5e-3:0.9e-3:3", "--vary", "tail.elements=8,10", "--batch-size", "2"]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "quick.toml"
    path.write_text(DESIGN_TOML)
    return path


@pytest.fixture(scope="module")
def in_process(design_file, tmp_path_factory):
    """The grid run in this process, as the reference."""
    out = tmp_path_factory.mktemp("in_process")
    res = CliRunner().invoke(main, ["sweep", str(design_file), *GRID, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "ran 6 in 4 launch(es)" in res.output
    return out


def points_of(out) -> dict:
    """Every stored point by file name, without the one field that is wall time."""
    points = {}
    for p in (out / "points").glob("*.json"):
        doc = json.loads(p.read_text())
        doc["summary"].pop("wall_time_s")
        points[p.name] = doc
    return points


def assert_same_sweep(out, ref) -> None:
    assert (out / "sweep.csv").read_bytes() == (ref / "sweep.csv").read_bytes()
    assert points_of(out) == points_of(ref) and len(points_of(ref)) == 6
    mine, theirs = (json.loads((d / "sweep.json").read_text()) for d in (out, ref))
    for doc in (mine, theirs):   # where and when it ran, and how it was asked for
        doc.pop("provenance")
        doc.pop("command")
    assert mine == theirs


@needs_dask
def test_local_cluster_gives_the_in_process_files_to_the_byte(design_file, in_process, tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(design_file), *GRID, "--scheduler", "local:2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "Dask: local:2, 2 worker(s)" in res.output and "ran 6 in 4 launch(es)" in res.output
    assert all(f"batch {k}/4: done" in res.output for k in range(1, 5)), res.output
    assert "sweep 100.0%" in res.output
    assert_same_sweep(out, in_process)
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["provenance"]["scheduler"]["workers"] == 2 and "--scheduler" in doc["command"]
    assert json.loads((in_process / "sweep.json").read_text())["provenance"]["scheduler"] is None


@needs_dask
def test_a_worker_killed_mid_sweep_has_its_batch_rerun_and_finished_points_kept(design_file, in_process, tmp_path):
    """A running cluster joined by tcp://: when the first batch is done, a worker that is running
    another is killed (SIGKILL). Its batch runs again elsewhere; the sweep finishes with the
    in-process bytes, and the points kept before the kill are not run again."""
    from distributed import Client, LocalCluster

    out = tmp_path / "out"
    base = SwimmerDesign.from_toml(design_file)
    axes = sweep.parse_axes(GRID[1:4:2])
    killed = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster, Client(cluster) as client:

        def progress(fraction, text):
            if killed or not text.endswith("done"):
                return
            for _ in range(100):   # the next batch may take a moment to start
                running = client.run(lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing])
                busy = [w for w, keys in running.items() if keys]
                if busy:
                    break
                time.sleep(0.02)
            assert busy, f"no batch running after the first finished: {running}"
            pids = client.run(os.getpid)
            killed.update(worker=busy[0], batches=running[busy[0]],
                          kept={p.name: p.read_bytes() for p in (out / "points").glob("*.json")})
            os.kill(pids[busy[0]], signal.SIGKILL)

        result = sweep.run_sweep(base, axes, out, max_size=2, progress=progress, scheduler=cluster.scheduler_address)
        assert killed["worker"] not in client.nthreads()   # it was lost (and its nanny started another)
    assert killed["batches"] and killed["kept"]
    assert not result.interrupted and result.ran == 6 and result.launches == 4
    assert_same_sweep(out, in_process)
    for name, text in killed["kept"].items():   # kept as they were: not run again
        assert (out / "points" / name).read_bytes() == text


def _sigint(disposition):
    """The child's SIGINT disposition as it starts: Python's default, or ignored, as a job
    started with & by a non-interactive shell (a CI script) inherits it."""
    def preexec():
        signal.signal(signal.SIGINT, signal.SIG_DFL if disposition == "default" else signal.SIG_IGN)
    return preexec


@needs_dask
@pytest.mark.parametrize("disposition", ["default", "ignored"])
def test_ctrl_c_cancels_the_tasks_and_keeps_what_finished(design_file, tmp_path, disposition):
    """Ctrl-C at the terminal (SIGINT to the whole process group, workers included) while the
    second of two batches runs on a worker: the first point is kept and written, the second is
    not run, exit status 130, and no worker prints a traceback. The same where the sweep started
    with SIGINT ignored (it then ran on, its driver polling, until the test timed out)."""
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "taichi_rods.cli", "sweep", str(design_file), "--vary",
                             "run.duration_s=0.2,1000", "--batch-size", "1", "--scheduler", "local:2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True, start_new_session=True,
                            preexec_fn=_sigint(disposition))
    seen = ""
    try:
        while "batch 1/2: done" not in seen:
            line = proc.stdout.readline()
            if not line:
                break
            seen += line
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, seen + rest
    frame = (out / "sweep.csv").read_text().splitlines()
    status = frame[0].split(",").index("status")
    assert [row.split(",")[status] for row in frame[1:]] == ["ok", "not run"]
    assert len(list((out / "points").glob("*.json"))) == 1
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    assert "go on with" in rest and "--scheduler local:2" in rest and "Traceback" not in seen + rest


BAD = ["local", "local:", "local:0", "local:x", "local:2:3", "local:1e3", "local:-1", "LOCAL:2", "tcp://", "tcp://host",
       "tcp://:8786", "tcp://host:0", "tcp://host:99999", "tcp://host:port", "http://host:8786", "host:8786",
       "127.0.0.1:8786", "threads", ""]


@pytest.mark.parametrize("value", BAD)
def test_bad_scheduler_values_are_refused_before_anything_starts(design_file, tmp_path, monkeypatch, value):
    import taichi_rods.runtime

    def no_compiling(*args, **kwargs):
        raise AssertionError("Taichi initialised for a refused --scheduler")

    monkeypatch.setattr(taichi_rods.runtime, "init", no_compiling)
    res = CliRunner().invoke(main, ["sweep", str(design_file), *GRID, "--scheduler", value,
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --scheduler"), res.output
    assert "local:N" in lines[0] and "tcp://HOST:PORT" in lines[0]
    assert not (tmp_path / "o" / "points").exists()


def test_without_dask_the_error_says_what_to_install(design_file, tmp_path, monkeypatch):
    monkeypatch.setattr(scheduler, "dask_available", lambda: False)
    res = CliRunner().invoke(main, ["sweep", str(design_file), *GRID, "--scheduler", "local:2",
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert res.output.startswith("error: --scheduler local:2") and "pip install 'taichi-rods[dask]'" in res.output
    assert not (tmp_path / "o" / "points").exists()


def test_the_in_process_path_imports_no_dask():
    code = ("import sys, taichi_rods.cli, taichi_rods.swimmer.sweep, taichi_rods.swimmer.sweep_command, "
            "taichi_rods.swimmer.scheduler as s; s.parse_scheduler('tcp://localhost:8786') if s.dask_available() "
            "else None; bad = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@needs_dask
def test_an_unreachable_scheduler_is_an_input_error(design_file, tmp_path, monkeypatch):
    monkeypatch.setattr(scheduler, "CONNECT_TIMEOUT_S", 1.0)
    res = CliRunner().invoke(main, ["sweep", str(design_file), *GRID, "--scheduler", "tcp://127.0.0.1:9",
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "error: --scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler there" in res.output
    assert not (tmp_path / "o" / "points").exists()
