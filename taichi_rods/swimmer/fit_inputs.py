"""The inputs of a fit (swimmer/fit.py), each checked as the design loader checks its fields and
refused in one line naming the field or column before anything compiles: the free fields and
their bounds (`--free SECTION.FIELD=LOW:HIGH`), their starts (`--start`), the targets
(`--target COLUMN=VALUE[+-SIGMA]`) and the track (`--track`, read strictly: drift-correct's
output or any t, x, y CSV with units in the column names, at least two drive periods).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, shown
from .design import Field, SwimmerDesign, check_field
from .run import SHARED_FIELDS
from .sweep import option_field, parse_number

# summary observables a target may name (SI units in the names), as SwimmerBatch reports them
TARGET_COLUMNS = ("velocity_m_per_s", "forward_velocity_m_per_s", "head_lateral_amplitude_m",
                  "head_yaw_amplitude_rad", "leg_deflection_amplitude_m", "leg_peak_active_deflection_m",
                  "sperm_number", "frequency_reynolds_number")
DEFAULT_RELATIVE_SIGMA = 0.01   # a target given without +-SIGMA: 1% of its value
MIN_PERIODS = 2.0               # a track must span at least this many drive periods
# run.* set the numerics and the record clock; the SHARED_FIELDS fix a launch's shapes
_NOT_FREE = tuple(n for n in SHARED_FIELDS) + ("run_duration_s", "run_dt_s", "run_steady_start_periods")


# -- the command line -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Free:
    """One free design field and its bounds (SI, the field's unit)."""

    field: Field
    low: float
    high: float

    @property
    def column(self) -> str:
        return self.field.name

    @property
    def name(self) -> str:
        return self.field.toml_name

    @property
    def width(self) -> float:
        return self.high - self.low


def parse_free(text: str) -> Free:
    """`SECTION.FIELD=LOW:HIGH`: a float field of the design (not one that fixes a launch's shapes
    or the numerics), both bounds within the loader's range, LOW < HIGH."""
    f, spec = option_field("--free", text, "SECTION.FIELD=LOW:HIGH")
    label = f"--free {f.toml_name}"
    if not isinstance(f.default, float):
        kind = "text" if isinstance(f.default, str) else "an integer"
        raise InputError(f"{label}: {kind} field; a free field must be a real number (allowed: {f.allowed_text()})")
    if f.name in _NOT_FREE:
        why = ("it sets the numerics of the run" if f.section == "run"
               else "it fixes the record clock, so designs differing in it cannot share one launch")
        raise InputError(f"{label}: cannot be free: {why}")
    parts = spec.split(":")
    if len(parts) != 2 or not all(p.strip() for p in parts):
        raise InputError(f"{label}: got {shown(spec)}; expected LOW:HIGH in {f.unit or 'its unit'}, "
                         f"within {f.allowed_text()}")
    low, high = (check_field(f.toml_name, float(parse_number(f, p, label)), label=label) for p in parts)
    if not low < high:
        raise InputError(f"{label}: LOW {low!r} must be below HIGH {high!r}")
    return Free(f, low, high)


def _once(items: list, name, message: str) -> list:
    """items, refused (message formatted with the name) where two share a name."""
    seen = set()
    for item in items:
        if name(item) in seen:
            raise InputError(message.format(name(item)))
        seen.add(name(item))
    return items


def parse_frees(texts) -> list[Free]:
    frees = [parse_free(t) for t in texts]
    if not frees:
        raise InputError("--free: give at least one SECTION.FIELD=LOW:HIGH")
    return _once(frees, lambda fr: fr.name, "--free {}: given twice; give its bounds once")


def parse_starts(texts, frees: list[Free], base: SwimmerDesign) -> dict[str, float]:
    """The start of every free field: `--start SECTION.FIELD=VALUE`, else the design's own value;
    either must lie within the bounds."""
    by_name = {fr.name: fr for fr in frees}
    given: dict[str, float] = {}
    for text in texts:
        f, value = option_field("--start", text, "SECTION.FIELD=VALUE")
        if f.toml_name not in by_name:
            raise InputError(f"--start {f.toml_name}: not a free field (free: {', '.join(by_name)})")
        if f.toml_name in given:
            raise InputError(f"--start {f.toml_name}: given twice")
        label = f"--start {f.toml_name}"
        given[f.toml_name] = check_field(f.toml_name, float(parse_number(f, value, label)), label=label)
    starts = {}
    for fr in frees:
        v = given.get(fr.name, getattr(base, fr.column))
        if not fr.low <= v <= fr.high:
            origin = "--start" if fr.name in given else "the design's value (give --start)"
            raise InputError(f"--start {fr.name}: {v!r} ({origin}) is outside the bounds {fr.low!r}:{fr.high!r}"
                             + (f" {fr.field.unit}" if fr.field.unit else ""))
        starts[fr.column] = v
    return starts


@dataclass(frozen=True)
class Target:
    """A measured summary observable: the model's column should be value, within sigma."""

    column: str
    value: float
    sigma: float
    sigma_given: bool


def parse_target(text: str) -> Target:
    """`COLUMN=VALUE` or `COLUMN=VALUE+-SIGMA` (SI, the column's unit); without SIGMA, 1% of |VALUE|."""
    column, eq, spec = str(text).partition("=")
    column = column.strip()
    if not eq:
        raise InputError(f"--target {shown(text, quote=False)}: expected COLUMN=VALUE[+-SIGMA]")
    if column not in TARGET_COLUMNS:
        raise InputError(f"--target {shown(column, quote=False)}: not a column the swimmer's summary reports; "
                         f"allowed: {', '.join(TARGET_COLUMNS)}")
    value_text, pm, sigma_text = spec.partition("+-")
    try:
        value = float(value_text)
        sigma = float(sigma_text) if pm else abs(value) * DEFAULT_RELATIVE_SIGMA
    except ValueError:
        raise InputError(f"--target {column}: got {shown(spec)}; expected VALUE or VALUE+-SIGMA, numbers") from None
    if not math.isfinite(value):
        raise InputError(f"--target {column}: VALUE must be finite, got {value!r}")
    if not (math.isfinite(sigma) and sigma > 0):
        raise InputError(f"--target {column}: SIGMA must be a finite number > 0, got {sigma!r}"
                         + ("" if pm else " (1% of VALUE; give +-SIGMA)"))
    return Target(column, value, sigma, bool(pm))


def parse_targets(texts) -> list[Target]:
    return _once([parse_target(t) for t in texts], lambda t: t.column, "--target {}: given twice")


# -- the track ------------------------------------------------------------------------------------
@dataclass
class Track:
    """A tracked head trajectory, SI: times (N,) strictly increasing, in-plane positions (N, 2)."""

    times_s: np.ndarray
    xy_m: np.ndarray
    source: str | None = None

    @property
    def span_s(self) -> float:
        return float(self.times_s[-1] - self.times_s[0])


def load_track(path: str | Path, period_s: float, window: tuple[float, float] | None = None) -> Track:
    """Read a track strictly (tracking.drift_correction.read_track, strict) and keep the samples in
    window (data seconds; default all). It must span at least MIN_PERIODS drive periods, with at
    least 4 samples per period."""
    from ..tracking.drift_correction import read_track

    frame = read_track(path, strict=True)
    t = frame["time_s"].to_numpy(dtype=float)
    xy = frame[["x_m", "y_m"]].to_numpy(dtype=float)
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, xy = t[keep], xy[keep]
    what = f"track file {path}" + ("" if window is None else f", window {window[0]:g}:{window[1]:g} s")
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    need = MIN_PERIODS * period_s
    if span < need * (1 - 1e-9) or len(t) < 4 * MIN_PERIODS:
        raise InputError(f"{what}: time: {len(t)} sample(s) over {span:.4g} s, {span / period_s:.3g} drive "
                         f"period(s) of muscle.frequency_hz = {1 / period_s:g} Hz; a fit needs at least "
                         f"{MIN_PERIODS:g} periods ({need:.4g} s) with 4 samples or more per period")
    if len(t) < 4 * span / period_s:
        raise InputError(f"{what}: time: {len(t)} samples over {span / period_s:.3g} drive periods; a fit needs "
                         "at least 4 samples per period")
    return Track(t, xy, str(path))
