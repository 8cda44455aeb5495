"""The kernels' backend (taichi_rods/runtime/backend.py): Taichi or its fork quadrants, chosen by
TAICHI_RODS_BACKEND, imported in one module only, and recorded with every result."""
import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from taichi_rods.runtime import backend
from taichi_rods.runtime import provenance
from taichi_rods.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def _imports_a_backend(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
            [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
        if any(n.split(".")[0] in backend.BACKENDS for n in names):
            return True
    return False


def test_only_the_backend_module_imports_taichi_or_quadrants():
    """No module names either in an import statement; backend.py imports the chosen one by name."""
    code = [p for folder in ("taichi_rods", "validation", "reports", "benchmarks") for p in (ROOT / folder).rglob("*.py")]
    assert [str(p.relative_to(ROOT)) for p in code if _imports_a_backend(p)] == []
    assert "importlib.import_module(NAME)" in (ROOT / "taichi_rods" / "runtime" / "backend.py").read_text()


def test_unset_picks_the_first_installed_and_names_are_normalised(monkeypatch):
    assert backend.choose(None) == backend.choose("") == next(b for b in backend.BACKENDS if backend.installed(b))
    monkeypatch.setattr(backend, "installed", lambda name: True)
    assert backend.choose(" Quadrants ") == "quadrants" and backend.choose("TAICHI") == "taichi"
    assert backend.choose(None) == "taichi"  # the default install when both are there


def test_an_unknown_or_missing_backend_is_refused_by_the_variable_with_the_allowed_values(monkeypatch):
    with pytest.raises(InputError, match=r"TAICHI_RODS_BACKEND: got 'cuda'; allowed: taichi, quadrants"):
        backend.choose("cuda")
    monkeypatch.setattr(backend, "installed", lambda name: name == "taichi")
    with pytest.raises(InputError, match=r"TAICHI_RODS_BACKEND: got 'quadrants', but quadrants is not installed; "
                                         r"pip install \"taichi-rods\[quadrants\]\", or set TAICHI_RODS_BACKEND=taichi"):
        backend.choose("quadrants")
    monkeypatch.setattr(backend, "installed", lambda name: False)
    with pytest.raises(InputError, match="TAICHI_RODS_BACKEND: unset, and neither taichi nor quadrants is installed"):
        backend.choose(None)


def test_a_bad_choice_stops_the_import_of_the_kernels_with_the_variable_named():
    env = {**os.environ, backend.ENV: "tpu"}
    done = subprocess.run([sys.executable, "-c", "import taichi_rods.solver.kernels"], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    assert "InputError: TAICHI_RODS_BACKEND: got 'tpu'; allowed: taichi, quadrants" in done.stderr


def test_results_record_the_backend_that_ran():
    from taichi_rods.solver import kernels

    prov = provenance.collect()
    assert prov["backend"] == {"name": backend.NAME, "version": prov["packages"][backend.NAME]}
    assert kernels.ti is backend.ti and backend.ti.__name__ == backend.NAME
