"""`taichi-rods bench`: time-step throughput beside PyElastica (a command line plugin)."""
from __future__ import annotations

import sys
from pathlib import Path

import click


@click.command()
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
@click.option("--flagellum", is_flag=True,
              help="Measure only PyElastica's muscular flagellum (workload 7), and --batch and --rod-elements.")
def bench(threads: tuple[int, ...], arch: str, quick: bool, out_file: Path, batches: tuple[int, ...],
          rod_elements: tuple[int, ...], ours_only: bool, flagellum: bool) -> None:
    """Time-step throughput of taichi_rods and PyElastica on the same workloads."""
    from taichi_rods_benchmarks.runner import run_bench

    sys.exit(run_bench(list(threads) or [1, 2], arch, quick, out_file, list(batches), list(rod_elements), ours_only,
                       flagellum))
