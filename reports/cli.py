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
    """Write comparison.html and comparison.pdf from a results folder."""
    from taichi_rods_reports.build import build_report
    from taichi_rods_reports.load import inside

    if not results_dir.is_dir():
        click.echo(f"error: --results {results_dir}: no such folder; run `taichi-rods validate --out "
                   f"{results_dir}` first", err=True)
        sys.exit(2)
    if not any(p.name != "bench.json" for p in results_dir.glob("*.json")):
        click.echo(f"error: --results {results_dir}: no case results (<case>.json) in it; run "
                   f"`taichi-rods validate --out {results_dir}` first", err=True)
        sys.exit(2)
    if bench_file is None:
        try:
            bench_file = inside(results_dir, "bench.json")
        except (OSError, ValueError):
            bench_file = None
    html, pdf = build_report(results_dir, bench_file, out_dir or results_dir)
    click.echo(f"wrote {html}\nwrote {pdf}")
