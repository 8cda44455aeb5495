"""Drift correction (PNAS 2019 SI, Fig. S8) on synthetic tracks with known drift and swimming velocity."""
import json
import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from taichi_rods.tracking.drift_correction import (correct_drift, drift_correct_command, main, parse_window, read_track,
                                          write_outputs)
from taichi_rods.errors import InputError

DT_S = 1 / 30                      # 30 frames/s
T_END_S = 60.0
T_ACT_S = 20.0                     # actuation starts: swimming begins
REST_S = (0.0, 18.0)               # drift only
STEADY_S = (25.0, 60.0)            # steady swimming
DRIFT_M_PER_S = np.array([0.6e-6, -0.4e-6])
SWIM_M_PER_S = 3.0e-6
SWIM_DIR = np.array([math.cos(math.radians(35)), math.sin(math.radians(35))])
START_M = np.array([412e-6, -133e-6])   # tracker axes anywhere in the dish
NOISE_M = 0.05e-6
TOL_M_PER_S = 3e-9                 # ~7x the fitted slopes' standard error (~4.4e-10 m/s over 200 seeds)


def synthetic_track(seed: int = 7) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, T_END_S + DT_S / 2, DT_S)
    swim = np.clip(t - T_ACT_S, 0.0, None)
    xy = START_M + np.outer(t, DRIFT_M_PER_S) + np.outer(swim, SWIM_M_PER_S * SWIM_DIR)
    xy += rng.normal(0.0, NOISE_M, xy.shape)
    return pd.DataFrame({"time_s": t, "x_m": xy[:, 0], "y_m": xy[:, 1]})


def expected_uncorrected_m_per_s() -> float:
    return float(np.linalg.norm(SWIM_M_PER_S * SWIM_DIR + DRIFT_M_PER_S))


def write_plain(path, df, header=("t", "x", "y"), scale=1.0):
    out = pd.DataFrame({header[0]: df.time_s, header[1]: df.x_m / scale, header[2]: df.y_m / scale})
    out.to_csv(path, index=False, float_format="%.10g")
    return path


def write_tracker(path, df, sep="\t", scale=1e-3, name="mass_A"):
    """Tracker-style export: track-name line, t,x,y plus velocity columns, blank cells, one incomplete row."""
    vx = np.gradient(df.x_m.to_numpy(), df.time_s.to_numpy()) / scale
    vy = np.gradient(df.y_m.to_numpy(), df.time_s.to_numpy()) / scale
    lines = [name, sep.join(["t", "x", "y", "v_{x}", "v_{y}", "step"])]
    for i, (t, x, y) in enumerate(zip(df.time_s, df.x_m / scale, df.y_m / scale)):
        v = ("", "") if i == 0 else (f"{vx[i]:.6g}", f"{vy[i]:.6g}")   # Tracker leaves edge velocities blank
        lines.append(sep.join([f"{t:.6f}", f"{x:.10g}", f"{y:.10g}", *v, str(i)]))
    lines.insert(100, sep.join(["3.3", "", "", "", "", "99"]))          # incomplete row: dropped
    lines.append("")
    path.write_text("\n".join(lines))
    return path


def check_result(res):
    assert res.drift_x_m_per_s == pytest.approx(DRIFT_M_PER_S[0], abs=TOL_M_PER_S)
    assert res.drift_y_m_per_s == pytest.approx(DRIFT_M_PER_S[1], abs=TOL_M_PER_S)
    assert res.velocity_cor_m_per_s == pytest.approx(SWIM_M_PER_S, abs=TOL_M_PER_S)
    assert res.velocity_m_per_s == pytest.approx(expected_uncorrected_m_per_s(), abs=TOL_M_PER_S)
    # the drift has a component along the swimming direction: the correction changes the speed by that much
    diff = res.velocity_m_per_s - res.velocity_cor_m_per_s
    assert diff == pytest.approx(expected_uncorrected_m_per_s() - SWIM_M_PER_S, abs=2 * TOL_M_PER_S)
    assert abs(diff) > 50 * TOL_M_PER_S


