"""The stroke pictures of `taichi-rods simulate`: the phases picked from the last period, the head
frame, stroke.png and the --animate animation."""
import json

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from taichi_rods.cli import main
from taichi_rods.swimmer import stroke
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.swimmer.run import SwimmerBatch
from test_swimmer import QUICK


def test_phases_are_evenly_spread_over_the_last_period():
    times = np.arange(0.0, 1.0 + 1e-12, 0.01)  # 100 records a second
    picks = stroke.phase_records(times, 0.4)
    assert len(picks) == stroke.PHASES
    assert times[picks] == pytest.approx(0.6 + 0.05 * np.arange(8))
    assert stroke.phase_records(times[:30], 0.4) is None  # 0.29 s of records: no whole period


def test_the_head_frame_ignores_where_the_swimmer_is_and_how_it_is_turned(rng):
    shape = rng.normal(size=(1, 12, 3)) * 1e-4
    shape[..., 2] = 0.0
    head = slice(0, 4)
    centre = shape[:, 1]
    base = stroke.in_head_frame(shape, head, centre)
    angle, shift = 0.7, np.array([3e-3, -2e-3, 0.0])
    turn = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    moved = shape @ turn.T + shift
    assert stroke.in_head_frame(moved, head, moved[:, 1]) == pytest.approx(base, abs=1e-15)
    assert base[0, 1] == pytest.approx([0.0, 0.0], abs=1e-18)  # the centre is the origin


def test_stroke_table_shapes_lie_behind_the_head():
    d = SwimmerDesign(**QUICK, run_duration_s=0.06)  # a little over one 0.05 s period
    batch = SwimmerBatch(d, threads=1)
    batch.run()
    run = batch.results()[0]
    table = stroke.stroke_table(run)
    assert sorted(table["phase"].unique()) == list(range(stroke.PHASES))
    period = 1.0 / d.muscle_frequency_hz
    assert table["time_s"].min() >= run.times_s[-1] - period - 1e-12
    head = table[table["rod"] == "head"]
    tails = table[table["rod"].str.startswith("tail")]
    assert head["x_m"].abs().max() < 0.05 * d.head_width_m  # the head lies across the body axis
    assert tails["x_m"].max() < 0.5 * d.head_width_m and tails["x_m"].min() < -0.5 * d.tail_length_m
    tips = tails.groupby(["rod", "phase"])["y_m"].last().unstack("phase")
    assert (tips.max(axis=1) - tips.min(axis=1)).min() > 1e-6  # the tips sweep across during a period


def test_simulate_writes_the_stroke_and_with_animate_an_animation(tmp_path):
    design = tmp_path / "quick.toml"
    design.write_text("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
                      "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n"
                      "steady_start_periods = 1.0\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["simulate", str(design), "--duration", "0.1", "--out", str(out), "--animate"])
    assert res.exit_code == 0, res.output
    assert (out / "stroke.png").stat().st_size > 1000
    movies = [p for p in (out / "swimmer.gif", out / "swimmer.mp4") if p.exists()]
    assert len(movies) == 1
    if movies[0].suffix == ".gif":
        with Image.open(movies[0]) as gif:
            assert gif.n_frames > 10
    assert json.loads((out / "summary.json").read_text())["summary"]["simulated_time_s"] == pytest.approx(0.1)
    res = CliRunner().invoke(main, ["simulate", str(design), "--duration", "0.02", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert not (out / "stroke.png").exists() and not movies[0].exists()  # less than a period, no animation asked
