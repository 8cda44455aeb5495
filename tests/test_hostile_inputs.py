"""Hostile command lines and design files: each ends in one plain-text line naming the field,
before anything compiles, never in a traceback, markup or silent nonsense."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from taichi_rods.cli import main

HUGE = "1" + "0" * 400
DEEP = "a = " + "[" * 1000 + "]" * 1000


@pytest.mark.parametrize("toml, args, expected", [
    (f"[tail]\nlength_m = {HUGE}\n", [], "tail.length_m: got 1000000"),
    (DEEP, [], "nested too deeply"),
    ("[run]\ndt_s = 5e-324\n", [], "run.dt_s: got 5e-324 s, a subnormal number"),
    ("[run]\ndt_s = 1e-15\n", [], "3.5e+16 steps asked for"),
    ("", ["--duration", "inf"], "--duration: got inf s; allowed range 1e-06..100000.0 s"),
    ("", ["--duration", "nan"], "--duration: got nan s"),
    ("", ["--checkpoint-every", "nan"], "--checkpoint-every: must be finite"),
    ('[swimmer]\nmodel = "[/]"\n', [], "swimmer.model: got '[/]'"),
    ('[swimmer]\nmodel = "[blink red]HELLO"\n', [], "got '[blink red]HELLO'"),
    ("[tails]\nx = 1\n", [], "[tails]: unknown section"),
    ('[swimmer]\nmodel = "' + "x" * 100000 + '"\n', [], "(100002 characters)"),
])
def test_bad_input_is_one_plain_line(tmp_path, toml, args, expected):
    design = tmp_path / "d.toml"
    design.write_text(toml)
    res = CliRunner().invoke(main, ["simulate", str(design), "--out", str(tmp_path / "o"), *args])
    assert res.exit_code == 2, res.output
    lines = res.output.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], res.output
    assert len(lines[0]) < 400
    assert not (tmp_path / "o" / "checkpoint.npz").exists()


def test_an_unwritable_out_is_refused_before_the_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = CliRunner().invoke(main, ["simulate", "--out", str(blocker / "x"), "--duration", "0.01"])
    assert res.exit_code == 2 and res.output.startswith("error: --out") and "steps to t" not in res.output


QUICK = ("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
         "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n")


def test_short_runs_keep_one_record_and_strict_json(tmp_path):
    """Shorter than one record interval (5 ms here): one record at the end, nothing NaN."""
    design = tmp_path / "quick.toml"
    design.write_text(QUICK)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["simulate", str(design), "--duration", "0.002", "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = (out / "summary.json").read_text()
    s = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))["summary"]
    assert s["simulated_time_s"] == pytest.approx(0.002, rel=1e-9) and s["head_lateral_amplitude_m"] is None
    assert len(pd.read_csv(out / "trajectory.csv")) == 1


def test_resume_faults_are_one_line(tmp_path):
    design = tmp_path / "quick.toml"
    design.write_text(QUICK)
    out = tmp_path / "out"
    run = CliRunner()
    assert run.invoke(main, ["simulate", str(design), "--duration", "0.1", "--out", str(out)]).exit_code == 0
    res = run.invoke(main, ["simulate", str(design), "--duration", "0.05", "--out", str(out), "--resume"])
    assert res.exit_code == 2 and "is shorter than the 0.1 s the checkpoint" in res.output
    ck = out / "checkpoint.npz"
    whole = ck.read_bytes()
    for damaged, why in ((whole[:300], "BadZipFile"), (b"garbage\n", "ValueError")):
        ck.write_bytes(damaged)
        res = run.invoke(main, ["simulate", str(design), "--duration", "0.2", "--out", str(out), "--resume"])
        lines = res.output.splitlines()
        assert res.exit_code == 2 and len(lines) == 1 and f"not a readable checkpoint ({why})" in lines[0]
        assert "pickle" not in res.output
    np.savez(ck, key=np.array("x"))
    res = run.invoke(main, ["simulate", str(design), "--duration", "0.2", "--out", str(out), "--resume"])
    assert res.exit_code == 2 and "not a complete checkpoint (no dt_s" in res.output


def test_help_lists_cases_and_stdout_has_no_banner():
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "taichi_rods.cli", "validate", "--help"], capture_output=True,
                         text=True, check=True)
    assert "[Taichi]" not in res.stdout and res.stdout.startswith("Usage:")
    flat = "".join(res.stdout.split())  # help text wraps inside names
    assert all(name in flat for name in ("frequency-response", "muscle-leg-deflection", "single-tail-trajectory"))
    steady = CliRunner().invoke(main, ["drift-correct", "--help"]).output
    assert "--steady T2:T3" in steady
