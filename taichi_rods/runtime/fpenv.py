"""Taichi's CPU code leaves the calling thread flushing subnormal floats to zero (after a kernel
has run, float("5e-324") gives 0.0 in that process). References computed in the same process
(scipy's integrators, validation/linear_theory.py) and the parsing of inputs must not inherit
that, so the simulator restores the default floating-point environment after each launch."""
from __future__ import annotations

import ctypes
import ctypes.util

_FE_DFL_ENV = ctypes.c_void_p(-1)  # glibc's ((const fenv_t *) -1): the default environment
_libm = None
try:
    _libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    _libm.fesetenv.argtypes = [ctypes.c_void_p]
except (OSError, AttributeError):  # not glibc: nothing to restore with
    _libm = None


def flushes_subnormals() -> bool:
    """Whether this thread now flushes subnormals to zero (parsed at run time, not folded)."""
    return float("5e-324") == 0.0


def restore() -> None:
    """Put this thread back to the default floating-point environment (subnormals kept)."""
    if _libm is not None and flushes_subnormals():
        _libm.fesetenv(_FE_DFL_ENV)