def test_correct_drift_recovers_known_velocities():
    df = synthetic_track()
    res = correct_drift(df, REST_S, STEADY_S)
    check_result(res)
    d = res.data
    assert list(d.columns) == ["time_s", "x_m", "y_m", "x_cor_m", "y_cor_m", "r_m", "r_cor_m"]
    assert res.t_start_s == REST_S[1] and res.origin == "steady"
    assert res.n_rest == int(((df.time_s >= 0) & (df.time_s <= 18)).sum())
    # origin = first steady sample: r starts at 0 there, and r = hypot(x, y) in the table
    i0 = int(np.argmax(d.time_s >= STEADY_S[0]))
    assert d.r_m[i0] == 0.0 and d.r_cor_m[i0] == 0.0
    np.testing.assert_allclose(d.r_cor_m, np.hypot(d.x_cor_m, d.y_cor_m))
    # corrected rest-window positions are stationary; corrected path points along the swimming direction
    rest = d[d.time_s <= REST_S[1]]
    assert abs(np.polyfit(rest.time_s, rest.x_cor_m, 1)[0]) < TOL_M_PER_S
    late = d.iloc[-1]
    direction = np.array([late.x_cor_m, late.y_cor_m]) / late.r_cor_m
    assert direction @ SWIM_DIR == pytest.approx(1.0, abs=1e-3)
    # the fitted intercept places the line on the data over the steady window
    steady = d[(d.time_s >= STEADY_S[0])]
    fit = res.velocity_cor_intercept_m + res.velocity_cor_m_per_s * steady.time_s
    assert np.abs(fit - steady.r_cor_m).max() < 10 * NOISE_M


def test_origin_track_keeps_tracked_coordinates_and_t_start():
    df = synthetic_track()
    res = correct_drift(df, REST_S, STEADY_S, t_start=T_ACT_S, origin="track")
    d = res.data
    np.testing.assert_allclose(d.x_m, df.x_m)
    np.testing.assert_allclose(d.r_m, np.hypot(df.x_m, df.y_m))
    # x_cor = x - u_x (t - t_start): equal to x at t_start
    i = int(np.argmin(np.abs(d.time_s - T_ACT_S)))
    assert d.x_cor_m[i] == pytest.approx(d.x_m[i], abs=1e-15)
    np.testing.assert_allclose(d.x_cor_m, d.x_m - res.drift_x_m_per_s * (d.time_s - T_ACT_S))
    assert res.drift_x_m_per_s == pytest.approx(DRIFT_M_PER_S[0], abs=TOL_M_PER_S)
    # with origin="steady", t_start does not change the relative corrected trajectory
    a = correct_drift(df, REST_S, STEADY_S).data
    b = correct_drift(df, REST_S, STEADY_S, t_start=T_ACT_S).data
    np.testing.assert_allclose(a.r_cor_m, b.r_cor_m, atol=1e-15)


@pytest.mark.parametrize("header,scale,length_unit", [
    (("t", "x", "y"), 1e-3, "mm"),
    (("time_s", "x_m", "y_m"), 1.0, None),
    (("time", "x_um", "y_um"), 1e-6, None),
    (("time", "x", "y"), 1.0, None),
    (("t (s)", "x (mm)", "y (mm)"), 1e-3, None),
])
def test_plain_csv_layouts(tmp_path, header, scale, length_unit):
    df = synthetic_track()
    track = read_track(write_plain(tmp_path / "track.csv", df, header, scale), length_unit=length_unit)
    assert list(track.columns) == ["time_s", "x_m", "y_m"]
    np.testing.assert_allclose(track.x_m, df.x_m, rtol=1e-8, atol=1e-15)
    check_result(correct_drift(track, REST_S, STEADY_S))


@pytest.mark.parametrize("sep", ["\t", ","])
def test_tracker_export(tmp_path, sep):
    df = synthetic_track()
    path = write_tracker(tmp_path / "tracker.txt", df, sep=sep)
    track = read_track(path, length_unit="mm")
    assert len(track) == len(df) and track.attrs["dropped_rows"] == 1
    np.testing.assert_allclose(track.y_m, df.y_m, rtol=1e-8, atol=1e-15)
    check_result(correct_drift(track, REST_S, STEADY_S))


def test_tracker_decimal_comma(tmp_path):
    df = synthetic_track().iloc[::10]
    path = write_tracker(tmp_path / "tracker.txt", df, sep="\t")
    path.write_text(path.read_text().replace(".", ","))
    track = read_track(path, length_unit="mm")
    np.testing.assert_allclose(track.x_m, df.x_m, rtol=1e-8)


