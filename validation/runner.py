"""Run validation cases with a progress display, print their checks, return an exit code."""
from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from validation.result import CaseResult

CASES = {
    "frequency-response": "validation.frequency_response",
    "table-s3": "validation.table_s3",
    "muscle-leg-deflection": "validation.muscle_leg_deflection",
    "sperm-collapse": "validation.sperm_collapse",
    "tail-count": "validation.tail_count",
    "actuation-amplitude": "validation.actuation_amplitude",
    "single-tail-trajectory": "validation.single_tail_trajectory",
}


def case_module(name: str):
    if name not in CASES:
        raise SystemExit(f"--case: unknown case {name!r}; allowed: {', '.join(CASES)}")
    return importlib.import_module(CASES[name])


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def print_checks(console: Console, results: list[CaseResult]) -> None:
    table = Table(title="Validation checks")
    for col in ("case", "check", "unit", "paper", "reference", "ours", "rel. error", "tol.", ""):
        table.add_column(col)
    for r in results:
        for c in r.checks:
            table.add_row(r.case, c.name, c.unit, _fmt(c.paper_value), _fmt(c.reference_value), _fmt(c.value),
                          f"{c.rel_error:.2%}", f"{c.tolerance:.2%}",
                          "[green]pass[/]" if c.passed else "[red]FAIL[/]")
    console.print(table)


def run_cases(names: list[str] | None, profile: str, out_dir: Path, threads: int | None = None) -> int:
    """Run the named cases (all by default) into out_dir; 0 if every check passed, else 1."""
    from taichi_rods import runtime

    modules = [(n, case_module(n)) for n in (names or list(CASES))]
    runtime.init("cpu", threads)
    console = Console() if sys.stdout.isatty() else Console(width=200)  # logs: don't truncate names
    results: list[CaseResult] = []
    failed_to_run: list[str] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TextColumn("{task.fields[note]}"), TimeElapsedColumn(), console=console) as bar:
        for name, module in modules:
            task = bar.add_task(name, total=1.0, note="")
            t0 = time.perf_counter()
            try:
                result = module.run(profile, out_dir,
                                    lambda frac, note, task=task: bar.update(task, completed=frac, note=note))
            except KeyboardInterrupt:
                console.print(f"[yellow]{name}: interrupted; results written so far are kept in {out_dir}[/]")
                return 130
            except Exception as exc:  # a case that crashes is a failed case, the others still run
                console.print(f"[red]{name}: {type(exc).__name__}: {exc}[/]")
                failed_to_run.append(name)
                continue
            bar.update(task, completed=1.0, note=f"{time.perf_counter() - t0:.0f} s")
            results.append(result)
    print_checks(console, results)
    ok = all(r.passed for r in results) and not failed_to_run
    console.print(f"results in {out_dir}: " + ("[green]all checks passed[/]" if ok else "[red]some checks failed[/]"))
    return 0 if ok else 1
