"""The code's arrows point down: the solver core (taichi_rods) imports neither the validation cases,
the reports nor the benchmarks, which sit above it; they reach the command line as plugins."""
from __future__ import annotations

import ast
from importlib.metadata import entry_points
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ABOVE = ("taichi_rods_validation", "taichi_rods_reports", "taichi_rods_benchmarks", "validation", "reports",
         "benchmarks")


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_core_imports_nothing_above_it():
    offenders = {str(p.relative_to(ROOT)): sorted(m for m in imported_modules(p) if m.split(".")[0] in ABOVE)
                 for p in (ROOT / "taichi_rods").rglob("*.py")}
    assert not {p: m for p, m in offenders.items() if m}


def test_swimmer_and_tracking_are_not_imported_by_the_solver():
    """The solver's modules (taichi_rods/*.py but the command line) import neither the swimmer
    application nor the tracking post-processing."""
    for p in (ROOT / "taichi_rods").glob("*.py"):
        if p.name == "cli.py":
            continue
        mods = imported_modules(p)
        text = p.read_text()
        assert not any(m.startswith(("taichi_rods.swimmer", "taichi_rods.tracking")) for m in mods), p.name
        assert "from .swimmer" not in text and "from .tracking" not in text, p.name


def test_plugins_are_registered_and_named_uniquely():
    plugins = {e.name: e.value for e in entry_points(group="taichi_rods.commands")}
    assert plugins == {"validate": "taichi_rods_validation.cli:validate", "report": "taichi_rods_reports.cli:report",
                       "bench": "taichi_rods_benchmarks.cli:bench"}
    import taichi_rods_validation.cli as v
    assert Path(v.__file__).resolve() == ROOT / "validation" / "cli.py"
