"""A synthetic experiment: a simulated head-centre track as a lab would record it, to test a fit
against a known truth. The records from `start_s` on (model time) for `span_s` are rotated by
`rotation_rad` and shifted by `offset_m` into the lab's axes, their clock restarted at 0, and
Gaussian noise of `noise_m` (standard deviation, each coordinate) added; written as a plain
t, x, y CSV with units in the column names (time_s, x_um, y_um), as `taichi-rods fit --track`
and `drift-correct` read it.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import write_atomic


def lab_track(times_s: np.ndarray, head_xy_m: np.ndarray, start_s: float, span_s: float, *,
              rotation_rad: float = 0.0, offset_m=(0.0, 0.0), noise_m: float = 0.0,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(times (N,) from 0, positions (N, 2)) of the records in [start_s, start_s + span_s]."""
    keep = (times_s >= start_s - 1e-12) & (times_s <= start_s + span_s + 1e-12)
    c, s = math.cos(rotation_rad), math.sin(rotation_rad)
    xy = head_xy_m[keep] @ np.array([[c, s], [-s, c]]) + np.asarray(offset_m, dtype=float)
    xy = xy + np.random.default_rng(seed).normal(0.0, noise_m, xy.shape)
    t = times_s[keep]
    return t - t[0], xy


def write_track(path: str | Path, times_s: np.ndarray, xy_m: np.ndarray) -> Path:
    """A t, x, y CSV: time_s, x_um, y_um (atomically)."""
    lines = ["time_s,x_um,y_um"] + [f"{float(t)!r},{float(x) * 1e6!r},{float(y) * 1e6!r}" for t, (x, y) in zip(times_s, xy_m)]
    text = "\n".join(lines) + "\n"
    return write_atomic(path, lambda fh: fh.write(text.encode()))
