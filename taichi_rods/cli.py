"""The `taichi-rods` command: validate, report, bench, simulate, sweep, drift-correct."""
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


@main.command()
@click.argument("design_file", type=click.Path(dir_okay=False, path_type=Path), required=False)
@click.option("--vary", "varies", multiple=True, metavar="SECTION.FIELD=SPEC",
              help="A design field and its values: START:STOP:N (N points, linear) or V1,V2,... (repeatable: "
                   "the full grid).")
@click.option("--maximize", "maximize_column", default=None, metavar="COLUMN",
              help="Refine the best grid point along each float field varied (bounded scalar search), e.g. "
                   "velocity_m_per_s; writes optimum.json.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler for the batches (not available yet: batches run in this process).")
@click.option("--batch-size", type=int, default=None, help="At most this many points per launch (default: all "
              "compatible points in one).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("sweep"),
              show_default=True, help="Output folder (finished points are kept in OUT/points/ and skipped on a rerun).")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
@click.option("--arch", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
def sweep(design_file: Path | None, varies: tuple[str, ...], maximize_column: str | None, scheduler: str | None,
          batch_size: int | None, out_dir: Path, threads: int | None, arch: str) -> None:
    """Sweep design fields of a swimmer design (a TOML file; none: the paper's swimmer) over a grid.

    Writes sweep.csv (one row per point), sweep.png and sweep.json to OUT. Exit status: 0 done,
    1 a write failed, 2 bad input, 130 interrupted (finished points are kept; run the same
    command again to go on)."""
    import shlex

    from rich.console import Console

    console = Console(highlight=False)
    errors = Console(stderr=True, highlight=False)

    def say(text: str, style: str | None = None, to=console) -> None:  # plain text: nothing in it is markup
        to.print(text, style=style, markup=False, emoji=False, soft_wrap=True)

    command = ["taichi-rods", "sweep", *([str(design_file)] if design_file else []),
               *[f"--vary={v}" for v in varies], *(["--maximize", maximize_column] if maximize_column else []),
               *(["--batch-size", str(batch_size)] if batch_size else []), "--out", str(out_dir)]
    try:
        code = _sweep(say, console, errors, design_file, varies, maximize_column, scheduler, batch_size, out_dir,
                      threads, arch, command)
    except KeyboardInterrupt:  # while reading inputs or writing the files
        say("interrupted", "yellow")
        code = 130
    if code == 130:
        say("finished points are kept in " + str(out_dir / "points") + "; go on with: " + shlex.join(command))
    sys.exit(code)


def _sweep(say, console, errors, design_file, varies, maximize_column, scheduler, batch_size, out_dir, threads,
           arch, command) -> int:
    from .atomic import check_writable_folder, remove_leftovers
    from .errors import InputError
    from .swimmer_design import SwimmerDesign
    from .sweep import OUTPUT_NAMES, check_maximize, grid, parse_axes, run_sweep, split_batches

    try:
        design = SwimmerDesign.from_toml(design_file) if design_file else SwimmerDesign()
        axes = parse_axes(varies)
        check_maximize(maximize_column, axes)
        if batch_size is not None and batch_size < 1:
            raise InputError(f"--batch-size: got {batch_size}; allowed: an integer >= 1")
        grid(design, axes)  # every point validated before anything compiles
        try:
            check_writable_folder(out_dir)
        except OSError as exc:
            raise InputError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})") from None
        remove_leftovers(out_dir, OUTPUT_NAMES)
    except InputError as exc:
        say(f"error: {exc}", "red", errors)
        return 2
    if scheduler is not None:
        say(f"note: --scheduler {scheduler}: only in-process runs are available until the Dask scheduler lands; "
            "running every batch in this process")
    done = _progress_bar(console) if console.is_terminal else _progress_lines(say)
    with done as progress:
        try:
            result = run_sweep(design, axes, out_dir, maximize_column=maximize_column, progress=progress,
                               max_size=batch_size, arch=arch, threads=threads, say=say, command=command)
        except InputError as exc:  # a batch refused (e.g. run.dt_s above its stable estimate)
            say(f"error: {exc}", "red", errors)
            return 2
        except RuntimeError as exc:  # e.g. no CUDA device for --arch cuda
            say(f"error: {exc}", "red", errors)
            return 2
        except OSError as exc:
            say(f"error: cannot write the results to {out_dir}: {exc}", "red", errors)
            return 1
    counts = ", ".join(f"{n} {k}" for k, n in result.frame["status"].value_counts().items())
    say(("interrupted: " if result.interrupted else "done: ") + f"{len(result.points)} point(s) ({counts}); ran "
        f"{result.ran} in {result.launches} launch(es), the rest were finished already")
    opt = result.optimum
    if opt is not None and opt.value is not None:
        fields = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in opt.fields.items())
        say(f"optimum: {maximize_column} = {opt.value:.6g} at {fields} (best grid point {opt.grid_value:.6g})")
    for p in result.paths.values():
        say(f"wrote {p}")
    return 130 if result.interrupted else 0


class _progress_lines:
    """Plain progress lines (stdout not a terminal): one per tenth of the sweep, and as each
    launch starts and ends."""

    def __init__(self, say):
        self.say, self.last, self.batch = say, -1, None

    def __enter__(self):
        return self

    def __call__(self, fraction: float, text: str) -> None:
        step, batch = int(fraction * 10), text.partition("t = ")[0]
        if step > self.last or batch != self.batch or text.endswith("done"):
            self.last, self.batch = step, batch
            self.say(f"sweep {100 * fraction:5.1f}%  {text}")

    def __exit__(self, *exc):
        return False


class _progress_bar:
    """A rich progress bar over the whole sweep."""

    def __init__(self, console):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(TextColumn("sweeping"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                            TextColumn("{task.fields[text]}"), TimeElapsedColumn(), console=console)
        self.task = None

    def __enter__(self):
        self.bar.__enter__()
        self.task = self.bar.add_task("sweep", total=1.0, text="")
        return self

    def __call__(self, fraction: float, text: str) -> None:
        self.bar.update(self.task, completed=min(fraction, 1.0), text=text)

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)


def _add_commands() -> None:
    from .drift_correction import drift_correct_command
    from .swimmer_output import simulate_command

    main.add_command(drift_correct_command)
    main.add_command(simulate_command)


_add_commands()

if __name__ == "__main__":
    main()
