"""Drift correction of tracked swimmer positions (Aydin et al., PNAS 2019, SI "Correction of swimmer
position for drift", Fig. S8).

The swimmer drifts slowly in the dish. The drift velocity (u_x, u_y) is the slope of linear fits of
x(t) and y(t) over the rest period (before actuation). Corrected positions are

    x_cor(t) = x(t) - u_x (t - t_start),   y_cor(t) = y(t) - u_y (t - t_start),

net positions r(t) = sqrt(x^2 + y^2) and r_cor(t) = sqrt(x_cor^2 + y_cor^2), and the swimming
velocity is the slope of a linear fit of r (or r_cor) against t over the steady-state window.

Usage: ``read_track`` -> ``correct_drift`` -> ``write_outputs``; ``main`` and ``drift_correct_command``
(the ``taichi-rods drift-correct`` command) do all three.
"""
from __future__ import annotations

import csv
import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np
import pandas as pd

from taichi_rods.io import strict_json
from taichi_rods.io.atomic import Staged
from taichi_rods.errors import InputError

LENGTH_UNITS_M: dict[str, float] = {"m": 1.0, "mm": 1e-3, "um": 1e-6}
TIME_UNITS_S: dict[str, float] = {"s": 1.0, "ms": 1e-3}
ORIGINS = ("steady", "track")
MIN_WINDOW_SAMPLES = 3
_HEADER_SCAN_LINES = 50
_DELIMITERS = ("\t", ",", ";")
_DECIMAL_COMMA = re.compile(r"\s*-?\d+,\d*(?:[eE][-+]?\d+)?\s*")

# "t", "time", "time_s", "t (ms)", "x", "x_mm", "x [um]", "X_µm", ... Units outside the allowed sets
# (cm, px, min, ...) still match so that the error can name them; other suffixes (x_err) do not.
_LEN_UNITS_RX = r"m|mm|um|µm|μm|cm|nm|px|pixels?"
_TIME_UNITS_RX = r"s|ms|us|min|h"


def _name_rx(names: str, units: str) -> re.Pattern:
    return re.compile(rf"^(?:{names})(?:_(?P<u1>{units})|\s*[\(\[]\s*(?P<u2>{units})\s*[\)\]])?$")


_COLUMN_RES = (("time", _name_rx("time|t", _TIME_UNITS_RX)), ("x", _name_rx("x", _LEN_UNITS_RX)),
               ("y", _name_rx("y", _LEN_UNITS_RX)))
_CORRECTED_RES = (("x", _name_rx("x_cor", _LEN_UNITS_RX)), ("y", _name_rx("y_cor", _LEN_UNITS_RX)))
_ACCEPTED_NAMES = ("time: t | time, optionally suffixed _s or _ms (e.g. time_s, t (s)); "
                   "position: x, y, optionally suffixed _m, _mm or _um (e.g. x_m, y_um)")


def _norm_unit(unit: str) -> str:
    return unit.replace("µ", "u").replace("μ", "u")


def _check_length_unit(length_unit: str | None) -> str | None:
    if length_unit is None:
        return None
    unit = _norm_unit(str(length_unit).strip().lower())
    if unit not in LENGTH_UNITS_M:
        raise InputError(f"length_unit {length_unit!r} is not allowed; use one of {', '.join(LENGTH_UNITS_M)}")
    return unit


# ----------------------------------------------------------------------------------------------- reading


def _cells(line: str, delim: str) -> list[str]:
    """Cells of one line: csv-split on a one-character delimiter, or split on whitespace."""
    if delim == "whitespace":
        return line.split()
    return next(csv.reader([line], delimiter=delim), [])


def _match_header(cells: list[str]) -> tuple[dict[str, tuple[int, str | None]], list[str]]:
    """({key: (column index, unit suffix)}, missing keys) for a candidate header row."""
    names = [c.strip().strip("'").strip().lower() for c in cells]
    found: dict[str, list[tuple[int, str | None]]] = {key: [] for key, _ in _COLUMN_RES}
    for i, name in enumerate(names):
        for key, rx in _COLUMN_RES:
            m = rx.match(name)
            if m:
                unit = m.group("u1") or m.group("u2")
                found[key].append((i, _norm_unit(unit) if unit else None))
    missing = [key for key, hits in found.items() if not hits]
    if not missing:
        for key, hits in found.items():
            if len(hits) > 1:
                raise InputError(f"header has {len(hits)} {key} columns ({', '.join(names[i] for i, _ in hits)}); "
                                 "the file holds several tracks or duplicate columns: export one track")
    return {key: hits[0] for key, hits in found.items() if hits}, missing


