"""`taichi-rods sweep`: the grid specs and their errors, batching, the output files, resume by
content, the bounded search for the best point, Ctrl-C, and the S10 batch reproduced bit for bit."""
import json
import math

import pandas as pd
import pytest
from click.testing import CliRunner

from taichi_rods.swimmer import sweep
from taichi_rods.cli import main
from taichi_rods.errors import InputError
from taichi_rods.swimmer.design import SwimmerDesign, field_named
from taichi_rods.swimmer.run import design_time_step

# a quick swimmer (tests/test_swimmer.py's QUICK): 20 Hz contractions, short 8-element tails, 0.15 s
QUICK_TOML = ("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
              "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n"
              "steady_start_periods = 1.0\nduration_s = 0.15\n")


def strict(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def read_csv(path):
    return pd.read_csv(path)  # pandas >= 3 reads floats back to the bits written


@pytest.fixture
def quick(tmp_path):
    path = tmp_path / "quick.toml"
    path.write_text(QUICK_TOML)
    return path


def test_specs_give_the_loaders_values():
    length = field_named("tail.length_m")
    assert sweep.parse_spec(length, "0.6e-3:2.0e-3:8")[0] == 0.6e-3
    values = sweep.parse_spec(length, "0.6e-3:2.0e-3:8")
    assert len(values) == 8 and values[-1] == 2.0e-3 and all(isinstance(v, float) for v in values)
    assert values[1] == pytest.approx(0.8e-3)
    assert sweep.parse_spec(length, "1e-3") == (1e-3,)
    assert sweep.parse_spec(length, "1e-3:2e-3:1") == (1e-3,)
    assert sweep.parse_spec(length, "1e-3, 2e-3,1e-3") == (1e-3, 2e-3)      # duplicates dropped
    assert sweep.parse_spec(field_named("tail.elements"), "4:10:4") == (4, 6, 8, 10)
    assert sweep.parse_spec(field_named("swimmer.base_motion"), "displacement,leg-tip") == ("displacement", "leg-tip")
    axis = sweep.parse_vary("tail.thickness_m=7.5e-6,10e-6")
    assert axis.column == "tail_thickness_m" and axis.values == (7.5e-6, 10e-6) and axis.continuous
    assert not sweep.parse_vary("tail.elements=8,10").continuous


@pytest.mark.parametrize("vary, words", [
    ("tail.lenght_m=1e-3", ["tail.lenght_m", "unknown field", "length_m"]),
    ("tails.length_m=1e-3", ["[tails]", "unknown section"]),
    ("length_m=1e-3", ["expected SECTION.FIELD"]),
    ("tail.length_m", ["tail.length_m", "START:STOP:N"]),
    ("tail.length_m=1e-3:2e-3:0", ["tail.length_m", "N", "1..100000"]),
    ("tail.length_m=1e-3:2e-3:x", ["tail.length_m", "N"]),
    ("tail.length_m=1e-3:2e-3", ["tail.length_m", "START:STOP:N"]),
    ("tail.length_m=0.5", ["tail.length_m", "got 0.5 m", "0.0001..0.02 m"]),
    ("tail.length_m=1e-3:0.5:3", ["tail.length_m", "0.0001..0.02 m"]),
    ("tail.length_m=abc", ["tail.length_m", "'abc'", "expected a number", "0.0001..0.02 m"]),
    ("tail.length_m=nan", ["tail.length_m", "0.0001..0.02 m"]),
    ("tail.length_m=1e-3,,2e-3", ["tail.length_m", "empty value"]),
    ("tail.elements=8.5", ["tail.elements", "an integer in 4..400"]),
    ("tail.elements=4:9:4", ["tail.elements", "not integers"]),
    ("tail.elements=2", ["tail.elements", "an integer in 4..400"]),
    ("swimmer.model=fast", ["swimmer.model", "'fast'", "'reduced', 'full'"]),
    ("swimmer.model=reduced:full:2", ["swimmer.model", "V1,V2"]),
])
def test_bad_specs_are_one_line_errors(quick, tmp_path, vary, words):
    res = CliRunner().invoke(main, ["sweep", str(quick), "--vary", vary, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --vary"), res.output
    assert all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / "o" / "points").exists()


def test_other_bad_sweep_inputs(quick, tmp_path):
    run = lambda *args: CliRunner().invoke(main, ["sweep", str(quick), *args, "--out", str(tmp_path / "o")])
    res = run("--vary", "tail.length_m=1e-3", "--vary", "tail.length_m=2e-3")
    assert res.exit_code == 2 and "varied twice" in res.output
    res = run("--vary", "tail.length_m=1e-3", "--maximize", "speed")
    assert res.exit_code == 2 and "--maximize" in res.output and "velocity_m_per_s" in res.output
    res = run()
    assert res.exit_code == 2 and "--vary" in res.output
    # each value is fine on its own; the combination is refused before any run, naming the point
    res = run("--vary", "swimmer.model=reduced,full", "--vary", "swimmer.base_motion=displacement")
    assert res.exit_code == 2 and "swimmer.base_motion" in res.output and "swimmer.model = 'full'" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_a_grid_that_changes_element_counts_is_split_into_batches():
    base = SwimmerDesign.from_dict({"tail": {"elements": 8}})
    axes = [sweep.parse_vary("tail.length_m=0.6e-3:1.0e-3:3"), sweep.parse_vary("tail.elements=8,10")]
    points = sweep.grid(base, axes)
    assert [p.values for p in points[:2]] == [{"tail_length_m": 0.6e-3, "tail_elements": 8},
                                               {"tail_length_m": 0.6e-3, "tail_elements": 10}]
    designs = [p.design for p in points]
    assert sweep.split_batches(designs) == [[0, 2, 4], [1, 3, 5]]
    assert sweep.split_batches(designs, max_size=2) == [[0, 2], [4], [1, 3], [5]]
    same = sweep.grid(base, [sweep.parse_vary("tail.thickness_m=8e-6,10e-6"), axes[0]])
    assert sweep.split_batches([p.design for p in same]) == [list(range(6))]
    with pytest.raises(InputError, match="need 2 batches"):
        sweep.run_in_batches(designs, one_batch=True)


def test_step_spread_cuts_a_batch_where_members_time_steps_differ_more_than_it():
    """Tail lengths 0.2 to 2 mm: a member's own stable step grows with L, so a 1.25 spread cuts
    the one shape group into runs whose steps (each member's alone) differ by at most 1.25x, largest first."""
    base = SwimmerDesign.from_dict({"tail": {"elements": 8}})
    designs = [p.design for p in sweep.grid(base, [sweep.parse_vary("tail.length_m=0.2e-3:2e-3:10")])]
    steps = [design_time_step(d) for d in designs]
    assert steps == sorted(steps) and steps[-1] > 1.25 ** 2 * steps[0]  # at least two cuts
    parts = sweep.split_batches(designs, step_spread=1.25)
    assert len(parts) > 1 and sorted(i for p in parts for i in p) == list(range(len(designs)))
    for p in parts:
        assert p == sorted(p) and max(steps[i] for i in p) <= 1.25 * min(steps[i] for i in p)
    assert [max(steps[i] for i in p) for p in parts] == sorted((max(steps[i] for i in p) for p in parts), reverse=True)
    # each cut is needed: the next part's largest step is more than 1.25x the part before's smallest
    for a, b in zip(parts, parts[1:]):
        assert max(steps[i] for i in a) > 1.25 * max(steps[i] for i in b)
    assert sweep.split_batches(designs, step_spread=1e9) == [list(range(len(designs)))]
    fixed = [d.replace(run_dt_s=1e-7) for d in designs]  # a requested step is the member's step
    assert sweep.split_batches(fixed, step_spread=1.25) == [list(range(len(designs)))]
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(InputError, match="step_spread"):
            sweep.split_batches(designs, step_spread=bad)

def test_cost_cuts_are_the_cheapest_consecutive_cuts_and_count_the_lane_kernel():
    """step_spread="cost": against every way of cutting the members, sorted by step, into
    consecutive batches (brute force), the dynamic programme's cuts cost the least batch_cost;
    and batch_cost's lane rule is the Simulator's (a lane group of reduced swimmers runs in lanes,
    one fewer does not)."""
    from itertools import combinations

    from taichi_rods.solver.batch_cost import batch_cost
    from taichi_rods.solver.simulator import Simulator
    from taichi_rods.swimmer.build import build
    from taichi_rods.model.system import Model

    base = SwimmerDesign.from_dict({"tail": {"elements": 6}, "head": {"elements": 2}})
    designs = [p.design for p in sweep.grid(base, [sweep.parse_vary("tail.length_m=0.3e-3:2e-3:11")])]
    steps = [design_time_step(d) for d in designs]
    order = sorted(range(len(designs)), key=lambda i: -steps[i])

    def cost(parts):
        return sum(batch_cost(len(p), max(1.0 / steps[i] for i in p), True) for p in parts)

    brute = math.inf
    for k in range(len(order)):
        for cuts in combinations(range(1, len(order)), k):
            bounds = (0, *cuts, len(order))
            brute = min(brute, cost([order[a:b] for a, b in zip(bounds, bounds[1:])]))
    parts = sweep.split_batches(designs, step_spread="cost")
    assert sorted(i for p in parts for i in p) == list(range(len(designs)))
    assert cost(parts) == pytest.approx(brute, rel=1e-12)
    assert cost(parts) < cost(sweep.split_batches(designs, step_spread=1.25))
    assert all(len(p) <= 3 for p in sweep.split_batches(designs, max_size=3, step_spread="cost"))
    assert batch_cost(16, 1e6, True) == 0.5 * batch_cost(16, 1e6, False)
    from taichi_rods.solver.lanes import MIN_BATCH
    assert batch_cost(MIN_BATCH - 1, 1e6, True) == batch_cost(MIN_BATCH - 1, 1e6, False)
    assert batch_cost(8, 1e6, True) == 0.5 * batch_cost(8, 1e6, False)  # two groups of 4, one per core
    for n, lanes in ((MIN_BATCH, True), (MIN_BATCH - 1, False)):
        model = Model.stack([build(d)[0] for d in designs[:n]])
        assert Simulator(model, 1e-9).uses_lanes == lanes
    with pytest.raises(InputError, match="step_spread"):
        sweep.split_batches(designs, step_spread="cheap")


def test_sweep_step_spread_runs_the_cut_batches_each_at_its_smallest_members_step(quick, tmp_path):
    """--step-spread on the command line: the launches are split_batches' parts, sweep.json lists
    them, and each point ran at the smallest own step of its part; bad values are refused first."""
    out = tmp_path / "out"
    spec = "tail.length_m=0.3e-3:1.2e-3:4"
    res = CliRunner().invoke(main, ["sweep", str(quick), "--vary", spec, "--step-spread", "1.25", "--out", str(out)])
    assert res.exit_code == 0, res.output
    designs = [p.design for p in sweep.grid(SwimmerDesign.from_toml(quick), [sweep.parse_vary(spec)])]
    parts = sweep.split_batches(designs, step_spread=1.25)
    assert len(parts) > 1 and f"ran 4 in {len(parts)} launch(es)" in res.output
    doc = strict((out / "sweep.json").read_text())
    keys = [sweep.point_key(d) for d in designs]
    assert doc["grid"]["step_spread"] == 1.25 and doc["grid"]["batches"] == [[keys[i] for i in p] for p in parts]
    assert "--step-spread" in doc["command"]
    frame = read_csv(out / "sweep.csv")
    steps = [design_time_step(d) for d in designs]
    for part in parts:
        ran = frame["dt_s"].iloc[part]
        assert ran.nunique() == 1 and ran.iloc[0] <= min(steps[i] for i in part)
    assert frame["dt_s"].iloc[parts[0]].iloc[0] > frame["dt_s"].iloc[parts[-1]].iloc[0]
    cost = CliRunner().invoke(main, ["sweep", str(quick), "--vary", spec, "--step-spread", "cost",
                                     "--out", str(tmp_path / "cost")])
    assert cost.exit_code == 0, cost.output
    cost_doc = strict((tmp_path / "cost" / "sweep.json").read_text())
    assert cost_doc["grid"]["step_spread"] == "cost"
    assert cost_doc["grid"]["batches"] == [[keys[i] for i in p] for p in sweep.split_batches(designs, step_spread="cost")]
    for bad in ("0.5", "nan", "inf", "cheap"):
        res = CliRunner().invoke(main, ["sweep", str(quick), "--vary", spec, "--step-spread", bad,
                                        "--out", str(tmp_path / "bad")])
        assert res.exit_code == 2 and "--step-spread" in res.output and ">= 1" in res.output, res.output
        assert not (tmp_path / "bad" / "sweep.csv").exists()


def test_sweep_writes_its_files_and_resumes_without_rerunning(quick, tmp_path):
    out = tmp_path / "out"
    args = ["sweep", str(quick), "--vary", "tail.length_m=0.5e-3:0.9e-3:2", "--vary", "tail.elements=8,10",
            "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert "ran 4 in 2 launch(es)" in res.output
    frame = read_csv(out / "sweep.csv")
    assert list(frame.columns[:7]) == ["tail_length_m", "tail_elements", "sperm_number", "velocity_m_per_s",
                                       "frequency_reynolds_number", "head_lateral_amplitude_m", "status"]
    assert len(frame) == 4 and (frame["status"] == "ok").all() and (frame["velocity_m_per_s"] > 0).all()
    assert frame["tail_length_m"].tolist() == [0.5e-3, 0.5e-3, 0.9e-3, 0.9e-3]
    # the two element counts ran in different launches (different time steps)
    assert frame["dt_s"].iloc[0] != frame["dt_s"].iloc[1]
    doc = strict((out / "sweep.json").read_text())
    assert doc["design"]["tail"]["elements"] == 8 and doc["design"]["muscle"]["frequency_hz"] == 20.0
    assert [a["column"] for a in doc["grid"]["axes"]] == ["tail_length_m", "tail_elements"]
    assert len(doc["grid"]["batches"]) == 2 and doc["provenance"]["python"]
    assert (out / "sweep.png").stat().st_size > 1000
    point = strict(next((out / "points").glob("*.json")).read_text())
    assert point["status"] == "ok" and point["key"] == sweep.point_key(SwimmerDesign.from_dict(point["design"]))

    res = CliRunner().invoke(main, args)   # the same command again: nothing left to run
    assert res.exit_code == 0 and "4 finished already, 0 to run" in res.output and "ran 0" in res.output
    pd.testing.assert_frame_equal(read_csv(out / "sweep.csv"), frame)
    (out / "points" / f"{frame['key'].iloc[3]}.json").unlink()
    res = CliRunner().invoke(main, args)   # one point lost: only that one runs
    assert res.exit_code == 0 and "ran 1 in 1 launch(es)" in res.output, res.output
    again = read_csv(out / "sweep.csv")
    assert again["velocity_m_per_s"].iloc[:3].tolist() == frame["velocity_m_per_s"].iloc[:3].tolist()
    # alone in its launch the longer tail has its own, longer stable time step, so its last digits
    # differ from the batch's: the same designs in the same batch give the same bits
    assert again["status"].iloc[3] == "ok" and again["dt_s"].iloc[3] > frame["dt_s"].iloc[3]


def test_maximize_finds_an_optimum_no_worse_than_the_grid_inside_its_bracket(quick, tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(quick), "--vary", "tail.length_m=0.5e-3:1.1e-3:4",
                                    "--maximize", "velocity_m_per_s", "--out", str(out)])
    assert res.exit_code == 0, res.output
    grid = read_csv(out / "sweep.csv")
    opt = strict((out / "optimum.json").read_text())
    best = grid["velocity_m_per_s"].max()
    assert opt["best_grid_point"]["value"] == best
    assert opt["value"] >= best
    lo, hi = opt["bracket"]["tail_length_m"]["grid"]
    values = sorted(grid["tail_length_m"])
    k = values.index(grid.loc[grid["velocity_m_per_s"].idxmax(), "tail_length_m"])
    assert (lo, hi) == (values[max(k - 1, 0)], values[min(k + 1, len(values) - 1)])
    x = opt["fields"]["tail_length_m"]
    assert lo <= x <= hi
    a, b = opt["bracket"]["tail_length_m"]["samples"]
    assert lo <= a <= x <= b <= hi
    assert opt["design"]["tail"]["length_m"] == x
    evals = opt["evaluations"]
    assert max(e["velocity_m_per_s"] for e in evals) == opt["value"] or opt["value"] == best
    launches = [e["launch"] for e in evals]
    assert len(evals) > 4 and launches.count(launches[0]) == 4   # the first candidates ran in one launch
    # all refinement points are stored too: the same command again runs nothing
    res = CliRunner().invoke(main, ["sweep", str(quick), "--vary", "tail.length_m=0.5e-3:1.1e-3:4",
                                    "--maximize", "velocity_m_per_s", "--out", str(out)])
    assert res.exit_code == 0 and "ran 0 in 0 launch(es)" in res.output, res.output
    assert strict((out / "optimum.json").read_text())["value"] == opt["value"]


def test_ctrl_c_keeps_every_finished_point(quick, tmp_path):
    """A real SIGINT while the second of two launches runs: the first point is kept and written,
    the second is marked not run, exit status 130."""
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "taichi_rods.cli", "sweep", str(quick), "--vary",
                             "run.duration_s=0.2,1000", "--batch-size", "1", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    seen = ""
    while "batch 1/2: done" not in seen:
        line = proc.stdout.readline()
        if not line:
            break
        seen += line
    while "batch 2/2" not in line and line:   # the second launch is running
        line = proc.stdout.readline()
        seen += line
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, seen + rest
    frame = read_csv(out / "sweep.csv")
    assert frame["status"].tolist() == ["ok", "not run"]
    assert len(list((out / "points").glob("*.json"))) == 1
    assert strict((out / "sweep.json").read_text())["interrupted"] is True
    assert "go on with" in rest


def test_sweep_reproduces_the_sperm_collapse_batch_bit_for_bit(tmp_path):
    """The S10 case runs its swimmers as one batch through validation.swimmer_common.run_batch; a
    sweep over the same thicknesses and lengths on the same reference design gives the same
    velocities, to the last bit, when its grid is the same designs in the same order (one launch:
    the batch's time step is its smallest member's). Reduced: 2 thicknesses x 2 lengths, 20 Hz,
    8-element tails, 6 periods."""
    from taichi_rods_validation.sperm_collapse import SPERM_NUMBERS, THICKNESSES_M
    from taichi_rods_validation.swimmer_common import length_for_sperm_number, reference_design, run_batch

    base = reference_design("fast", tail_elements=8, muscle_frequency_hz=20.0, run_records_per_period=10,
                            swimmer_base_motion="displacement")
    thicknesses = THICKNESSES_M[:2]
    lengths = [length_for_sperm_number(base, sp) for sp in SPERM_NUMBERS[3:5]]
    case = [base.replace(tail_thickness_m=h).replace(tail_length_m=length) for h in thicknesses for length in lengths]
    _, runs = run_batch(case, lambda f, text: None)

    design = tmp_path / "reference.toml"
    design.write_text(base.to_toml())
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", str(design), "--vary", "tail.thickness_m=" + ",".join(map(repr, thicknesses)),
                                    "--vary", "tail.length_m=" + ",".join(map(repr, lengths)), "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = strict((out / "sweep.json").read_text())
    assert doc["grid"]["batches"] == [[sweep.point_key(d) for d in case]]   # the condition: one launch, same order
    frame = read_csv(out / "sweep.csv")
    assert frame["velocity_m_per_s"].tolist() == [r.summary["velocity_m_per_s"] for r in runs]
    assert frame["sperm_number"].tolist() == [r.summary["sperm_number"] for r in runs]
    assert all(math.isfinite(v) and v > 0 for v in frame["velocity_m_per_s"])
