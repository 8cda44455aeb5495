"""Faults: an instability keeps its records, kill -9 during a write leaves the old file or the new
one, and a crafted results folder cannot pull other files into the report."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
from click.testing import CliRunner

from taichi_rods.io.atomic import remove_leftovers
from taichi_rods.cli import main
from taichi_rods.errors import InstabilityError
from taichi_rods.solver.simulator import SPLIT_STEPS, Simulator
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.swimmer.output import write_run
from taichi_rods.swimmer.run import SwimmerBatch

QUICK = dict(muscle_frequency_hz=20.0, muscle_width_constant_1_per_s2=12607.0, tail_elements=8,
             tail_length_m=0.6e-3, run_records_per_period=10)


def _not_json(constant):
    raise AssertionError(f"{constant} is not JSON")


def test_instability_keeps_the_records_and_says_where(tmp_path):
    """A NaN injected mid-run (as a blow-up would make one): the records before it are kept and
    written, and the summary names the rod, node, step and time."""
    batch = SwimmerBatch(SwimmerDesign(**QUICK), duration_s=0.2)
    batch.n_steps, full = 4 * batch.record_every, batch.n_steps
    assert batch.run()
    kept = batch._records()[0].size
    batch.n_steps = full
    tail = batch.model.rod_nodes(batch.model.rod_names[batch.layout.tails[0]])
    batch.sim.state.x[0, tail.start + 3, 1] = np.nan
    try:
        batch.run()
        raise AssertionError("the NaN went unnoticed")
    except InstabilityError as exc:
        assert exc.step > 4 * batch.record_every and exc.node in (2, 3, 4)  # the NaN spreads in one step
    run = batch.results()[0]
    assert run.times_s.size == kept == 4 and np.all(np.isfinite(run.head_m))
    paths = write_run(run, tmp_path)
    doc = json.loads(paths["json"].read_text(), parse_constant=_not_json)  # strict: no NaN, no Infinity
    s = doc["summary"]
    assert s["unstable"] is True and s["instability"]["node_in_rod"] in (2, 3, 4)
    assert s["instability"]["rod"] == batch.model.rod_names[batch.layout.tails[0]]
    assert s["simulated_time_s"] < s["instability"]["time_s"] <= s["simulated_time_s"] + batch.dt_s * 1.5
    assert len(pd.read_csv(paths["csv"])) == 4


def test_unstable_design_exits_with_one_line_and_its_summary(tmp_path):
    design = tmp_path / "strong.toml"
    design.write_text("[muscle]\npeak_force_n = 1e-3\nrest_force_n = 1e-3\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["simulate", str(design), "--duration", "0.01", "--out", str(out)])
    assert res.exit_code == 1 and "Traceback" not in res.output, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    # only a rotation runs away (every position stays finite): the rod named is the one whose
    # element spins fastest, a tail (4e6 rad/s against the head's 6e3), not the system's first rod
    assert len(errors) == 1 and "unstable" in errors[0] and "rod 'tail0'" in errors[0]
    # dt is already below the estimate: the hint must not suggest the estimate
    assert "dt is already within the stable time step estimate" in errors[0]
    s = json.loads((out / "summary.json").read_text())["summary"]
    assert s["unstable"] is True and s["instability"]["step"] == 1
    assert (out / "trajectory.csv").exists() and not (out / "trajectory.png").exists()


WRITER = r"""
import sys
from taichi_rods.io.atomic import write_atomic
path = sys.argv[1]
blocks = [b"A" * (8 << 20), b"B" * (8 << 20)]
print("ready", flush=True)
i = 0
while True:
    write_atomic(path, lambda fh, b=blocks[i % 2]: [fh.write(b[k:k + 65536]) for k in range(0, len(b), 65536)])
    i += 1