def _find_header(lines: list[str]) -> tuple[int, str, dict[str, tuple[int, str | None]]]:
    """(line index, delimiter, columns) of the first line naming time, x and y columns."""
    best: tuple[int, int, list[str]] | None = None  # (columns found, line index, missing)
    for n, line in enumerate(lines[:_HEADER_SCAN_LINES]):
        if not line.strip():
            continue
        for delim in (*[d for d in _DELIMITERS if d in line], "whitespace"):
            cols, missing = _match_header(_cells(line, delim))
            if not missing:
                return n, delim, cols
            if cols and (best is None or len(cols) > best[0]):
                best = (len(cols), n, missing)
    hint = ""
    if best is not None:
        hint = f"; line {best[1] + 1} ({lines[best[1]].strip()[:60]!r}) lacks the {', '.join(best[2])} column(s)"
    raise InputError(f"no header line with time, x and y columns in the first {_HEADER_SCAN_LINES} lines{hint}. "
                     f"Accepted column names: {_ACCEPTED_NAMES}")


def _unit_factor(key: str, unit: str | None, length_unit: str | None) -> float:
    if key == "time":
        unit = unit or "s"
        if unit not in TIME_UNITS_S:
            raise InputError(f"time column unit {unit!r} is not allowed; use one of {', '.join(TIME_UNITS_S)}")
        return TIME_UNITS_S[unit]
    if unit is None:
        return LENGTH_UNITS_M[length_unit or "m"]
    if unit not in LENGTH_UNITS_M:
        raise InputError(f"{key} column unit {unit!r} is not allowed; use one of {', '.join(LENGTH_UNITS_M)}")
    if length_unit is not None and length_unit != unit:
        raise InputError(f"{key} column says {unit!r} but length_unit={length_unit!r}; "
                         "drop length_unit or make them agree")
    return LENGTH_UNITS_M[unit]


def _corrected_columns(cells: list[str]) -> dict[str, tuple[int, str | None]]:
    """The x_cor, y_cor columns of drift-correct's output, if the header has both."""
    names = [c.strip().strip("'").strip().lower() for c in cells]
    found = {}
    for key, rx in _CORRECTED_RES:
        hits = [(i, m.group("u1") or m.group("u2")) for i, n in enumerate(names) if (m := rx.match(n))]
        if len(hits) == 1:
            found[key] = (hits[0][0], _norm_unit(hits[0][1]) if hits[0][1] else None)
    return found if len(found) == 2 else {}


def _check_strict(table: dict[str, list[str]], header: list[str], cols: dict, n_header: int, what: str) -> None:
    """A fit's track: every length column carries its unit, and no cell of t, x, y is blank or not
    a finite number (the line is named)."""
    for key in ("x", "y"):
        if cols[key][1] is None:
            name = header[cols[key][0]].strip()
            raise InputError(f"{what}: column {name!r} gives lengths without a unit; name it {name}_m, "
                             f"{name}_mm or {name}_um")
    for key, cells in table.items():
        for k, cell in enumerate(cells):
            try:
                ok = math.isfinite(float(cell))
            except ValueError:
                ok = False
            if not ok:
                name = header[cols[key][0]].strip()
                raise InputError(f"{what}: column {name!r} has {cell!r} (not a finite number) on data row {k + 1} "
                                 f"(line {n_header + 2 + k}); a fit needs every sample complete")