def test_read_errors(tmp_path):
    df = synthetic_track().iloc[:50]
    with pytest.raises(InputError, match=r"lacks the y column.*Accepted column names"):
        write_plain(tmp_path / "a.csv", df, ("t", "x", "z"))
        read_track(tmp_path / "a.csv")
    bad = df.copy()
    bad.loc[10, "time_s"] = bad.loc[9, "time_s"]
    with pytest.raises(InputError, match="not strictly increasing at samples 9 and 10"):
        read_track(write_plain(tmp_path / "b.csv", bad))
    with pytest.raises(InputError, match=r"length_unit 'cm'.*m, mm, um"):
        read_track(write_plain(tmp_path / "c.csv", df), length_unit="cm")
    with pytest.raises(InputError, match=r"x column unit 'px'.*m, mm, um"):
        read_track(write_plain(tmp_path / "d.csv", df, ("t", "x_px", "y_px")))
    with pytest.raises(InputError, match="says 'mm' but length_unit='um'"):
        read_track(write_plain(tmp_path / "e.csv", df, ("t", "x_mm", "y_mm")), length_unit="um")
    (tmp_path / "f.csv").write_text("mass_A,,,mass_B\nt,x,y,t,x,y\n0,1,2,0,1,2\n")
    with pytest.raises(InputError, match="several tracks"):
        read_track(tmp_path / "f.csv")
    with pytest.raises(InputError, match="cannot read track file"):
        read_track(tmp_path / "missing.csv")


@pytest.mark.parametrize("rest,steady,match", [
    ((-5.0, 10.0), STEADY_S, r"rest window -5:10 s is outside the data, which spans 0:60 s"),
    (REST_S, (25.0, 90.0), r"steady window 25:90 s is outside the data"),
    ((10.0, 5.0), STEADY_S, r"rest window 10:5 s must have finite t0 < t1"),
    (REST_S, (30.0, 30.05), r"steady window .* holds 2 sample\(s\); needs at least 3"),
    ((0.0, 30.0), STEADY_S, r"rest window 0:30 s must end at or before the steady window 25:60 s"),
])
def test_window_errors(rest, steady, match):
    with pytest.raises(InputError, match=match):
        correct_drift(synthetic_track(), rest, steady)


def test_origin_error():
    with pytest.raises(InputError, match="origin 'lab'.*steady, track"):
        correct_drift(synthetic_track(), REST_S, STEADY_S, origin="lab")


def test_parse_window():
    assert parse_window("0:12.5") == (0.0, 12.5)
    for bad in ("abc", "1:2:3", "5:1", "1:"):
        with pytest.raises(InputError, match="T0:T1|T0 < T1"):
            parse_window(bad, "rest")


def test_write_outputs(tmp_path):
    res = correct_drift(synthetic_track(), REST_S, STEADY_S)
    paths = write_outputs(res, tmp_path / "out", stem="s8")
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"s8_corrected.csv", "s8_summary.json", "s8_plot.png"}
    table = pd.read_csv(paths["csv"])
    assert list(table.columns) == ["time_s", "x_m", "y_m", "x_cor_m", "y_cor_m", "r_m", "r_cor_m"]
    summary = json.loads(paths["json"].read_text())
    assert summary["velocity"]["corrected"]["um_per_s"] == pytest.approx(SWIM_M_PER_S * 1e6, abs=TOL_M_PER_S * 1e6)
    assert summary["windows"]["rest_s"] == list(REST_S)
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli(tmp_path):
    path = write_tracker(tmp_path / "swimmer.txt", synthetic_track(), sep="\t")
    out = tmp_path / "out"
    result = CliRunner().invoke(drift_correct_command, [str(path), "--rest", "0:18", "--steady", "25:60",
                                                        "--out", str(out), "--length-unit", "mm"])
    assert result.exit_code == 0, result.output
    assert "drift-corrected" in result.output and "uncorrected" in result.output
    assert f"{SWIM_M_PER_S * 1e6:.3g}" in result.output
    for suffix in ("_corrected.csv", "_summary.json", "_plot.png"):
        assert (out / f"swimmer{suffix}").stat().st_size > 0
    summary = json.loads((out / "swimmer_summary.json").read_text())
    assert summary["drift"]["x_um_per_s"] == pytest.approx(DRIFT_M_PER_S[0] * 1e6, abs=TOL_M_PER_S * 1e6)
    assert summary["source"].endswith("swimmer.txt")


def test_cli_bad_input(tmp_path):
    path = write_plain(tmp_path / "track.csv", synthetic_track())
    runner = CliRunner()
    bad = runner.invoke(drift_correct_command, [str(path), "--rest", "zero:ten", "--steady", "25:60"])
    assert bad.exit_code == 2 and "--rest must be T0:T1" in bad.output
    outside = runner.invoke(drift_correct_command, [str(path), "--rest", "0:18", "--steady", "25:99",
                                                    "--out", str(tmp_path / "o")])
    assert outside.exit_code == 2 and "steady window 25:99 s is outside the data" in outside.output
    assert main(path, "0:18", "25:60", tmp_path / "o2", "m") == 0
