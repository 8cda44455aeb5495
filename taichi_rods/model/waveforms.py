"""Scalar functions of time that drive prescribed motions and forces.

Each waveform is evaluated inside the fused kernel from a row of 8 parameters
(kind, p1..p7) plus, for tabulated ones, a row of samples, so a run needs no Python call per
step. `__call__` evaluates the same function in NumPy (for references, plots and tests).
Values are in the unit of whatever they drive (m for a displacement, N for a force).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..checks import finite, positive
from ..errors import InputError

# The kernel's row of N_PARAMS parameters per waveform (`params()`, read by kernels.waveform):
# column KIND holds the kind, the other columns that kind's parameters. These names are the one
# place both sides take them from.
ZERO, SINE, TRIANGLE, TABLE, PULSES = 0, 1, 2, 3, 4
N_PARAMS = 8
KIND = 0
AMPLITUDE, FREQUENCY, PHASE, OFFSET = 1, 2, 3, 4  # SINE and TRIANGLE
TABLE_START, TABLE_STEP, TABLE_COUNT = 1, 2, 3    # TABLE; the samples are the waveform's table row
# PULSES (Eq. S6): rest tension, peak, pulse frequency, width constant C, pulse count, start, ramp
PULSE_REST, PULSE_PEAK, PULSE_FREQUENCY, PULSE_WIDTH, PULSE_COUNT, PULSE_START, PULSE_RAMP = 1, 2, 3, 4, 5, 6, 7
PI = math.pi
TWO_PI = 2.0 * math.pi


def parameter_row(kind: int, columns: dict[int, float] | None = None) -> np.ndarray:
    """A waveform's kernel row: `kind` in column KIND, each {column: value} given, 0 elsewhere."""
    row = np.zeros(N_PARAMS)
    row[KIND] = kind
    for column, value in (columns or {}).items():
        row[column] = value
    return row


class Waveform:
    """Base class: `params()` gives the kernel row, `samples()` the tabulated values (or None)."""

    def params(self) -> np.ndarray:
        raise NotImplementedError

    def samples(self) -> np.ndarray | None:
        return None

    def __call__(self, t):
        raise NotImplementedError


@dataclass(frozen=True)
class Zero(Waveform):
    """w(t) = 0."""

    def params(self) -> np.ndarray:
        return parameter_row(ZERO)

    def __call__(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))


@dataclass(frozen=True)
class _Periodic(Waveform):
    """offset + amplitude * shape(f t + phase / 2 pi), for a periodic shape of unit amplitude."""

    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0
    offset: float = 0.0
    KIND = ZERO

    def __post_init__(self):
        name = type(self).__name__
        finite(f"{name}.amplitude", self.amplitude)
        positive(f"{name}.frequency_hz", self.frequency_hz, unit="Hz")
        finite(f"{name}.phase_rad", self.phase_rad)
        finite(f"{name}.offset", self.offset)

    def params(self) -> np.ndarray:
        return parameter_row(self.KIND, {AMPLITUDE: self.amplitude, FREQUENCY: self.frequency_hz,
                                         PHASE: self.phase_rad, OFFSET: self.offset})

    def __call__(self, t):
        cycles = np.asarray(t, dtype=float) * self.frequency_hz + self.phase_rad / TWO_PI
        return self.offset + self.amplitude * self._shape(cycles)

    @staticmethod
    def _shape(cycles: np.ndarray) -> np.ndarray:
        raise NotImplementedError


@dataclass(frozen=True)
class Sine(_Periodic):
    """w(t) = offset + amplitude sin(2 pi f t + phase)."""

    KIND = SINE

    @staticmethod
    def _shape(cycles):
        return np.sin(TWO_PI * cycles)


@dataclass(frozen=True)
class Triangle(_Periodic):
    """Symmetric triangle wave between -amplitude and +amplitude, starting at offset and rising.

    w(t) = offset + amplitude * tri(f t + phase / 2 pi), tri(u) = 4u on [0, 1/4],
    2 - 4u on [1/4, 3/4], 4u - 4 on [3/4, 1), periodic.
    """

    KIND = TRIANGLE

    @staticmethod
    def _shape(cycles):
        u = np.mod(cycles, 1.0)
        return np.where(u < 0.25, 4 * u, np.where(u < 0.75, 2 - 4 * u, 4 * u - 4))