def read_track(path: str | os.PathLike, length_unit: str | None = None, *, strict: bool = False) -> pd.DataFrame:
    """Read a tracked trajectory into a DataFrame with columns time_s, x_m, y_m (SI).

    Accepted layouts: a plain CSV whose header names t|time and x, y columns (``t,x,y``,
    ``time_s,x_m,y_m``, ``time,x_um,y_um``, ``t (s),x (mm),...``), or a Tracker
    (physlets.org/tracker) CSV/TXT export: track-name line (``mass_A``), then ``t,x,y[,v_x,...]``,
    tab- or comma-separated. Lines above the header are skipped, the delimiter (tab, comma,
    semicolon, whitespace) is detected, other columns are ignored, a decimal comma is accepted with
    tab/semicolon delimiters, and rows with a blank or non-numeric t, x or y are dropped (count in
    ``df.attrs["dropped_rows"]``). Lengths: the column suffix (_m, _mm, _um) if any, else
    ``length_unit`` (m, mm or um; default m). Time: seconds, or ms with a _ms suffix.

    strict (what a fit reads): the drift-corrected x_cor, y_cor columns are taken where the file
    has them (drift-correct's output), length columns must name their unit, and a blank, NaN or
    non-numeric cell is an error naming its column and line rather than a dropped row.
    """
    length_unit = _check_length_unit(length_unit)
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read track file {path}: {exc.strerror or exc}") from exc
    lines = text.splitlines()
    n_header, delim, cols = _find_header(lines)
    rows = [_cells(line, delim) for line in lines[n_header + 1:] if line.strip()]
    if strict:
        cols.update(_corrected_columns(_cells(lines[n_header], delim)))
    table = {key: [row[idx].strip() if idx < len(row) else "" for row in rows] for key, (idx, _) in cols.items()}
    # Tracker in a decimal-comma locale writes "1,25" with tab or semicolon delimiters.
    decimal_comma = delim != "," and any(_DECIMAL_COMMA.fullmatch(c) for col in table.values() for c in col)
    if strict:
        _check_strict({k: ([c.replace(",", ".") for c in v] if decimal_comma else v) for k, v in table.items()},
                      _cells(lines[n_header], delim), cols, n_header, f"track file {path}")
    out = {}
    for key, name in (("time", "time_s"), ("x", "x_m"), ("y", "y_m")):
        cells = pd.Series(table[key], dtype=object)
        if decimal_comma:
            cells = cells.str.replace(",", ".", regex=False)
        values = pd.to_numeric(cells, errors="coerce").astype(float)
        out[name] = values * _unit_factor(key, cols[key][1], length_unit)
    df = pd.DataFrame(out, columns=["time_s", "x_m", "y_m"])
    complete = np.isfinite(df.to_numpy(dtype=float)).all(axis=1)
    dropped = int((~complete).sum())
    df = df[complete].reset_index(drop=True)
    _check_track(df, f"track file {path}")
    df.attrs["dropped_rows"] = dropped
    df.attrs["source"] = str(path)
    return df


def _check_track(df: pd.DataFrame, what: str = "track") -> None:
    missing = [c for c in ("time_s", "x_m", "y_m") if c not in df.columns]
    if missing:
        raise InputError(f"{what} lacks column(s) {', '.join(missing)}; needs time_s, x_m, y_m")
    values = df[["time_s", "x_m", "y_m"]].to_numpy(dtype=float)
    if len(values) < 2 * MIN_WINDOW_SAMPLES:
        raise InputError(f"{what} has {len(values)} complete sample(s); needs at least {2 * MIN_WINDOW_SAMPLES}")
    if not np.isfinite(values).all():
        raise InputError(f"{what} has non-finite time_s, x_m or y_m values")
    dt = np.diff(values[:, 0])
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        how = "repeats" if dt[i] == 0 else "goes back"
        raise InputError(f"{what}: time is not strictly increasing at samples {i} and {i + 1} ({how}: "
                         f"t = {values[i, 0]:g} s, then {values[i + 1, 0]:g} s)")


# ------------------------------------------------------------------------------------------- correction


