"""The swimmer: model building, the closed-form leg against the solver, measurements on
synthetic signals, batches, checkpoints and the simulate command."""
import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from taichi_rods.swimmer import metrics as sm
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.cli import main
from taichi_rods.errors import InputError
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.swimmer.build import build_full, build_reduced, leg_compliance
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.swimmer.run import SwimmerBatch
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Tabulated

# a quick swimmer: 20 Hz contractions, short coarse tails; physics otherwise the paper's
QUICK = dict(muscle_frequency_hz=20.0, muscle_width_constant_1_per_s2=556.0 * (20.0 / 4.2) ** 2,
             tail_elements=8, tail_length_m=0.6e-3, run_records_per_period=10, run_steady_start_periods=1.0)


def test_leg_compliance_matches_the_solver():
    """The reduced model's closed-form leg against a static solve of the same leg rod."""
    d = SwimmerDesign()
    c = leg_compliance(d)
    leg = cantilever_tail(length_m=d.legs_length_m, width_m=d.legs_width_m, thickness_m=d.legs_thickness_m,
                          n_elements=24, youngs_modulus_pa=d.material_pdms_youngs_modulus_pa,
                          density_kg_m3=d.material_pdms_density_kg_m3, normal=(0.0, 1.0, 0.0))
    load = 1e-7  # 0.27 um: linear
    s = System()
    i = s.add_rod(leg)
    s.clamp(i, 0)
    s.add_point_force(i, -1, (0.0, 1.0, 0.0), Tabulated(0.0, 1.0, (load, load)))
    s.set_damping(2e4)
    model = Model.stack(s)
    rec = Simulator(model, 0.9 * stable_dt(model)).run(duration_s=2e-3, record_every=2000, record_directors=True)
    tip = rec.positions_m[0, -1, -1, 1]
    slope = rec.directors[0, -1, -1, 2, 1]  # tangent's y component of the last element
    assert tip == pytest.approx(load * c.deflection_m_per_n, rel=0.01)
    # the last element's tangent is the slope half an element before the tip: correct for it
    l0 = leg.rest_lengths[-1]
    x = d.legs_length_m - 0.5 * l0
    expected_slope = load * x * (2 * d.legs_length_m - x) * c.rotation_rad_per_n / d.legs_length_m**2
    assert slope == pytest.approx(expected_slope, rel=0.02)


def test_reduced_model_starts_in_the_mean_load_shape():
    d = SwimmerDesign()
    s, lay = build_reduced(d)
    c = leg_compliance(d)
    # the mean load: rest tension plus the mean of the S6 pulses, F_peak sqrt(pi / C) f
    load = d.muscle_rest_force_n + d.muscle_peak_force_n * np.sqrt(np.pi / d.muscle_width_constant_1_per_s2) \
        * d.muscle_frequency_hz
    tail = s.rods[lay.tails[0]]
    base = tail.positions[0] + 0.5 * tail.rest_lengths[0] * tail.directors[0, 2]
    assert base[0] == pytest.approx(d.legs_length_m)
    assert base[1] == pytest.approx(0.5 * d.head_width_m - c.deflection_m_per_n * load)
    turn = np.arctan2(-tail.directors[0, 2, 1], tail.directors[0, 2, 0])
    assert turn == pytest.approx(c.rotation_rad_per_n * load)
    # the head carries head + legs + muscle
    full, flay = build_full(d)
    assert s.rods[lay.head].element_mass_kg.sum() == pytest.approx(
        sum(r.element_mass_kg.sum() for r in full.rods if not r.name.startswith("tail")), rel=0.01)
    assert len(flay.muscles) == d.muscle_rods and len(flay.legs) == 2
    single, slay = build_reduced(d.replace(swimmer_tail_count=1))
    assert len(slay.tails) == 1


