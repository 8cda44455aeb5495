"""taichi-rods: batched Cosserat rods on Taichi (Aydin et al., PNAS 2019; Gazzola et al. 2018).

The public API, importable from here: `Rod`, `System`, `Model`, `State`, `Simulator`, the
waveforms (`Zero`, `Sine`, `Triangle`, `Tabulated`, `GaussianPulseTrain`), `InputError` and
`InstabilityError`. The layers below it, each importing only those under it:

- `taichi_rods.model`: the static description (rods, systems, the frozen Model, the State);
- `taichi_rods.solver`: the step kernels and the Simulator that advances a State;
- `taichi_rods.runtime`: the Taichi backend and its initialisation;
- `taichi_rods.io`: atomic writes, strict JSON, provenance;
- `taichi_rods.paper`: the paper's numbers;
- `taichi_rods.swimmer`, `taichi_rods.tracking`: applications on top.

Names are loaded when first used, so `import taichi_rods` does not start Taichi.
"""
from __future__ import annotations

from importlib import import_module

__version__ = "0.1.0"

_PUBLIC = {
    "Rod": "taichi_rods.model.rod",
    "System": "taichi_rods.model.system",
    "Model": "taichi_rods.model.system",
    "State": "taichi_rods.model.state",
    "Simulator": "taichi_rods.solver.simulator",
    "Waveform": "taichi_rods.model.waveforms",
    "Zero": "taichi_rods.model.waveforms",
    "Sine": "taichi_rods.model.waveforms",
    "Triangle": "taichi_rods.model.waveforms",
    "Tabulated": "taichi_rods.model.waveforms",
    "GaussianPulseTrain": "taichi_rods.model.waveforms",
    "InputError": "taichi_rods.errors",
    "InstabilityError": "taichi_rods.errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'taichi_rods' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