@dataclass
class DriftResult:
    """Drift velocity, corrected trajectory and swimming velocities (SI units).

    ``data`` columns: time_s, x_m, y_m (original), x_cor_m, y_cor_m (drift-corrected), r_m, r_cor_m
    (net positions sqrt(x^2 + y^2)); x, y and r are relative to ``origin_xy_m`` (``origin_cor_xy_m``
    for the corrected ones). Velocity intercepts are those of r = intercept + velocity * t, t in s.
    """

    drift_x_m_per_s: float
    drift_y_m_per_s: float
    velocity_m_per_s: float
    velocity_intercept_m: float
    velocity_cor_m_per_s: float
    velocity_cor_intercept_m: float
    rest_s: tuple[float, float]
    steady_s: tuple[float, float]
    t_start_s: float
    n_rest: int
    n_steady: int
    origin: str
    origin_xy_m: tuple[float, float]
    origin_cor_xy_m: tuple[float, float]
    data: pd.DataFrame = field(repr=False)
    source: str | None = None

    @property
    def drift_speed_m_per_s(self) -> float:
        return math.hypot(self.drift_x_m_per_s, self.drift_y_m_per_s)

    def summary(self) -> dict:
        """JSON-ready summary: velocities in m/s and um/s, drift, windows, origin."""
        um = 1e6

        def vel(v: float, b: float) -> dict:
            return {"m_per_s": v, "um_per_s": v * um, "intercept_m": b}

        return {
            "source": self.source,
            "method": "Aydin et al. PNAS 2019 SI, correction of swimmer position for drift",
            "drift": {"x_m_per_s": self.drift_x_m_per_s, "y_m_per_s": self.drift_y_m_per_s,
                      "x_um_per_s": self.drift_x_m_per_s * um, "y_um_per_s": self.drift_y_m_per_s * um,
                      "speed_m_per_s": self.drift_speed_m_per_s, "speed_um_per_s": self.drift_speed_m_per_s * um},
            "velocity": {"uncorrected": vel(self.velocity_m_per_s, self.velocity_intercept_m),
                         "corrected": vel(self.velocity_cor_m_per_s, self.velocity_cor_intercept_m),
                         "uncorrected_minus_corrected_um_per_s":
                             (self.velocity_m_per_s - self.velocity_cor_m_per_s) * um},
            "windows": {"rest_s": list(self.rest_s), "steady_s": list(self.steady_s), "t_start_s": self.t_start_s,
                        "n_rest": self.n_rest, "n_steady": self.n_steady},
            "origin": {"mode": self.origin, "xy_m": list(self.origin_xy_m), "cor_xy_m": list(self.origin_cor_xy_m)},
            "n_samples": int(len(self.data)),
        }


