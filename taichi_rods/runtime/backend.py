"""The language the kernels are written in, and the one module that imports it: Taichi 1.7.4
(`taichi`, the default install) or its maintained fork quadrants (the same language renamed;
`pip install "taichi-rods[quadrants]"`). Everything else takes `ti` from here.

TAICHI_RODS_BACKEND (read at import) chooses: "taichi" or "quadrants"; unset or empty, taichi
if it is installed, else quadrants. A chosen backend that is not installed, or any other value,
is refused with an InputError that names the variable and the allowed values.
"""
from __future__ import annotations

import importlib
import importlib.util
import os
from importlib import metadata

from ..errors import InputError

ENV = "TAICHI_RODS_BACKEND"
BACKENDS = ("taichi", "quadrants")  # in order of preference when ENV is unset; module = distribution
EXTRAS = {"taichi": "taichi-rods", "quadrants": "taichi-rods[quadrants]"}  # what installs each


def installed(name: str) -> bool:
    """Whether the backend's package can be imported here (without importing it)."""
    return importlib.util.find_spec(name) is not None


def choose(requested: str | None) -> str:
    """The backend for a value of TAICHI_RODS_BACKEND (None or empty: the first installed)."""
    allowed = f"allowed: {', '.join(BACKENDS)} (or unset: the first of them installed)"
    name = (requested or "").strip().lower()
    if not name:
        for candidate in BACKENDS:
            if installed(candidate):
                return candidate
        raise InputError(f"{ENV}: unset, and neither taichi nor quadrants is installed; "
                         f"install taichi-rods (taichi) or taichi-rods[quadrants]")
    if name not in BACKENDS:
        raise InputError(f"{ENV}: got {requested!r}; {allowed}")
    if not installed(name):
        others = [b for b in BACKENDS if b != name and installed(b)]
        hint = f", or set {ENV}={others[0]} (installed)" if others else ""
        raise InputError(f"{ENV}: got {requested!r}, but {name} is not installed; pip install "
                         f"\"{EXTRAS[name]}\"{hint}; {allowed}")
    return name


NAME = choose(os.environ.get(ENV))
if NAME == "quadrants":  # quadrants prints its banner unless told not to, as the CLI tells Taichi
    quiet = os.environ.get("ENABLE_TAICHI_HEADER_PRINT")
    if quiet is not None:
        os.environ.setdefault("ENABLE_QUADRANTS_HEADER_PRINT", quiet)
ti = importlib.import_module(NAME)
VERSION = metadata.version(NAME)


def describe() -> dict[str, str]:
    """{"name": ..., "version": ...} of the backend in use, for provenance records."""
    return {"name": NAME, "version": VERSION}
