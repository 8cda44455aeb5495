"""The two ways a run can be refused or stopped: bad input, and an unstable integration; and
`shown`, which cuts a value for an error message."""
from __future__ import annotations

SHOWN_CHARS = 60


def shown(value, limit: int = SHOWN_CHARS, *, quote: bool = True) -> str:
    """repr(value) for a message, cut to about `limit` characters (a 100k-character value, an
    integer of 5000 digits or a 1000-deep list must not fill the screen or fail to print).
    quote=False shows a printable string (a name) as it is, without quotes."""
    try:
        text = value if not quote and isinstance(value, str) and value.isprintable() else repr(value)
    except (ValueError, RecursionError):  # ints beyond sys.get_int_max_str_digits, deep nesting
        text = f"<{type(value).__name__} too large to show>"
    if len(text) > limit:
        text = f"{text[:limit]}... ({len(text)} characters)"
    return text


class InputError(ValueError):
    """An input field is missing, the wrong shape, non-finite or outside its allowed range."""


class InstabilityError(RuntimeError):
    """The integration produced NaN or inf; carries where and when, and the records made so far."""

    def __init__(self, message: str, *, system: int, rod: str, step: int, time_s: float,
                 stable_dt_s: float, records=None, node: int | None = None):
        super().__init__(message)
        self.system = system
        self.rod = rod
        self.node = node  # first non-finite node, counted within its rod (None if only a rotation ran away)
        self.step = step
        self.time_s = time_s
        self.stable_dt_s = stable_dt_s
        self.records = records
