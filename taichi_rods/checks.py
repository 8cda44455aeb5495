"""Input validation that names the field and the allowed range, run before any compilation."""
from __future__ import annotations

import numpy as np

from .errors import InputError


def positive(name: str, value, *, unit: str = "", allow_zero: bool = False) -> np.ndarray | float:
    """Return value (scalar or array) if every entry is finite and > 0 (or >= 0), else raise."""
    arr = np.asarray(value, dtype=float)
    bound = ">= 0" if allow_zero else "> 0"
    suffix = f" {unit}" if unit else ""
    if arr.size == 0:
        raise InputError(f"{name}: empty; expected values {bound}{suffix}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: must be finite, got {value!r}; allowed range {bound}{suffix}")
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        first = float(arr.flat[int(np.argmax(bad))])
        raise InputError(f"{name}: got {first!r}{suffix}; allowed range {bound}{suffix}")
    return float(arr) if arr.ndim == 0 else arr


def finite(name: str, value, *, shape: tuple | None = None) -> np.ndarray:
    """Return value as a float array if it is finite (and of the given shape), else raise."""
    arr = np.asarray(value, dtype=float)
    if shape is not None and arr.shape != tuple(shape):
        raise InputError(f"{name}: expected shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return arr


def per_element(name: str, value, n_elements: int, *, unit: str = "", allow_zero: bool = False) -> np.ndarray:
    """Broadcast a scalar or check an (n_elements,) array of positive values."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n_elements, float(arr))
    if arr.shape != (n_elements,):
        raise InputError(f"{name}: expected a scalar or shape ({n_elements},), got shape {arr.shape}")
    return positive(name, arr, unit=unit, allow_zero=allow_zero)
