"""Display units: the result files hold SI values; the report shows each in the unit a reader of the
paper thinks in (um/s, um, Hz, uN, mPa s, ...), keyed on the SI unit string of a check or an input
(its `unit` field) or on the unit suffix of a CSV column's name (velocity_m_per_s, time_s)."""
from __future__ import annotations

import math

from .fmt import full, num

MICRO = "µ"  # U+00B5, the micro sign: in Latin-1, so the PDF's core-font fallback can draw it too
DIMENSIONLESS = ("", "1")

# SI unit string -> (display unit, factor from SI to it)
DISPLAY: dict[str, tuple[str, float]] = {
    "m/s": (f"{MICRO}m/s", 1e6),
    "m": (f"{MICRO}m", 1e6),
    "Hz": ("Hz", 1.0),
    "N": (f"{MICRO}N", 1e6),
    "Pa s": ("mPa s", 1e3),
    "Pa": ("kPa", 1e-3),
    "s": ("s", 1.0),
}
# SI units whose display prefix follows the size of what is shown: (smallest magnitude, display unit,
# factor), largest first; a force of 1.04e-12 N reads 1.04 pN, not 1.04e-06 µN
SCALED: dict[str, tuple[tuple[float, str, float], ...]] = {
    "N": ((1e-7, f"{MICRO}N", 1e6), (1e-10, "nN", 1e9), (0.0, "pN", 1e12)),
}
_SPELLINGS = {"Pa.s": "Pa s", "Pa*s": "Pa s", "Pa·s": "Pa s", "m s^-1": "m/s", "m/sec": "m/s", "hz": "Hz"}

# CSV column suffix -> SI unit, longest first so that _m_per_s is not read as _s
SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_m_per_s", "m/s"), ("_1_per_s", "1/s"), ("_pa_s", "Pa s"), ("_pa", "Pa"), ("_hz", "Hz"), ("_n", "N"),
    ("_rad", "rad"), ("_m", "m"), ("_s", "s"),
)


def si(unit) -> str:
    """The unit string as DISPLAY spells it (a few other spellings of the same unit accepted)."""
    text = str(unit or "").strip()
    return _SPELLINGS.get(text, text)


def magnitude(*values) -> float | None:
    """The largest absolute finite number among values (lists and tuples searched too); None if none."""
    found = []
    for v in values:
        found += [abs(float(x)) for x in (v if isinstance(v, (list, tuple)) else [v]) if _number(x) and math.isfinite(x)]
    return max(found) if found else None


def display_unit(unit, size: float | None = None) -> tuple[str, float]:
    """(the unit to show, the factor from SI to it) for an SI unit string; others are shown as they are.
    For a unit of SCALED, `size` (an SI magnitude, see magnitude()) picks the prefix; without it
    the unit of DISPLAY."""
    text = si(unit)
    if text in SCALED and size is not None and size > 0:
        return next((label, factor) for floor, label, factor in SCALED[text] if size >= floor)
    return DISPLAY.get(text, (text, 1.0))


def sig(value: float, digits: int = 4) -> str:
    """A number to about `digits` significant digits, in plain notation from 0.001 to 999999:
    20.6, 1.583, 67.74, 1000; outside that range in e-notation (1.5e-09)."""
    if not math.isfinite(value):
        return num(value)
    if value == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(value)))
    if not -3 <= magnitude < 6:
        return f"{value:.{digits}g}"
    decimals = max(0, digits - 1 - magnitude)
    text = f"{value:.{decimals}f}"
    text = text.rstrip("0").rstrip(".") if "." in text else text
    return "0" if text in ("-0", "") else text


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def show(value, unit, digits: int = 4, size: float | None = None) -> str:
    """The value in its display unit, without the unit: show(1.583e-06, 'm/s') -> '1.583'; `size` as
    for display_unit (give the same to both, so that a number and its unit agree)."""
    if isinstance(value, (list, tuple)):
        return ", ".join(show(v, unit, digits, size) for v in value)
    if not _number(value):
        return num(value, digits)
    label, factor = display_unit(unit, size)
    if isinstance(value, int) and factor == 1.0:
        return str(value)
    return sig(float(value) * factor, digits)


def with_unit(value, unit, digits: int = 4) -> str:
    """The value and its display unit: with_unit(2.06e-05, 'm') -> '20.6 µm', with_unit(1.04e-12, 'N')
    -> '1.04 pN'; dimensionless stays plain."""
    size = magnitude(value)
    text = show(value, unit, digits, size)
    label, _ = display_unit(unit, size)
    def finite(v) -> bool:
        return _number(v) and math.isfinite(v)

    numeric = finite(value) or (isinstance(value, (list, tuple)) and bool(value) and all(map(finite, value)))
    return f"{text} {label}" if numeric and label not in DIMENSIONLESS else text


def title(value, unit) -> str:
    """The full-precision SI value for a hover title, e.g. '1.583e-06 m/s'; empty for non-numbers."""
    if isinstance(value, (list, tuple)):
        parts = [full(v) for v in value]
        text = ", ".join(parts) if all(parts) else ""
    else:
        text = full(value)
    if text in ("nan", "inf", "-inf"):
        return text
    unit = str(unit or "").strip()
    return f"{text} {unit}" if text and unit not in DIMENSIONLESS else text


def column_unit(column: str) -> tuple[str, str]:
    """(name without its unit suffix, SI unit) of a CSV column: 'velocity_m_per_s' -> ('velocity', 'm/s');
    (column, '') where the name carries no unit."""
    for suffix, unit in SUFFIXES:
        stem = column[: -len(suffix)]
        if column.endswith(suffix) and stem and not stem.endswith("_per"):
            return stem, unit
    return column, ""


def column_label(column: str, spaces: bool = True, size: float | None = None) -> str:
    """A column's name for an axis, in its display unit: 'velocity (µm/s)'; with spaces=False, for
    a table header that keeps the file's name recognisable: 'tip_amplitude (µm)', 'sperm_number';
    `size` as for display_unit."""
    stem, unit = column_unit(column)
    label, _ = display_unit(unit, size)
    name = stem.replace("_", " ") if spaces else stem
    return f"{name} ({label})" if unit and label not in DIMENSIONLESS else name
