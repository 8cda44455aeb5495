"""Floating-point operations counted from the step's own source: the stages of
taichi_rods/solver/stages.py (and the kernels' waveforms) run in plain Python on numbers that
count their arithmetic.

The stages are plain Python functions under their `ti.func` decorators. Here each is rebound to
a namespace whose `ti` is `CountingTi` (plain Python in place of Taichi's intrinsics), so that
the same source runs on `Counted` float64 values read from a Model's arrays. Branches follow the
values, as in the kernel.

Convention: +, -, *, / and sqrt count 1 each (an FMA is 2); sin, cos, acos and exp count 1 each
and are tallied apart ("libm"); comparisons, min/max, abs, negation, selects, casts, floor and
ceil, integer index arithmetic, loads and stores count 0. As the compiler does (fast math),
arithmetic between constants, x + 0, x - 0, x * 1, x / 1 and x * 0 are folded and count 0, and a
subexpression evaluated again on the same operands (the same values, not a new load of a stored
one) is counted once (common subexpressions).
"""
from __future__ import annotations

import itertools
import math
import types
from contextlib import contextmanager

import numpy as np


class Tally:
    """The running count: flops by kind, and the memo of evaluated subexpressions."""

    def __init__(self):
        self.by_kind: dict[str, int] = {}
        self.memo: dict[tuple, object] = {}
        self.alive: list = []  # every operand stays alive, so no id is reused while the memo holds it
        self.on = True

    def add(self, kind: str) -> None:
        if self.on:
            self.by_kind[kind] = self.by_kind.get(kind, 0) + 1

    @property
    def flops(self) -> int:
        return sum(n for k, n in self.by_kind.items() if k != "libm")


TALLY = Tally()


def _key(a):
    return ("n", id(a)) if isinstance(a, Counted) else ("c", float(a))


def _const(a) -> bool:
    return not isinstance(a, Counted)


def _value(a) -> float:
    return a.v if isinstance(a, Counted) else float(a)


def _op(kind: str, a, b, value: float, commutes: bool):
    ka, kb = _key(a), _key(b)
    if commutes and kb < ka:
        ka, kb = kb, ka
    key = (kind, ka, kb)
    hit = TALLY.memo.get(key)
    if hit is not None:
        return hit
    out = Counted(value)
    TALLY.add(kind)
    TALLY.memo[key] = out
    TALLY.alive += [a, b]
    return out


def _neg(a):
    if _const(a):
        return -a
    key = ("neg", id(a))
    hit = TALLY.memo.get(key)
    if hit is None:
        hit = TALLY.memo[key] = Counted(-a.v)
        TALLY.alive.append(a)
    return hit


def add(a, b):
    if _const(a) and _const(b):
        return a + b
    if _const(b) and b == 0:
        return a
    if _const(a) and a == 0:
        return b
    return _op("add", a, b, _value(a) + _value(b), True)


def sub(a, b):
    if _const(a) and _const(b):
        return a - b
    if _const(b) and b == 0:
        return a
    if _const(a) and a == 0:
        return _neg(b)
    return _op("sub", a, b, _value(a) - _value(b), False)


def mul(a, b):
    if _const(a) and _const(b):
        return a * b
    for x, y in ((a, b), (b, a)):
        if _const(x):
            if x == 1:
                return y
            if x == -1:
                return _neg(y)
            if x == 0:
                return 0.0
    return _op("mul", a, b, _value(a) * _value(b), True)


def div(a, b):
    if _const(a) and _const(b):
        return a / b
    if _const(b) and b == 1:
        return a
    return _op("div", a, b, _value(a) / _value(b), False)


class Counted:
    """A float64 whose arithmetic is counted in TALLY."""

    __slots__ = ("v",)

    def __init__(self, v: float):
        self.v = float(v)

    __add__ = lambda s, o: add(s, o)
    __radd__ = lambda s, o: add(o, s)
    __sub__ = lambda s, o: sub(s, o)
    __rsub__ = lambda s, o: sub(o, s)
    __mul__ = lambda s, o: mul(s, o)
    __rmul__ = lambda s, o: mul(o, s)
    __truediv__ = lambda s, o: div(s, o)
    __rtruediv__ = lambda s, o: div(o, s)
    __neg__ = lambda s: _neg(s)
    __lt__ = lambda s, o: s.v < _value(o)
    __le__ = lambda s, o: s.v <= _value(o)
    __gt__ = lambda s, o: s.v > _value(o)
    __ge__ = lambda s, o: s.v >= _value(o)
    __float__ = lambda s: s.v

    def __bool__(self):
        raise TypeError("a counted value used as a truth value")

    def __repr__(self):
        return f"Counted({self.v!r})"