def test_velocity_fit_ignores_the_wobble_within_a_period():
    period = 0.25
    t = np.arange(1, 801) * period / 40
    head = np.zeros((t.size, 3))
    head[:, 0] = -2e-6 * t + 3e-7 * np.sin(2 * np.pi * t / period) ** 3
    head[:, 1] = 1e-7 * np.sin(4 * np.pi * t / period)
    v = sm.swimming_velocity(t, head, period, 2 * period)
    assert v["velocity_m_per_s"] == pytest.approx(2e-6, rel=1e-9)
    assert v["forward_velocity_m_per_s"] == pytest.approx(2e-6, rel=1e-9)
    assert sm.head_lateral_amplitude(t, head, period, 2 * period) == pytest.approx(1e-7, rel=0.02)
    with pytest.raises(ValueError, match="run.duration_s"):
        sm.swimming_velocity(t[:100], head[:100], period, 2 * period)


def test_active_deflection_is_peak_above_rest():
    period = 0.25
    t = np.arange(0, 1000) * period / 100
    dfl = 40e-6 + 20e-6 * np.exp(-556 * ((t % period) - 0.5 * period) ** 2)
    a = sm.active_deflection(t, dfl, period, period)
    # the trough still holds the Gaussian's tail, exp(-556 (T/2)^2) = 1.7e-4 of the peak
    trough = 20e-6 * np.exp(-556 * (0.5 * period) ** 2)
    assert a["peak_active_deflection_m"] == pytest.approx(20e-6 - trough, rel=1e-9)
    assert a["rest_deflection_m"] == pytest.approx(40e-6, rel=1e-3)


def test_batch_refuses_a_time_step_above_the_estimate():
    with pytest.raises(InputError, match="run.dt_s: .* exceeds the stable time step estimate"):
        SwimmerBatch(SwimmerDesign(run_dt_s=1e-4))


def test_batch_refuses_designs_of_different_shape():
    with pytest.raises(InputError, match="tail_elements"):
        SwimmerBatch([SwimmerDesign(), SwimmerDesign(tail_elements=30)])
    with pytest.raises(InputError, match="muscle_frequency_hz"):
        SwimmerBatch([SwimmerDesign(), SwimmerDesign(muscle_frequency_hz=3.0)])


def test_checkpoint_resume_gives_the_same_run(tmp_path):
    d = SwimmerDesign(**QUICK, run_duration_s=0.2)
    whole = SwimmerBatch(d)
    whole.run()
    first = SwimmerBatch(d, duration_s=0.1)
    first.run(checkpoint=tmp_path / "ck.npz")
    rest = SwimmerBatch(d)
    rest.load_checkpoint(tmp_path / "ck.npz")
    assert rest.steps_done == first.steps_done
    rest.run()
    np.testing.assert_allclose(rest.sim.state.x, whole.sim.state.x, rtol=0, atol=1e-15)
    a, b = whole.results()[0], rest.results()[0]
    np.testing.assert_allclose(a.times_s, b.times_s, rtol=1e-12)
    np.testing.assert_allclose(a.head_m, b.head_m, rtol=0, atol=1e-15)
    other = SwimmerBatch(d.replace(tail_length_m=0.7e-3))
    with pytest.raises(InputError, match="different designs"):
        other.load_checkpoint(tmp_path / "ck.npz")


def test_simulate_command_writes_its_files_and_resumes(tmp_path):
    design = tmp_path / "quick.toml"
    design.write_text("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
                      "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n"
                      "steady_start_periods = 1.0\n")
    runner = CliRunner()
    out = tmp_path / "out"
    res = runner.invoke(main, ["simulate", str(design), "--duration", "0.1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["simulate", str(design), "--duration", "0.25", "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "summary.json").read_text())
    s = doc["summary"]
    for key in ("velocity_m_per_s", "sperm_number", "frequency_reynolds_number", "leg_deflection_amplitude_m",
                "wall_time_s", "head_lateral_amplitude_m"):
        assert s[key] is not None
    assert s["velocity_m_per_s"] > 0
    assert s["simulated_time_s"] == pytest.approx(0.25, rel=1e-6)
    table = pd.read_csv(out / "trajectory.csv")
    assert {"time_s", "head_x_m", "head_y_m", "tail0_tip_x_m", "tail1_tip_y_m"} <= set(table.columns)
    assert table["time_s"].iloc[-1] == pytest.approx(0.25, rel=1e-6)
    assert np.all(np.diff(table["time_s"]) > 0)
    assert (out / "trajectory.png").stat().st_size > 1000
    assert doc["design"]["muscle"]["frequency_hz"] == 20.0


