"""`taichi-rods validate --scheduler`: each case a Dask task; the tables are the bytes of the
in-process run, also when a worker is killed mid-run, and bad values are refused before anything
runs."""
from __future__ import annotations

import importlib.util
import json
import os
import signal
import threading
import time

import pytest
from click.testing import CliRunner

from taichi_rods.cli import main
from taichi_rods_validation.runner import run_cases

pytestmark = pytest.mark.slow  # Dask clusters running validation cases

needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="needs taichi-rods[dask]")
CASES = ["table-s3", "actuation-amplitude"]  # two quick cases, one of each kind (beam, swimmer batch)


def checks_of(out) -> dict:
    return {name: [(c["name"], c["value"], c["rel_error"], c["passed"])
                   for c in json.loads((out / f"{name}.json").read_text())["checks"]] for name in CASES}


def assert_same_results(out, ref) -> None:
    """out holds CASES' tables, each the bytes of ref's (which may hold other cases too)."""
    tables = sorted(t for name in CASES for t in json.loads((ref / f"{name}.json").read_text())["tables"].values())
    assert tables and tables == sorted(p.name for p in out.glob("*.csv"))
    for name in tables:
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    assert checks_of(out) == checks_of(ref)


@pytest.fixture(scope="module")
def in_process(fast_suite):
    """The run of CASES without Dask: the session's fast suite (conftest.py), which holds them."""
    out, *_ = fast_suite
    assert all(c["passed"] for name in CASES for c in json.loads((out / f"{name}.json").read_text())["checks"])
    return out


@needs_dask
def test_local_cluster_writes_the_in_process_tables(in_process, tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["validate", *[a for c in CASES for a in ("--case", c)], "--scheduler", "local:2",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "2 case(s) as Dask tasks on local:2" in res.output
    assert_same_results(out, in_process)


@needs_dask
def test_a_worker_killed_mid_run_has_its_case_rerun(in_process, tmp_path):
    """A running cluster joined by tcp://: once a case runs on a worker, that worker is killed
    (SIGKILL). Its case runs again elsewhere and the tables are still the in-process bytes."""
    from distributed import Client, LocalCluster

    out = tmp_path / "out"
    killed = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        codes = []
        runner = threading.Thread(target=lambda: codes.append(run_cases(CASES, "fast", out,
                                                                        scheduler=cluster.scheduler_address)))
        runner.start()
        deadline = time.time() + 120
        while not killed and time.time() < deadline:
            running = client.run(lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing])
            busy = [w for w, keys in running.items() if keys]
            if busy:
                time.sleep(1.0)  # let it get into the case
                pids = client.run(os.getpid)
                killed.update(worker=busy[0], keys=running[busy[0]])
                os.kill(pids[busy[0]], signal.SIGKILL)
            time.sleep(0.1)
        runner.join(timeout=600)
        assert killed, "no case ever ran on a worker"
        assert killed["worker"] not in client.nthreads()  # it was lost (and its nanny started another)
    assert codes == [0]
    assert_same_results(out, in_process)


@pytest.mark.parametrize("value", ["local:0", "local:x", "udp://host:1", "bogus", "local:2:3"])
def test_bad_scheduler_values_are_refused_before_anything_runs(tmp_path, monkeypatch, value):
    from taichi_rods import runtime

    def no_compiling(*args, **kwargs):
        raise AssertionError("Taichi was initialised")
    monkeypatch.setattr(runtime, "init", no_compiling)
    res = CliRunner().invoke(main, ["validate", "--case", "table-s3", "--scheduler", value, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "--scheduler" in res.output and "local:N" in res.output and "tcp://HOST:PORT" in res.output
    assert not (tmp_path / "o" / "table-s3.json").exists()
