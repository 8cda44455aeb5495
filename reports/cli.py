"""`taichi-rods report`: the comparison report from a results folder (a command line plugin)."""
from __future__ import annotations

import sys
from pathlib import Path

import click


@click.command()
@click.option("--results", "results_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder of validation results.")
@click.option("--bench", "bench_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="JSON written by `taichi-rods bench` (optional).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: the results folder).")
def report(results_dir: Path, bench_file: Path | None, out_dir: Path | None) -> None:
    """Write comparison.html and comparison.pdf from a results folder.

    Exit status: 0 written, 1 a write failed (the earlier report is left whole), 2 bad input or
    OUT in use by another run."""
    from taichi_rods.io.atomic import remove_leftovers
    from taichi_rods.io.out_folder import check_not_overwritten, check_out
    from taichi_rods.errors import InputError
    from taichi_rods.io.folder_lock import FolderLock
    from taichi_rods_reports.build import OUTPUT_NAMES, build_report
    from taichi_rods_reports.load import inside

    out = out_dir or results_dir
    lock = FolderLock(out, "report")
    try:
        if not results_dir.is_dir():
            raise InputError(f"--results {results_dir}: no such folder; run `taichi-rods validate --out "
                             f"{results_dir}` first")
        if not any(p.name != "bench.json" for p in results_dir.glob("*.json")):
            raise InputError(f"--results {results_dir}: no case results (<case>.json) in it; run "
                             f"`taichi-rods validate --out {results_dir}` first")
        check_out(out)  # before any work
        lock.acquire()
        check_not_overwritten(out, OUTPUT_NAMES, [bench_file])
        remove_leftovers(out, OUTPUT_NAMES)  # of a report killed while writing; the lock says none is now
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    try:
        if bench_file is None:
            try:
                bench_file = inside(results_dir, "bench.json")
            except (OSError, ValueError):
                bench_file = None
        html, pdf = build_report(results_dir, bench_file, out)
    except OSError as exc:
        click.echo(f"error: cannot write the report to {out} ({exc.strerror or exc}); the report there before is "
                   "left as it was", err=True)
        sys.exit(1)
    finally:
        lock.release()
    click.echo(f"wrote {html}\nwrote {pdf}")
