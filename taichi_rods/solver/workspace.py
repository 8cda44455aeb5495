"""Taichi fields in size classes: the arrays that a step kernel reads or writes at every element of
every step (kernels.Workspace, lanes.Workspace), made once per class and per Taichi runtime.

Why fields, not ndarrays: Taichi 1.7 reloads an ndarray's data pointer and shape from the
argument block after every store (it cannot tell them from the stored data), which costs integer
work at every access and keeps LLVM from packing stores into vector registers; a field's address
and strides are constants of the kernel. A kernel that takes fields as template arguments is
compiled once per set of fields, so sizes are rounded up to classes (`capacity`) and each class's
fields are shared by every model that fits them: a few compilations per process, each kept in
Taichi's offline cache. A launch copies its model's arrays in (`owner` says whose static arrays
are there) and its state in and out.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..runtime.backend import ti

MIN_CAPACITY = 8

_MADE: dict = {}
_RUNTIME = [None]  # the Taichi runtime the fields belong to (ti.init and ti.reset make a new one)


def capacity(n: int) -> int:
    """The size class of a count: the power of two at or above it, at least MIN_CAPACITY."""
    return max(MIN_CAPACITY, 1 << max(0, int(n) - 1).bit_length())


def of_class(make: Callable, *counts: int):
    """make(*classes) for the size classes of `counts`, made on first use under the current Taichi
    runtime and shared afterwards (a new runtime drops the old ones: their fields are gone)."""
    rt = ti.lang.impl.get_runtime()
    if _RUNTIME[0] is not rt:
        _MADE.clear()
        _RUNTIME[0] = rt
    key = (make, *(capacity(n) for n in counts))
    if key not in _MADE:
        _MADE[key] = make(*key[1:])
    return _MADE[key]


def padded(a: np.ndarray, shape: tuple, dtype=np.float64) -> np.ndarray:
    """a in the leading corner of zeros of `shape` (what a field of a size class takes)."""
    out = np.zeros(shape, dtype=dtype)
    out[tuple(slice(0, n) for n in a.shape)] = a
    return out


def load(field, a, dtype=np.float64) -> None:
    """Write the array a into the leading corner of field, zeros elsewhere (a's trailing axes are
    the field's element: 3 of a vector, 3 x 3 of a matrix)."""
    a = np.asarray(a)
    field.from_numpy(padded(a, tuple(field.shape) + a.shape[len(field.shape):], dtype))


def unload(field, *counts: int) -> np.ndarray:
    """The leading corner counts[0] x counts[1] x ... of field, as a numpy array."""
    return field.to_numpy()[tuple(slice(0, n) for n in counts)]
