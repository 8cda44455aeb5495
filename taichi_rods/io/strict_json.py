"""Strict JSON out: every file this project writes is standard JSON, so a missing or undefined
number (NaN, inf) is written as null, never as the bare NaN / Infinity that json.dumps allows."""
from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def plain(obj: Any) -> Any:
    """obj with numpy scalars and arrays made Python values and non-finite floats made None."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        return plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs) -> str:
    """json.dumps of plain(obj), refusing anything that is still not strict JSON."""
    return json.dumps(plain(obj), allow_nan=False, **kwargs)
