"""`taichi-rods sweep`: the command line of swimmer/sweep.py, with its progress display."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import click


@click.command()
@click.argument("design_file", type=click.Path(dir_okay=False, path_type=Path), required=False)
@click.option("--vary", "varies", multiple=True, metavar="SECTION.FIELD=SPEC",
              help="A design field and its values: START:STOP:N (N points, linear) or V1,V2,... (repeatable: "
                   "the full grid).")
@click.option("--maximize", "maximize_column", default=None, metavar="COLUMN",
              help="Refine the best grid point along each float field varied (bounded scalar search), e.g. "
                   "velocity_m_per_s; writes optimum.json.")
@click.option("--scheduler", default=None, metavar="local:N|tcp://HOST:PORT",
              help="Run each batch as a Dask task: local:N starts N worker processes here, tcp://HOST:PORT "
                   "joins a running cluster (needs taichi-rods[dask]; default: every batch in this process). "
                   "The results are the same.")
@click.option("--batch-size", type=int, default=None, help="At most this many points per launch (default: all "
              "compatible points in one).")
@click.option("--step-spread", default=None, metavar="RATIO|cost",
              help="Cut batches by time step, since a launch runs at its smallest member's step: RATIO (>= 1) "
                   "keeps the largest step a point would run at alone within RATIO times the smallest (a "
                   "sweep over tail length: 1.25 ran the validation sweeps in 1.6-1.9x fewer system-steps); "
                   "'cost' makes the cuts with the least estimated wall time on 2 cores, counting that "
                   "launches of 8 or more reduced swimmers run in the lane kernel (what the validation "
                   "sweeps use). Default: no cut.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("sweep"),
              show_default=True, help="Output folder (finished points are kept in OUT/points/ and skipped on a rerun).")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
@click.option("--arch", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--integrator", type=click.Choice(["verlet", "implicit"]), default=None,
              help="Override run.integrator of the design: verlet (the paper's scheme) or implicit (BDF2).")
def sweep(design_file: Path | None, varies: tuple[str, ...], maximize_column: str | None, scheduler: str | None,
          batch_size: int | None, step_spread: float | None, out_dir: Path, threads: int | None, arch: str,
          integrator: str | None = None) -> None:
    """Sweep design fields of a swimmer design (a TOML file; none: the paper's swimmer) over a grid.

    Writes sweep.csv (one row per point), sweep.png and sweep.json to OUT. Exit status: 0 done,
    1 a write failed (the earlier files are left whole) or the Dask cluster lost a batch, 2 bad
    input (a grid of more than 10,000 points included) or OUT in use by another run, 130
    interrupted by Ctrl-C, 143 by SIGTERM (finished points are kept; run the same command again to
    go on)."""
    console, errors, say = consoles()
    command = ["taichi-rods", "sweep", *([str(design_file)] if design_file else []),
               *[f"--vary={v}" for v in varies], *(["--maximize", maximize_column] if maximize_column else []),
               *(["--batch-size", str(batch_size)] if batch_size else []),
               *(["--step-spread", str(step_spread)] if step_spread is not None else []),
               *(["--scheduler", scheduler] if scheduler is not None else []),
               *(["--integrator", integrator] if integrator is not None else []), "--out", str(out_dir)]
    run_locked(say, out_dir, "sweep", command, "finished points",
               lambda lock: _sweep(say, console, errors, design_file, varies, maximize_column, scheduler, batch_size,
                                   step_spread, out_dir, threads, arch, command, lock, integrator))


def run_locked(say, out_dir: Path, name: str, command: list[str], kept: str, body) -> None:
    """Exit with body(lock)'s status, OUT's lock (io/folder_lock.py) released however it ends; an
    interrupt while reading inputs or writing files is 130 or 143, and an interrupted run says how
    to go on (what it kept is in OUT/points/)."""
    import shlex

    from ..runtime import interrupts
    from ..io.folder_lock import FolderLock

    lock = FolderLock(out_dir, name)
    try:
        code = body(lock)
    except KeyboardInterrupt:
        say(interrupts.stopped_by(), "yellow")
        code = interrupts.exit_code()
    finally:
        lock.release()
    if code in (130, 143):
        say(f"{kept} are kept in {out_dir / 'points'}; go on with: {shlex.join(command)}")
    sys.exit(code)


def consoles():
    """(stdout console, stderr console, say): say(text, style=None, to=stdout) prints plain text,
    nothing in it taken as markup."""
    from rich.console import Console

    console = Console(highlight=False)
    errors = Console(stderr=True, highlight=False)

    def say(text: str, style: str | None = None, to=console) -> None:
        to.print(text, style=style, markup=False, emoji=False, soft_wrap=True)
    return console, errors, say


def _sweep(say, console, errors, design_file, varies, maximize_column, scheduler, batch_size, step_spread, out_dir,
           threads, arch, command, lock, integrator=None) -> int:
    from ..runtime import interrupts
    from ..io.atomic import remove_leftovers
    from ..runtime.threads import check_threads
    from ..io.out_folder import check_not_overwritten, check_out
    from ..errors import InputError
    from .design import SwimmerDesign
    from .sweep import OUTPUT_NAMES, check_grid, check_maximize, count_points, parse_axes, run_sweep

    try:
        design = SwimmerDesign.from_toml(design_file) if design_file else SwimmerDesign()
        if integrator is not None:
            design = design.replace(run_integrator=integrator)
        axes = parse_axes(varies)
        check_maximize(maximize_column, axes)
        if batch_size is not None and batch_size < 1:
            raise InputError(f"--batch-size: got {batch_size}; allowed: an integer >= 1")
        step_spread = _step_spread(step_spread)
        if scheduler is not None:
            from .scheduler import parse_scheduler

            parse_scheduler(scheduler)  # the form, and Dask installed, before anything starts
        check_threads(threads)
        if count_points(axes) > 1000:  # counted before any point is built; checking each takes a while
            say(f"checking the {count_points(axes):,} points of the grid", to=errors)
        check_grid(design, axes)  # every point validated before anything compiles
        check_out(out_dir)
        lock.acquire()
        check_not_overwritten(out_dir, OUTPUT_NAMES, [design_file])
        remove_leftovers(out_dir, OUTPUT_NAMES)
    except InputError as exc:
        say(f"error: {exc}", "red", errors)
        return 2
    done = progress_bar(console) if console.is_terminal else progress_lines(say)
    with done as progress:
        try:
            result = run_sweep(design, axes, out_dir, maximize_column=maximize_column, progress=progress,
                               max_size=batch_size, step_spread=step_spread, arch=arch, threads=threads, say=say,
                               command=command, scheduler=scheduler)
        except InputError as exc:  # a batch refused (e.g. run.dt_s above its stable estimate)
            say(f"error: {exc}", "red", errors)
            return 2
        except RuntimeError as exc:  # e.g. no CUDA device for --arch cuda; the Dask cluster lost a batch
            import shlex

            from .scheduler import SchedulerError

            say(f"error: {exc}", "red", errors)
            if isinstance(exc, SchedulerError):
                say("go on with: " + shlex.join(command))
                return 1
            return 2
        except OSError as exc:
            say(f"error: cannot write the results to {out_dir} ({exc.strerror or exc}); the files there before "
                "are left as they were", "red", errors)
            return 1
    counts = ", ".join(f"{n} {k}" for k, n in result.frame["status"].value_counts().items())
    say((f"{interrupts.stopped_by()}: " if result.interrupted else "done: ") + f"{result.n_points} point(s) ({counts}); ran "
        f"{result.ran} in {result.launches} launch(es), the rest were finished already")
    opt = result.optimum
    if opt is not None and opt.value is not None:
        fields = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in opt.fields.items())
        say(f"optimum: {maximize_column} = {opt.value:.6g} at {fields} (best grid point {opt.grid_value:.6g})")
    for p in result.paths.values():
        say(f"wrote {p}")
    return interrupts.exit_code() if result.interrupted else 0


class progress_lines:
    """Plain progress lines (stdout not a terminal): one per tenth of the sweep (or of a fit's
    launch), and as each launch starts and ends."""

    def __init__(self, say, label: str = "sweep"):
        self.say, self.last, self.batch, self.label = say, -1, None, label

    def __enter__(self):
        return self

    def __call__(self, fraction: float, text: str) -> None:
        step, batch = int(fraction * 10), text.partition("t = ")[0]
        if step > self.last or batch != self.batch or text.endswith("done"):
            self.last, self.batch = step, batch
            self.say(f"{self.label} {100 * fraction:5.1f}%  {text}")

    def __exit__(self, *exc):
        return False


class progress_bar:
    """A rich progress bar over the whole sweep (or a fit's launch)."""

    def __init__(self, console, label: str = "sweeping"):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(TextColumn(label), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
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


def _step_spread(text: str | None) -> float | str | None:
    """--step-spread: None, 'cost', or a finite ratio >= 1."""
    from ..errors import InputError

    if text is None or text == "cost":
        return text
    try:
        ratio = float(text)
    except ValueError:
        ratio = math.nan
    if not (math.isfinite(ratio) and ratio >= 1.0):
        raise InputError(f"--step-spread: got {text!r}; allowed: a finite number >= 1, or 'cost'")
    return ratio
