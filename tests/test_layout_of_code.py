"""The code's arrows point down: the solver core (taichi_rods) imports neither the validation cases,
the reports nor the benchmarks, which sit above it; they reach the command line as plugins."""
from __future__ import annotations

import ast
from importlib.metadata import entry_points
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the core's layers, lowest first: a layer imports only those before it (and the top-level
# errors and checks, which import nothing of the project)
LAYERS = ("io", "runtime", "paper", "model", "solver")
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


def core_modules():
    """The core's modules below the applications: its top level (but the command line) and its layers."""
    top = [p for p in (ROOT / "taichi_rods").glob("*.py") if p.name != "cli.py"]
    return top + [p for layer in LAYERS for p in (ROOT / "taichi_rods" / layer).rglob("*.py")]


def test_swimmer_and_tracking_are_not_imported_by_the_solver():
    """The core's modules import neither the swimmer application nor the tracking post-processing."""
    for p in core_modules():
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


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "taichi_rods" and parts[1] in LAYERS else None


def absolute_imports(path: Path) -> set[str]:
    """Every module `path` imports from the project, relative imports resolved."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.add(mod)
            names.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n.startswith("taichi_rods")}


def test_each_layer_imports_only_the_layers_below_it():
    offenders = {}
    for i, layer in enumerate(LAYERS):
        allowed = set(LAYERS[: i + 1])
        for p in (ROOT / "taichi_rods" / layer).rglob("*.py"):
            bad = sorted(m for m in absolute_imports(p) if layer_of(m) not in allowed | {None}
                         or m.startswith(("taichi_rods.swimmer", "taichi_rods.tracking", "taichi_rods.cli")))
            if bad:
                offenders[str(p.relative_to(ROOT))] = bad
    assert not offenders


def test_the_core_top_level_holds_at_most_eight_modules():
    assert len(list((ROOT / "taichi_rods").glob("*.py"))) <= 8


def test_the_public_api_is_importable_from_the_package():
    code = ("import sys, taichi_rods as t; assert 'taichi' not in sys.modules; "
            "print(t.__version__, t.Simulator.__name__, t.System.__name__, t.Model.__name__, t.Rod.__name__, "
            "t.State.__name__, t.Sine.__name__, t.InputError.__name__, t.InstabilityError.__name__)")
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout.splitlines()[-1]
    from importlib.metadata import version
    assert out.split()[:2] == [version("taichi-rods"), "Simulator"]
    assert out.split()[2:] == ["System", "Model", "Rod", "State", "Sine", "InputError", "InstabilityError"]
