"""`taichi-rods validate`: run the validation cases (registered with the command line as a plugin)."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from taichi_rods_validation.catalog import CASES


@click.command()
@click.option("--case", "cases", multiple=True, type=click.Choice(list(CASES)), metavar="CASE",
              help=f"Case to run (repeatable); all by default: {', '.join(CASES)}.")
@click.option("--profile", type=click.Choice(["fast", "paper"]), default="fast", show_default=True,
              help="fast: CI settings; paper: the paper's discretisation (50 elements, ...) at 0.9 x the "
                   "stable time step (--dt-s 1e-7 for the paper's own step).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder for <case>.json and CSV tables.")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores; with --scheduler, "
              "Taichi threads per worker).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run each case as a Dask task: local:N (N worker processes here) or tcp://HOST:PORT (a running "
                   "cluster); needs taichi-rods[dask]. Default: every case in this process.")
@click.option("--dt-s", "dt_s", type=float, default=None, metavar="SECONDS",
              help="Run every case at exactly this time step, e.g. 1e-7 (the paper's) with --profile paper, "
                   "instead of 0.9 x the stable estimate; refused above a case's stable estimate (the "
                   "convergence case keeps its own steps). Default: the profile's.")
@click.option("--integrator", type=click.Choice(["verlet", "implicit"]), default="verlet", show_default=True,
              help="verlet: the paper's scheme (the viscous cases also run the implicit integrator beside it and "
                   "check the two agree); implicit: every case but the frequency response (in vacuum) runs BDF2 "
                   "alone.")
def validate(cases: tuple[str, ...], profile: str, out_dir: Path, threads: int | None, scheduler: str | None,
             dt_s: float | None, integrator: str = "verlet") -> None:
    """Run validation cases, print their checks, exit non-zero if any check fails.

    Exit status: 0 every check passed, 1 a check failed or a case could not run, 2 bad input or
    OUT in use by another run, 130 interrupted by Ctrl-C, 143 by SIGTERM (the cases finished are
    kept)."""
    from taichi_rods.runtime.threads import check_threads
    from taichi_rods.io.out_folder import check_out
    from taichi_rods.errors import InputError
    from taichi_rods.io.folder_lock import FolderLock
    from taichi_rods_validation.runner import run_cases

    lock = FolderLock(out_dir, "validate")
    try:
        if dt_s is not None and not 1e-12 <= dt_s <= 1e-3:  # also refuses NaN
            raise InputError(f"--dt-s: got {dt_s!r} s; allowed range 1e-12..1e-3 s")
        check_threads(threads)
        check_out(out_dir)  # before any work, as simulate and sweep do
        lock.acquire()
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    try:
        code = run_cases(list(cases) or None, profile, out_dir, threads, scheduler=scheduler, dt_s=dt_s,
                         integrator=integrator)
    finally:
        lock.release()
    sys.exit(code)
