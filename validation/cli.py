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
              help="fast: CI settings; paper: the paper's settings where they differ (dt = 1e-7 s, ...).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results"),
              show_default=True, help="Folder for <case>.json and CSV tables.")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
def validate(cases: tuple[str, ...], profile: str, out_dir: Path, threads: int | None) -> None:
    """Run validation cases, print their checks, exit non-zero if any check fails."""
    from taichi_rods_validation.runner import run_cases

    sys.exit(run_cases(list(cases) or None, profile, out_dir, threads))
