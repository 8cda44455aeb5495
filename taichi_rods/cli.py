"""The `taichi-rods` command: validate, report, bench, simulate, drift-correct."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import click

from validation.catalog import CASES

# Taichi prints a banner to stdout when imported; stdout is for results and messages
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Batched Cosserat rod simulation for biohybrid swimmers, validated against the PNAS 2019 model."""


@main.command()
@click.option("--case", "cases", multiple=True, type=click.Choice(list(CASES)), metavar="CASE",
              help=f"Case to run (repeatable); all by default: {', '.join(CASES)}.")
@click.option("--profile", type=click.Choice(["fast", "paper"]), default="fast", show_default=True,
              help="fast: CI settings; paper: the paper's settings where they differ (dt = 1e-7 s, ...).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder for <case>.json and CSV tables.")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
def validate(cases: tuple[str, ...], profile: str, out_dir: Path, threads: int | None) -> None:
    """Run validation cases, print their checks, exit non-zero if any check fails."""
    from validation.runner import run_cases

    sys.exit(run_cases(list(cases) or None, profile, out_dir, threads))


@main.command()
@click.option("--results", "results_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder of validation results.")
@click.option("--bench", "bench_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="JSON written by `taichi-rods bench` (optional).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: the results folder).")
def report(results_dir: Path, bench_file: Path | None, out_dir: Path | None) -> None:
    """Write comparison.html and comparison.pdf from a results folder."""
    from reports.build import build_report
    from reports.load import inside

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


@main.command()
@click.option("--threads", type=int, multiple=True, help="Thread counts to measure (repeatable; default 1 and 2).")
@click.option("--arch", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--quick", is_flag=True, help="Few steps and repeats: proves the workloads run.")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path), default=Path("results/bench.json"),
              show_default=True)
@click.option("--batch", "batches", type=int, multiple=True,
              help="Measure only the batch of 50-element tails at this size (repeatable), and --rod-elements.")
@click.option("--rod-elements", type=int, multiple=True,
              help="Measure only the single rod with this many elements (repeatable), and --batch.")
@click.option("--ours-only", is_flag=True, help="Leave PyElastica out (e.g. batches it would take minutes to build).")
def bench(threads: tuple[int, ...], arch: str, quick: bool, out_file: Path, batches: tuple[int, ...],
          rod_elements: tuple[int, ...], ours_only: bool) -> None:
    """Time-step throughput of taichi_rods and PyElastica on the same workloads."""
    from benchmarks.runner import run_bench

    sys.exit(run_bench(list(threads) or [1, 2], arch, quick, out_file, list(batches), list(rod_elements), ours_only))


def _add_commands() -> None:
    from .drift_correction import drift_correct_command
    from .swimmer_output import simulate_command

    main.add_command(drift_correct_command)
    main.add_command(simulate_command)


_add_commands()

if __name__ == "__main__":
    main()
