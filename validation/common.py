"""Pieces the validation cases share: progress reporting, signal fitting, the tail, finished runs."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from taichi_rods_validation.paper import paper_value

ProgressFn = Callable[[float, str], None]


def no_progress(fraction: float, note: str) -> None:
    """Default progress sink: ignore."""


@dataclass(frozen=True)
class Tail:
    """The paper's PDMS tail: a 100 um wide, 10 um thick rectangular beam (FEA section, Table S2)."""

    length_m: float = 1.0e-3
    width_m: float = paper_value("tail_width")
    thickness_m: float = paper_value("tail_thickness")
    youngs_modulus_pa: float = paper_value("pdms_youngs_modulus")
    density_kg_m3: float = paper_value("pdms_density")

    @property
    def bending_stiffness_n_m2(self) -> float:
        return self.youngs_modulus_pa * self.width_m * self.thickness_m**3 / 12.0

    @property
    def mass_per_length_kg_per_m(self) -> float:
        return self.density_kg_m3 * self.width_m * self.thickness_m

    @property
    def equivalent_radius_m(self) -> float:
        return float(np.sqrt(self.width_m * self.thickness_m / np.pi))


def harmonic_amplitude(t: np.ndarray, y: np.ndarray, frequency_hz: float) -> float:
    """Amplitude of the frequency_hz component of y(t) by least squares on sin, cos and a constant."""
    w = 2.0 * np.pi * frequency_hz
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def oscillation_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Frequency (Hz) of a ringing signal: zero-crossing estimate refined by a sinusoid fit."""
    from scipy.optimize import curve_fit

    y0 = y - y.mean()
    idx = np.nonzero(np.diff(np.signbit(y0)))[0]
    if idx.size < 3:
        raise ValueError("oscillation_frequency: fewer than 3 zero crossings in the signal")
    crossings = t[idx] - y0[idx] * (t[idx + 1] - t[idx]) / (y0[idx + 1] - y0[idx])
    f_guess = 0.5 * (idx.size - 1) / (crossings[-1] - crossings[0])
    a_guess = 0.5 * (y.max() - y.min())

    def model(tt, f, a, b, c):
        return a * np.cos(2 * np.pi * f * tt) + b * np.sin(2 * np.pi * f * tt) + c

    popt, _ = curve_fit(model, t - t[0], y, p0=[f_guess, a_guess, 0.0, y.mean()], maxfev=20000)
    return float(popt[0])


def finished_records(records):
    """The records of a run that finished; re-raise Ctrl-C for one that was interrupted, so a
    case never reports results from a truncated run (finished cases stay written)."""
    if records.interrupted:
        raise KeyboardInterrupt
    return records