def test_simulate_command_names_a_bad_field(tmp_path):
    design = tmp_path / "bad.toml"
    design.write_text("[tail]\nlenght_m = 1e-3\n")
    res = CliRunner().invoke(main, ["simulate", str(design), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "tail.lenght_m" in res.output and "length_m" in res.output
    design.write_text("[tail]\nlength_m = 1.0\n")
    res = CliRunner().invoke(main, ["simulate", str(design), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "tail.length_m" in res.output and "0.0001..0.02" in res.output


def test_simulate_interrupted_by_ctrl_c_keeps_what_it_computed(tmp_path):
    """A real SIGINT to a running `taichi-rods simulate`: it stops at the end of a chunk, writes
    the trajectory and summary so far (marked interrupted), a checkpoint, and exits 130."""
    import os
    import signal
    import subprocess
    import sys
    import time

    design = tmp_path / "quick.toml"
    design.write_text("[muscle]\nfrequency_hz = 20.0\nwidth_constant_1_per_s2 = 12607.0\n"
                      "[tail]\nelements = 8\nlength_m = 0.6e-3\n[run]\nrecords_per_period = 10\n")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "taichi_rods.cli", "simulate", str(design), "--duration", "1000",
                             "--checkpoint-every", "0.5", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    seen = ""
    deadline = time.time() + 120
    while "steps to t" not in seen and time.time() < deadline:  # the run has been set up
        line = proc.stdout.readline()
        if not line:
            break
        seen += line
    # compiled and simulating: the first checkpoint is written after 0.5 s of the run (however slow
    # the machine is to compile), then a little more is simulated
    while not (out / "checkpoint.npz").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, seen + rest
    doc = json.loads((out / "summary.json").read_text())
    assert doc["summary"]["interrupted"] is True
    assert 0 < doc["summary"]["simulated_time_s"] < 1000
    table = pd.read_csv(out / "trajectory.csv")
    assert len(table) > 10
    assert table["time_s"].iloc[-1] == pytest.approx(doc["summary"]["simulated_time_s"], rel=1e-6)
    assert (out / "checkpoint.npz").exists()
    assert "--resume" in rest


@pytest.mark.parametrize("waveform", ["sine", "triangle"])
def test_displacement_drive_moves_each_tail_base_across_its_tail_relative_to_the_head(waveform):
    """base_motion "displacement": the held element of each tail follows drive_amplitude_m times the
    unit waveform across the tail, relative to the head, mirrored between the tails, not turned."""
    from taichi_rods.model.waveforms import Sine, Triangle

    d = SwimmerDesign(**QUICK, swimmer_base_motion="displacement", swimmer_drive_waveform=waveform,
                      tail_opening_angle_deg=10.0)
    s, lay = build_reduced(d)
    assert not lay.legs and not lay.muscles and len(lay.tails) == 2
    tails = [s.rods[t] for t in lay.tails]
    for tail, side in zip(tails, lay.sides):
        base = tail.positions[0] + 0.5 * tail.rest_lengths[0] * tail.directors[0, 2]
        assert base[:2] == pytest.approx([d.legs_length_m, side * 0.5 * d.head_width_m], abs=1e-12)
        assert np.arctan2(side * tail.directors[0, 2, 1], tail.directors[0, 2, 0]) == pytest.approx(np.radians(10.0))
    model = Model.stack(s)
    period = 1.0 / d.muscle_frequency_hz
    rec = Simulator(model, 0.9 * stable_dt(model)).run(duration_s=period, record_every=200, record_directors=True)
    shape = (Sine if waveform == "sine" else Triangle)(amplitude=d.swimmer_drive_amplitude_m,
                                                       frequency_hz=d.muscle_frequency_hz)
    wanted = shape(rec.times_s)
    head = model.rod_nodes("head")
    x = rec.positions_m[0]
    across_head = x[:, head.stop - 1, :2] - x[:, head.start, :2]
    across_head /= np.linalg.norm(across_head, axis=1, keepdims=True)
    heading = np.arctan2(across_head[:, 1], across_head[:, 0])  # the head's own turn (small)
    for tail_index, side in zip(lay.tails, lay.sides):
        nodes = model.rod_nodes(model.rod_names[tail_index])
        centre = 0.5 * (x[:, nodes.start] + x[:, nodes.start + 1])[:, :2]
        end = head.stop - 1 if side > 0 else head.start
        rel = centre - x[:, end, :2]
        a = np.radians(10.0)
        inward = np.array([np.sin(a), -side * np.cos(a)])
        cos, sin = np.cos(heading - np.pi / 2), np.sin(heading - np.pi / 2)
        rel_body = np.stack([cos * rel[:, 0] + sin * rel[:, 1], -sin * rel[:, 0] + cos * rel[:, 1]], axis=1)
        moved = (rel_body - rel_body[0]) @ inward
        assert np.max(np.abs(moved - (wanted - wanted[0]))) < 0.02 * d.swimmer_drive_amplitude_m
        # the held element keeps its angle to the head
        first_element = nodes.start - tail_index  # each rod before it has one node more than elements
        t = rec.directors[0, :, first_element, 2, :2]
        relative = np.unwrap(np.arctan2(t[:, 1], t[:, 0]) - heading)
        assert np.max(np.abs(relative - relative[0])) < 1e-3


def test_displacement_drive_fields_are_validated():
    with pytest.raises(InputError, match=r"swimmer\.drive_amplitude_m: got -1e-06 m; allowed range 0\.0\.\.0\.001"):
        SwimmerDesign(swimmer_drive_amplitude_m=-1e-6)
    with pytest.raises(InputError, match=r"swimmer\.drive_waveform: got 'square'; allowed: 'sine', 'triangle'"):
        SwimmerDesign(swimmer_drive_waveform="square")
    with pytest.raises(InputError, match=r"swimmer\.base_motion: 'displacement' drives the reduced model"):
        SwimmerDesign(swimmer_model="full", swimmer_base_motion="displacement")


def test_tail_drag_leaves_out_the_half_of_the_held_element_behind_the_base():
    """cantilever_tail's held element straddles the base; only its outer half is in the fluid, so
    its S8 drag is halved (otherwise the free swimmer carries O(l0) extra drag at the base)."""
    from taichi_rods.model.layouts import ELEMENT

    for d in (SwimmerDesign(**QUICK), SwimmerDesign(**QUICK, swimmer_base_motion="displacement"),
              SwimmerDesign(**QUICK, swimmer_model="full", legs_elements=4, muscle_elements=8)):
        s, lay = build_full(d) if d.swimmer_model == "full" else build_reduced(d)
        model = Model.stack(s)
        for t in lay.tails:
            zeta = model.element_params[0, model.rod_elements(t), ELEMENT.zeta]
            assert zeta.size == d.tail_elements
            assert zeta[0] == pytest.approx(0.5 * zeta[1], rel=1e-15)
            assert np.all(zeta[1:] == zeta[1])
        assert np.all(model.element_params[0, model.rod_elements(lay.head), ELEMENT.zeta] == 0.0)