@dataclass(frozen=True)
class Tabulated(Waveform):
    """Linear interpolation of values sampled at uniformly spaced times; held constant outside."""

    start_s: float
    step_s: float
    values: tuple

    def __post_init__(self):
        finite("Tabulated.start_s", self.start_s)
        positive("Tabulated.step_s", self.step_s, unit="s")
        vals = finite("Tabulated.values", np.asarray(self.values, dtype=float))
        if vals.ndim != 1 or vals.size < 2:
            raise InputError(f"Tabulated.values: expected at least 2 samples in a 1-D series, got shape {vals.shape}")

    @classmethod
    def from_series(cls, times_s, values, step_s: float | None = None) -> "Tabulated":
        """Resample an arbitrary (increasing) time series onto a uniform grid."""
        times = finite("times_s", times_s)
        vals = finite("values", values)
        if times.ndim != 1 or times.shape != vals.shape or times.size < 2:
            raise InputError(f"times_s/values: expected two 1-D arrays of equal length >= 2, got {times.shape} and {vals.shape}")
        if np.any(np.diff(times) <= 0):
            raise InputError("times_s: must be strictly increasing")
        step = float(np.min(np.diff(times))) if step_s is None else positive("step_s", step_s, unit="s")
        n = int(math.floor((times[-1] - times[0]) / step + 1e-9)) + 1
        grid = times[0] + step * np.arange(n)
        return cls(float(times[0]), step, tuple(np.interp(grid, times, vals)))

    @classmethod
    def from_function(cls, func: Callable[[np.ndarray], np.ndarray], duration_s: float, step_s: float,
                      start_s: float = 0.0) -> "Tabulated":
        """Sample a user function of time (vectorised over a NumPy array) on a uniform grid."""
        positive("duration_s", duration_s, unit="s")
        positive("step_s", step_s, unit="s")
        n = int(math.ceil(duration_s / step_s)) + 1
        grid = start_s + step_s * np.arange(n)
        return cls(float(start_s), float(step_s), tuple(np.asarray(func(grid), dtype=float)))

    def params(self) -> np.ndarray:
        return parameter_row(TABLE, {TABLE_START: self.start_s, TABLE_STEP: self.step_s,
                                     TABLE_COUNT: len(self.values)})

    def samples(self) -> np.ndarray:
        return np.asarray(self.values, dtype=float)

    def __call__(self, t):
        grid = self.start_s + self.step_s * np.arange(len(self.values))
        return np.interp(np.asarray(t, dtype=float), grid, self.samples())


@dataclass(frozen=True)
class GaussianPulseTrain(Waveform):
    """Eq. S6: w(t) = rest * ramp(t) + peak * sum_{n=1..N} exp(-C (t - t0 - (n - 1/2)/f)^2).

    n_pulses <= 0 means an unending train; t0 = start_s delays the first pulse. ramp rises from
    0 to 1 as (1 - cos(pi t / ramp_s)) / 2 over the first ramp_s seconds
    (ramp_s = 0: no ramp), so a rest tension can be applied without a jolt.
    """

    rest: float
    peak: float
    frequency_hz: float
    width_constant_1_per_s2: float
    n_pulses: int = 0
    start_s: float = 0.0
    ramp_s: float = 0.0

    def __post_init__(self):
        finite("GaussianPulseTrain.rest", self.rest)
        finite("GaussianPulseTrain.peak", self.peak)
        positive("GaussianPulseTrain.frequency_hz", self.frequency_hz, unit="Hz")
        positive("GaussianPulseTrain.width_constant_1_per_s2", self.width_constant_1_per_s2, unit="1/s^2")
        positive("GaussianPulseTrain.ramp_s", self.ramp_s, unit="s", allow_zero=True)

    def params(self) -> np.ndarray:
        return parameter_row(PULSES, {PULSE_REST: self.rest, PULSE_PEAK: self.peak, PULSE_FREQUENCY: self.frequency_hz,
                                      PULSE_WIDTH: self.width_constant_1_per_s2, PULSE_COUNT: self.n_pulses,
                                      PULSE_START: self.start_s, PULSE_RAMP: self.ramp_s})

    def ramp(self, t):
        """The rest tension's rise from 0 to 1 over ramp_s."""
        t = np.asarray(t, dtype=float)
        if self.ramp_s <= 0.0:
            return np.ones_like(t)
        u = np.clip(t / self.ramp_s, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(PI * u))

    def __call__(self, t):
        rest = self.rest * self.ramp(t)
        t = np.asarray(t, dtype=float) - self.start_s
        last = self.n_pulses if self.n_pulses > 0 else int(np.max(t) * self.frequency_hz) + 3
        n = np.arange(1, max(last, 1) + 1)
        centres = (n - 0.5) / self.frequency_hz
        pulses = np.exp(-self.width_constant_1_per_s2 * (t[..., None] - centres) ** 2).sum(axis=-1)
        return rest + self.peak * pulses
