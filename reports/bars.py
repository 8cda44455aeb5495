"""What a check's bar means, in words: "within 5% of the reference", "at most 0.25", "at least 5",
for the report's check tables and the README's validation table. The three kinds of check are
those of validation/result.py, told apart by their fields."""
from __future__ import annotations

import math

HEADER = ("compared", "bar")  # the number held to the bar, and the bar
RELATIVE, AT_MOST, AT_LEAST = "relative", "at most", "at least"


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def kind(check: dict) -> str:
    """AT_LEAST (a `minimum`; older results: tolerance 0 beside a reference), AT_MOST (no reference
    value: the value itself is held to the tolerance) or RELATIVE (|value / reference - 1|)."""
    if check.get("minimum") is not None or (check.get("tolerance") == 0 and check.get("reference_value") is not None):
        return AT_LEAST
    return AT_MOST if check.get("reference_value") is None else RELATIVE


def _g(value, digits: int = 3) -> str:
    return f"{value:.{digits}g}" if _number(value) else "—"


def percent(fraction) -> str:
    """0.0123 -> '1.2%', 3.4e-5 -> '0.0034%': two significant digits."""
    if not _number(fraction):
        return "—"
    return f"{float(f'{fraction * 100:.2g}'):g}%"


def bar(check: dict) -> str:
    """The bar in words."""
    which = kind(check)
    if which == AT_LEAST:
        minimum = check.get("minimum")
        return f"at least {_g(minimum)}" if _number(minimum) else "at least the bar in its quantity"
    if which == AT_MOST:
        return f"at most {_g(check.get('tolerance'))}"
    return f"within {percent(check.get('tolerance'))}"


def measured(check: dict) -> str:
    """The number the bar is held against: the relative error in percent, the bounded value itself."""
    which = kind(check)
    if which == AT_LEAST:
        return _g(check.get("value"))
    if which == AT_MOST:
        return _g(check.get("rel_error"))
    return f"{percent(check.get('rel_error'))} off"
