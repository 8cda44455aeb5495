"""Run validation cases (the catalog's, each a validation/case.py Case run by run_case) with a
progress display, print their checks, return an exit code."""
from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from taichi_rods.runtime import interrupts
from taichi_rods_validation.case import Case, run_case
from taichi_rods_validation.catalog import CASES
from taichi_rods_validation.result import CaseResult


def load_case(name: str) -> Case:
    """The Case a catalog entry names (its module's CASE, whose name must be the entry's)."""
    if name not in CASES:
        raise SystemExit(f"--case: unknown case {name!r}; allowed: {', '.join(CASES)}")
    case = getattr(importlib.import_module(CASES[name]), "CASE", None)
    if not isinstance(case, Case) or case.name != name:
        raise TypeError(f"{CASES[name]}: expected CASE = Case(name={name!r}, ...), got {case!r:.80}")
    return case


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


def run_cases(names: list[str] | None, profile: str, out_dir: Path, threads: int | None = None,
              arch: str = "cpu", scheduler: str | None = None, dt_s: float | None = None,
              integrator: str = "verlet") -> int:
    """Run the named cases (all by default) into out_dir on `arch`; 0 if every check passed, else 1.
    (The swimmer cases build their batches on the CPU whatever `arch` is.) With a Dask scheduler
    (local:N or tcp://HOST:PORT) each case is one task on a worker (validation/distributed.py)."""
    cases = [load_case(n) for n in (names or list(CASES))]
    console = Console() if sys.stdout.isatty() else Console(width=200)  # logs: don't truncate names
    results: list[CaseResult] = []
    failed_to_run: list[str] = []
    log = not console.is_terminal  # a CI log: a plain line as each case starts and ends

    def say(text: str, style: str | None = None) -> None:  # exception texts are not markup
        console.print(text, style=style, markup=False, highlight=False)

    if scheduler is not None:
        return _run_on_dask(scheduler, [c.name for c in cases], profile, out_dir, threads, console, say, dt_s,
                            integrator)
    from taichi_rods import runtime

    runtime.init(arch, threads)

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TextColumn("{task.fields[note]}"), TimeElapsedColumn(), console=console) as bar:
        for case in cases:
            name = case.name
            task = bar.add_task(name, total=1.0, note="")
            t0 = time.perf_counter()
            if log:
                say(f"{name}: started")
            try:
                result = run_case(case, profile, out_dir,
                                  lambda frac, note, task=task: bar.update(task, completed=frac, note=note), dt_s=dt_s,
                                  integrator=integrator)
            except KeyboardInterrupt:
                say(f"{name}: {interrupts.stopped_by()}; results written so far are kept in {out_dir}", "yellow")
                return interrupts.exit_code()
            except Exception as exc:  # a case that crashes is a failed case, the others still run
                say(f"{name}: {type(exc).__name__}: {exc}" + (f" (after {time.perf_counter() - t0:.0f} s)" if log else ""),
                    "red")
                failed_to_run.append(name)
                continue
            bar.update(task, completed=1.0, note=f"{time.perf_counter() - t0:.0f} s")
            if log:
                say(f"{name}: {'passed' if result.passed else 'FAILED'} in {time.perf_counter() - t0:.0f} s")
            results.append(result)
    print_checks(console, results)
    ok = all(r.passed for r in results) and not failed_to_run
    console.print(f"results in {out_dir}: " + ("[green]all checks passed[/]" if ok else "[red]some checks failed[/]"))
    return 0 if ok else 1


def _run_on_dask(scheduler: str, names: list[str], profile: str, out_dir: Path, threads: int | None, console,
                 say, dt_s: float | None = None, integrator: str = "verlet") -> int:
    """run_cases with each case a Dask task; the same checks table and exit codes (2: bad
    --scheduler, 130 or 143: interrupted by Ctrl-C or SIGTERM, the cases finished kept)."""
    from taichi_rods.errors import InputError
    from taichi_rods_validation.distributed import run_cases_on_dask

    results: dict[str, CaseResult] = {}
    failed_to_run: list[str] = []
    t0 = time.perf_counter()
    say(f"{len(names)} case(s) as Dask tasks on {scheduler}: {', '.join(names)}")

    def on_done(name: str, result: CaseResult | None, error: BaseException | None) -> None:
        elapsed = f"{time.perf_counter() - t0:.0f} s"
        if error is not None:  # a case that crashes is a failed case, the others still run
            say(f"{name}: {type(error).__name__}: {error} (after {elapsed})", "red")
            failed_to_run.append(name)
        else:
            results[name] = result
            say(f"{name}: {'passed' if result.passed else 'FAILED'} ({result.wall_time_s:.0f} s on its worker; "
                f"{len(results) + len(failed_to_run)}/{len(names)} done after {elapsed})")

    try:
        run_cases_on_dask(scheduler, names, profile, out_dir, threads, say, on_done, dt_s=dt_s, integrator=integrator)
    except InputError as exc:
        say(f"error: {exc}", "red")
        return 2
    except KeyboardInterrupt:
        say(f"{interrupts.stopped_by()}; the cases finished are kept in {out_dir}", "yellow")
        return interrupts.exit_code()
    ordered = [results[n] for n in names if n in results]
    print_checks(console, ordered)
    ok = all(r.passed for r in ordered) and not failed_to_run
    console.print(f"results in {out_dir}: " + ("[green]all checks passed[/]" if ok else "[red]some checks failed[/]"))
    return 0 if ok else 1