"""


def test_kill_9_during_a_write_leaves_the_old_or_the_new_file(tmp_path):
    target = tmp_path / "result.bin"
    target.write_bytes(b"A" * (8 << 20))
    for delay in (0.05, 0.13, 0.29):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        data = target.read_bytes()
        assert len(data) == 8 << 20 and data in (b"A" * (8 << 20), b"B" * (8 << 20))
    remove_leftovers(tmp_path, ["result.bin"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.bin"]


def test_a_report_folder_with_traversal_paths_leaks_nothing(tmp_path):
    secret = "SECRET-OUTSIDE-THE-RESULTS-FOLDER"
    (tmp_path / "outside.csv").write_text(f"a\n{secret}\n")
    results = tmp_path / "results"
    results.mkdir()
    (results / "link.csv").symlink_to(tmp_path / "outside.csv")
    (results / "ok.csv").write_text("time_s,x_m\n0,1\n")
    tables = {"abs": str(tmp_path / "outside.csv"), "up": "../outside.csv", "link": "link.csv",
              "env": "/proc/self/environ", "deep": "../../../../etc/hostname", "ok": "ok.csv"}
    (results / "table-s3.json").write_text(json.dumps({"case": "table-s3", "passed": True, "checks": [],
                                                       "tables": tables}))
    (results / "sneaky.json").symlink_to(tmp_path / "outside.csv")
    (results / "deep-array.json").write_text("[" * 100000 + "]" * 100000)
    res = CliRunner().invoke(main, ["report", "--results", str(results), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    html = (tmp_path / "out" / "comparison.html").read_text()
    assert secret not in html and "PATH=" not in html
    for name in ("abs", "up", "link", "env", "deep"):
        assert f"table &#39;{name}&#39;: refused" in html
    assert "Table &#39;ok&#39;" in html  # the file inside is read
    assert "deep-array.json: unreadable JSON (nested too deeply)" in html
    for case in ("muscle-leg-deflection", "sperm-collapse", "tail-count", "single-tail-trajectory"):
        assert f"{case}: MISSING" in html


def test_report_of_a_missing_or_empty_folder_exits_non_zero(tmp_path):
    for folder in (tmp_path / "nowhere", tmp_path):
        res = CliRunner().invoke(main, ["report", "--results", str(folder), "--out", str(tmp_path / "out")])
        assert res.exit_code == 2 and "error: --results" in res.output
    assert not (tmp_path / "out").exists()


def test_long_record_intervals_are_cut_into_launches_of_the_wanted_size():
    """At a tiny time step one record interval is many seconds of work: launches follow the
    wall-time size, and a piece records only where it completes an interval."""
    every = 10 * SPLIT_STEPS
    since, records, launches = 0, 0, []
    for wanted in (200, 5000, 5000, 70000, 123456, 200000, 10**6):
        todo, kernel_every = Simulator._next_launch(wanted, 10**9, every, since)
        assert 1 <= todo <= wanted
        if kernel_every <= todo:  # the launch records: only at the ends of whole intervals
            assert (since + todo) % every == 0 and (kernel_every == every or since + todo == every)
        records += todo // kernel_every
        since = (since + todo) % every
        launches.append(todo)
    assert sum(launches) // every == records
    # short intervals are never cut, so where launches end cannot change a result
    assert Simulator._next_launch(10, 10**6, 500, 0) == (500, 500)
    assert Simulator._next_launch(1700, 10**6, 500, 0) == (1500, 500)


def test_taichi_leaves_no_flush_to_zero_behind():
    """ti.init and every launch leave the calling thread flushing subnormals to zero; the
    simulator restores the default, so inputs parsed and references computed afterwards in the
    same process keep them (float("5e-324") gave 0.0, and dt_s = 5e-324 silently meant automatic)."""
    from taichi_rods.runtime import fpenv

    sim = SwimmerBatch(SwimmerDesign(**QUICK), duration_s=0.01).sim
    assert not fpenv.flushes_subnormals()
    sim.advance(3)
    assert not fpenv.flushes_subnormals() and float("5e-324") > 0.0