def _unary(kind: str, f):
    def apply(a):
        if _const(a):
            return f(a)
        key = (f.__name__, id(a))
        hit = TALLY.memo.get(key)
        if hit is None:
            hit = TALLY.memo[key] = Counted(f(a.v))
            TALLY.add(kind)
            TALLY.alive.append(a)
        return hit
    return apply


class Array:
    """A Model's numpy array as the stages index it: a[b, i, c], or a[b, i][c] for the fields of
    3-vectors and 3x3 matrices; float entries are read as Counted values, integer ones as ints."""

    def __init__(self, a, shape: tuple[int, ...] | None = None):
        self.a = None if a is None else np.asarray(a)
        self.shape = self.a.shape if shape is None else shape
        self.cells: dict[tuple, object] = {}
        self.ints = self.a is not None and self.a.dtype.kind in "iub"

    def __getitem__(self, idx):
        idx = idx if isinstance(idx, tuple) else (idx,)
        if len(idx) < len(self.shape):
            return _Row(self, idx)
        if idx not in self.cells:
            if self.a is None:
                raise KeyError(f"read of {idx} before any write")
            raw = self.a[idx]
            self.cells[idx] = int(raw) if self.ints else Counted(raw)
        return self.cells[idx]

    def __setitem__(self, idx, value):
        idx = idx if isinstance(idx, tuple) else (idx,)
        self.cells[idx] = value


class _Row:
    def __init__(self, arr: Array, prefix: tuple):
        self.arr, self.prefix = arr, prefix

    def _idx(self, k):
        return self.prefix + (k if isinstance(k, tuple) else (k,))

    def __getitem__(self, k):
        return self.arr[self._idx(k)]

    def __setitem__(self, k, value):
        self.arr[self._idx(k)] = value


def _cast(x, dtype):
    if dtype == "i32":
        return int(math.floor(_value(x))) if _value(x) >= 0 else int(math.ceil(_value(x)))
    return float(bool(x)) if isinstance(x, bool) else x


def _pick(f):
    return lambda *xs: f(xs, key=_value)


CountingTi = types.SimpleNamespace(
    static=lambda x, *xs: (x, *xs) if xs else x,
    ndrange=lambda *ns: itertools.product(*(range(n) for n in ns)),
    sqrt=_unary("sqrt", math.sqrt),
    sin=_unary("libm", math.sin), cos=_unary("libm", math.cos), acos=_unary("libm", math.acos),
    exp=_unary("libm", math.exp),
    floor=lambda x: float(math.floor(_value(x))), ceil=lambda x: float(math.ceil(_value(x))),
    select=lambda c, a, b: a if c else b,
    min=_pick(min), max=_pick(max),
    abs=lambda x: x if _value(x) >= 0 else _neg(x),
    cast=_cast, f64="f64", i32="i32",
    Vector=lambda entries, dt=None: list(entries),
    math=types.SimpleNamespace(nan=math.nan),
)


class CountingPart:
    """stages.Part in plain Python."""

    def __init__(self, n_lo, n_hi, e_lo, e_hi, e_ext, k_lo, k_hi):
        self.n_lo, self.n_hi, self.e_lo, self.e_hi, self.e_ext, self.k_lo, self.k_hi = (
            n_lo, n_hi, e_lo, e_hi, e_ext, k_lo, k_hi)

    def has_node(self, i):
        return self.n_lo <= i < self.n_hi

    def has_element(self, e):
        return self.e_lo <= e < self.e_hi


def rebound(*modules, overrides: dict | None = None) -> types.SimpleNamespace:
    """The ti.funcs of `modules` as plain Python functions sharing one namespace, in which `ti`
    is CountingTi, `Part` is CountingPart and `overrides` replace names."""
    space: dict = {}
    for module in modules:
        space.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    for name, value in list(space.items()):
        inner = getattr(value, "__wrapped__", None)
        if inner is not None and getattr(value, "_is_taichi_function", False):
            if inner.__globals__.get("ti") is None:  # plain Python wrapped as ti.func (model/rotations.py)
                space[name] = inner
            else:
                space[name] = types.FunctionType(inner.__code__, space, name, inner.__defaults__, inner.__closure__)
    space.update(ti=CountingTi, Part=CountingPart, **(overrides or {}))
    return types.SimpleNamespace(**{k: v for k, v in space.items()})


@contextmanager
def counting():
    """A fresh TALLY for the block."""
    global TALLY
    old, TALLY = TALLY, Tally()
    try:
        yield TALLY
    finally:
        TALLY = old
