"""The dynamic state of a batch: everything that changes in time. The Model (system.py) is what
does not; `Model.state()` makes the initial State, the Simulator advances one in place, and a
checkpoint saves and loads one (`to_arrays` / `from_arrays`).

Shapes, for B systems of N nodes and E elements (SI units):
- x (B, N, 3): node positions, m
- v (B, N, 3): node velocities, m/s
- q (B, E, 3, 3): element directors, rows d1, d2, d3 (the material frame; Eqs. S1-S2)
- w (B, E, 3): element angular velocities in the material frame, rad/s
- step: time steps taken; time_s = step * dt, s
- status (B, STATUS.count) int32: per system, whether it went unstable and the launch step at which
  it did (layouts.STATUS)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import finite
from ..errors import InputError
from .layouts import STATUS

ARRAYS = ("x", "v", "q", "w")  # the float arrays a checkpoint holds, with step and time_s


@dataclass
class State:
    """One batch's state; see the module docstring for the fields and their units."""

    x: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    step: int = 0
    time_s: float = 0.0
    status: np.ndarray | None = None

    def __post_init__(self):
        if self.status is None:
            self.status = np.zeros((self.x.shape[0], STATUS.count), dtype=np.int32)

    @property
    def batch(self) -> int:
        return self.x.shape[0]

    def shapes(self) -> dict[str, tuple[int, ...]]:
        return {name: getattr(self, name).shape for name in ARRAYS}

    def copy(self) -> "State":
        return State(self.x.copy(), self.v.copy(), self.q.copy(), self.w.copy(), self.step, self.time_s,
                     self.status.copy())

    def unstable_systems(self) -> np.ndarray:
        """Indices of the systems the kernel marked unstable."""
        return np.nonzero(self.status[:, STATUS.stopped])[0]

    def to_arrays(self) -> dict[str, np.ndarray | int | float]:
        """x, v, q, w, step and time_s, for a checkpoint (np.savez)."""
        return {**{name: getattr(self, name) for name in ARRAYS}, "step": int(self.step), "time_s": float(self.time_s)}

    @classmethod
    def from_arrays(cls, arrays, like: "State", where: str = "state") -> "State":
        """A State from to_arrays()'s keys, checked against the shapes of `like` (the same model's
        state): every array present, finite and of the right shape, the step a whole number >= 0."""
        missing = [k for k in (*ARRAYS, "step", "time_s") if k not in arrays]
        if missing:
            raise InputError(f"{where}: missing {', '.join(missing)}")
        values = {name: finite(f"{where}.{name}", np.asarray(arrays[name], dtype=np.float64),
                               shape=getattr(like, name).shape).copy() for name in ARRAYS}
        step = np.asarray(arrays["step"])
        if step.ndim or not np.issubdtype(step.dtype, np.integer) or int(step) < 0:
            raise InputError(f"{where}.step: got {step.tolist()!r}; allowed: an integer >= 0")
        return cls(**values, step=int(step), time_s=float(arrays["time_s"]))
