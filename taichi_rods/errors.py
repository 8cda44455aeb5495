"""The two ways a run can be refused or stopped: bad input, and an unstable integration."""
from __future__ import annotations


class InputError(ValueError):
    """An input field is missing, the wrong shape, non-finite or outside its allowed range."""


class InstabilityError(RuntimeError):
    """The integration produced NaN or inf; carries where and when, and the records made so far."""

    def __init__(self, message: str, *, system: int, rod: str, step: int, time_s: float,
                 stable_dt_s: float, records=None):
        super().__init__(message)
        self.system = system
        self.rod = rod
        self.step = step
        self.time_s = time_s
        self.stable_dt_s = stable_dt_s
        self.records = records