def _window(name: str, win, t: np.ndarray) -> tuple[tuple[float, float], np.ndarray]:
    try:
        a, b = (float(v) for v in win)
    except (TypeError, ValueError):
        raise InputError(f"{name} window must be two times (t0, t1) in s; got {win!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
        raise InputError(f"{name} window {a:g}:{b:g} s must have finite t0 < t1")
    tol = 0.5 * float(np.median(np.diff(t)))
    if a < t[0] - tol or b > t[-1] + tol:
        raise InputError(f"{name} window {a:g}:{b:g} s is outside the data, which spans {t[0]:g}:{t[-1]:g} s")
    mask = (t >= a) & (t <= b)
    if mask.sum() < MIN_WINDOW_SAMPLES:
        raise InputError(f"{name} window {a:g}:{b:g} s holds {int(mask.sum())} sample(s); "
                         f"needs at least {MIN_WINDOW_SAMPLES}")
    return (a, b), mask


def _fit(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line y = intercept + slope * t."""
    slope, intercept = np.polyfit(t, y, 1)
    return float(slope), float(intercept)


def correct_drift(track: pd.DataFrame, rest: tuple[float, float], steady: tuple[float, float],
                  t_start: float | None = None, origin: str = "steady") -> DriftResult:
    """Drift-correct a track (columns time_s, x_m, y_m) and fit the swimming velocity.

    rest: (t0, t1) s, the rest period before actuation, fitted for the drift velocity.
    steady: (t2, t3) s, the steady swimming window, fitted for the velocity; must start at or after t1.
    t_start: time actuation starts, where x_cor = x (default: t1, the end of the rest window).
    origin: "steady" (default) measures x, y and r from the first sample of the steady window, the
        original and the corrected trajectory each from their own position there; then r - r(t2) is
        the distance swum and the slope of r(t) is the swimming speed for any straight path, wherever
        the tracker put its axes (and the result does not depend on t_start). "track" keeps the
        tracked coordinates, as the paper's r = sqrt(x^2 + y^2); its slope is the speed only if the
        tracked origin lies on the line of travel, and x_cor, r_cor depend on t_start.
    """
    _check_track(track)
    if origin not in ORIGINS:
        raise InputError(f"origin {origin!r} is not allowed; use one of {', '.join(ORIGINS)}")
    t = track["time_s"].to_numpy(dtype=float)
    x = track["x_m"].to_numpy(dtype=float)
    y = track["y_m"].to_numpy(dtype=float)
    rest_w, rest_m = _window("rest", rest, t)
    steady_w, steady_m = _window("steady", steady, t)
    if rest_w[1] > steady_w[0]:
        raise InputError(f"rest window {rest_w[0]:g}:{rest_w[1]:g} s must end at or before the steady window "
                         f"{steady_w[0]:g}:{steady_w[1]:g} s starts (rest is the period before actuation)")
    if t_start is None:
        t_start = rest_w[1]
    t_start = float(t_start)
    if not math.isfinite(t_start):
        raise InputError(f"t_start must be a finite time in s; got {t_start!r}")

    ux, _ = _fit(t[rest_m], x[rest_m])
    uy, _ = _fit(t[rest_m], y[rest_m])
    x_cor = x - ux * (t - t_start)
    y_cor = y - uy * (t - t_start)

    if origin == "steady":
        i0 = int(np.argmax(steady_m))
        o, o_cor = (float(x[i0]), float(y[i0])), (float(x_cor[i0]), float(y_cor[i0]))
    else:
        o = o_cor = (0.0, 0.0)
    xr, yr = x - o[0], y - o[1]
    xc, yc = x_cor - o_cor[0], y_cor - o_cor[1]
    r, r_cor = np.hypot(xr, yr), np.hypot(xc, yc)
    v, b = _fit(t[steady_m], r[steady_m])
    v_cor, b_cor = _fit(t[steady_m], r_cor[steady_m])

    data = pd.DataFrame({"time_s": t, "x_m": xr, "y_m": yr, "x_cor_m": xc, "y_cor_m": yc,
                         "r_m": r, "r_cor_m": r_cor})
    return DriftResult(drift_x_m_per_s=ux, drift_y_m_per_s=uy, velocity_m_per_s=v, velocity_intercept_m=b,
                       velocity_cor_m_per_s=v_cor, velocity_cor_intercept_m=b_cor, rest_s=rest_w,
                       steady_s=steady_w, t_start_s=t_start, n_rest=int(rest_m.sum()),
                       n_steady=int(steady_m.sum()), origin=origin, origin_xy_m=o, origin_cor_xy_m=o_cor,
                       data=data, source=track.attrs.get("source"))


# ---------------------------------------------------------------------------------------------- outputs


def _plot(result: DriftResult, fh) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d, um = result.data, 1e6
    t = d["time_s"].to_numpy()
    fig = Figure(figsize=(10, 4.2), constrained_layout=True)
    FigureCanvasAgg(fig)  # Agg, without touching pyplot's global backend
    ax, ax_xy = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    ax.axvspan(*result.rest_s, color="0.85", label="rest window (drift fit)")
    ax.axvspan(*result.steady_s, color="#fff4d6", label="steady window (velocity fit)")
    ax.plot(t, d["r_m"] * um, color="tab:blue", lw=1, label="original r")
    ax.plot(t, d["r_cor_m"] * um, color="tab:red", lw=1, label="drift-corrected r_cor")
    ts = np.array(result.steady_s)
    ax.plot(ts, (result.velocity_intercept_m + result.velocity_m_per_s * ts) * um, "--", color="navy", lw=1.5,
            label=f"fit: {result.velocity_m_per_s * um:.3g} µm/s")
    ax.plot(ts, (result.velocity_cor_intercept_m + result.velocity_cor_m_per_s * ts) * um, "--", color="darkred",
            lw=1.5, label=f"fit corrected: {result.velocity_cor_m_per_s * um:.3g} µm/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("net position r (µm)" + (" from steady-window start" if result.origin == "steady" else ""))
    ax.set_title(f"drift ({result.drift_x_m_per_s * um:.3g}, {result.drift_y_m_per_s * um:.3g}) µm/s")
    ax.legend(fontsize=7, loc="best")
    ax_xy.plot(d["x_m"] * um, d["y_m"] * um, color="tab:blue", lw=1, label="original")
    ax_xy.plot(d["x_cor_m"] * um, d["y_cor_m"] * um, color="tab:red", lw=1, label="corrected")
    ax_xy.set_xlabel("x (µm)")
    ax_xy.set_ylabel("y (µm)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("trajectory")
    ax_xy.legend(fontsize=7)
    fig.savefig(fh, format="png", dpi=120)


def write_outputs(result: DriftResult, out_dir: str | os.PathLike, stem: str = "drift") -> dict[str, Path]:
    """Write <stem>_corrected.csv, <stem>_summary.json and <stem>_plot.png (Fig. S8 style), staged
    (atomic.Staged): a write that fails replaces none of the earlier files.

    Returns {"csv": path, "json": path, "png": path}.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out_dir / f"{stem}_corrected.csv", "json": out_dir / f"{stem}_summary.json",
             "png": out_dir / f"{stem}_plot.png"}
    csv_text = result.data.to_csv(index=False, float_format="%.9g")
    summary = strict_json.dumps(result.summary(), indent=2) + "\n"
    with Staged() as staged:
        staged.write(paths["csv"], lambda fh: fh.write(csv_text.encode()))
        staged.write(paths["json"], lambda fh: fh.write(summary.encode()))
        staged.write(paths["png"], lambda fh: _plot(result, fh))
        staged.commit()
    return paths


# ------------------------------------------------------------------------------------------------- CLI


def parse_window(text: str, name: str = "window") -> tuple[float, float]:
    """Parse "T0:T1" (seconds) into (t0, t1) with t0 < t1."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"{name} must be T0:T1 in seconds, e.g. 0:10; got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
        raise InputError(f"{name} {text!r} must have finite T0 < T1")
    return a, b


class _WindowType(click.ParamType):
    name = "T0:T1"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            return parse_window(value, f"--{param.name}" if param is not None else "window")
        except InputError as exc:
            self.fail(str(exc), param, ctx)


def _print_result(result: DriftResult, paths: dict[str, Path]) -> None:
    um = 1e6
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:  # pragma: no cover - rich is a dependency
        Console = None
    rows = [("drift u_x", result.drift_x_m_per_s), ("drift u_y", result.drift_y_m_per_s),
            ("velocity, uncorrected", result.velocity_m_per_s), ("velocity, drift-corrected", result.velocity_cor_m_per_s)]
    if Console is not None:
        table = Table(title=f"drift correction: rest {result.rest_s[0]:g}:{result.rest_s[1]:g} s, "
                            f"steady {result.steady_s[0]:g}:{result.steady_s[1]:g} s")
        table.add_column("quantity")
        table.add_column("um/s", justify="right")
        table.add_column("m/s", justify="right")
        for label, v in rows:
            table.add_row(label, f"{v * um:.4g}", f"{v:.4e}")
        console = Console(file=sys.stdout)
        console.print(table)
    else:
        for label, v in rows:
            click.echo(f"{label}: {v * um:.4g} um/s ({v:.4e} m/s)")
    for p in paths.values():
        click.echo(f"wrote {p}")


def main(track: str | os.PathLike, rest, steady, out_dir: str | os.PathLike = "results",
         length_unit: str | None = None, t_start: float | None = None, origin: str = "steady") -> int:
    """Read, correct, write and print; returns 0, or 2 with the reason on stderr for bad input."""
    try:
        if isinstance(rest, str):
            rest = parse_window(rest, "rest")
        if isinstance(steady, str):
            steady = parse_window(steady, "steady")
        df = read_track(track, length_unit=length_unit)
        result = correct_drift(df, rest, steady, t_start=t_start, origin=origin)
        paths = write_outputs(result, out_dir, stem=Path(track).stem)
    except InputError as exc:
        click.echo(f"Error: {exc}", err=True)
        return 2
    except OSError as exc:
        click.echo(f"Error: cannot write outputs to {out_dir}: {exc}", err=True)
        return 2
    if df.attrs.get("dropped_rows"):
        click.echo(f"note: dropped {df.attrs['dropped_rows']} incomplete row(s)", err=True)
    _print_result(result, paths)
    return 0


@click.command("drift-correct")
@click.argument("track", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--rest", type=_WindowType(), required=True,
              help="Rest period T0:T1 (s) before actuation, fitted for the drift velocity.")
@click.option("--steady", type=_WindowType(), required=True, metavar="T2:T3",
              help="Steady swimming window T2:T3 (s), fitted for the swimming velocity.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder for <track>_corrected.csv, _summary.json, _plot.png.")
@click.option("--length-unit", type=click.Choice(list(LENGTH_UNITS_M)), default=None,
              help="Unit of x, y columns without a unit suffix [default: m].")
@click.option("--t-start", type=float, default=None,
              help="Time (s) actuation starts, where x_cor = x [default: end of the rest window].")
@click.option("--origin", type=click.Choice(list(ORIGINS)), default="steady", show_default=True,
              help="steady: positions from the first steady-window sample; track: tracked coordinates.")
def drift_correct_command(track: Path, rest, steady, out_dir: Path, length_unit: str | None,
                          t_start: float | None, origin: str) -> None:
    """Correct a tracked swimmer trajectory for dish drift (PNAS 2019 SI, Fig. S8) and fit its velocity."""
    sys.exit(main(track, rest, steady, out_dir, length_unit, t_start=t_start, origin=origin))
