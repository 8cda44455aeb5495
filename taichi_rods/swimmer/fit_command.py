"""`taichi-rods fit`: the command line of swimmer/fit.py, with its progress display."""
from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("design_file", type=click.Path(dir_okay=False, path_type=Path), required=False)
@click.option("--track", "track_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A tracked head trajectory: drift-correct's *_corrected.csv (its x_cor, y_cor are used) or any "
                   "t, x, y CSV with units in the column names (time_s, x_um, ...).")
@click.option("--target", "targets", multiple=True, metavar="COLUMN=VALUE[+-SIGMA]",
              help="A summary observable to match, SI (e.g. velocity_m_per_s=8.5e-7+-2e-8; without SIGMA, 1% of "
                   "VALUE). Repeatable. Use --track or --target.")
@click.option("--free", "frees", multiple=True, metavar="SECTION.FIELD=LOW:HIGH",
              help="A real-valued design field to fit and its bounds, in its SI unit (repeatable; required).")
@click.option("--start", "starts", multiple=True, metavar="SECTION.FIELD=VALUE",
              help="Where a free field starts (default: the design's value), within its bounds.")
@click.option("--window", default=None, metavar="T0:T1",
              help="Fit the track's samples in this time window, data seconds (default: all; give the steady one).")
@click.option("--drive-peak", "drive_peak_s", type=float, default=None, metavar="T",
              help="Data time (s) at which one contraction peaks: the drive's phase is then given, not fitted.")
@click.option("--max-evaluations", type=int, default=40, show_default=True,
              help="At most this many launches of 1 + n_free designs.")
@click.option("--scheduler", default=None, metavar="local:N|tcp://HOST:PORT",
              help="Run each launch as a Dask task (as taichi-rods sweep does); the results are the same.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("fit"),
              show_default=True, help="Output folder (finished evaluations are kept in OUT/points/ and reused).")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
@click.option("--arch", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
def fit(design_file, track_file, targets, frees, starts, window, drive_peak_s, max_evaluations, scheduler, out_dir,
        threads, arch) -> None:
    """Fit free fields of a swimmer design (a TOML file; none: the paper's swimmer) to a tracked
    head trajectory or to measured summary observables (bounded least squares).

    Writes fit.json (best values, standard errors, correlations, residuals, cost, every
    evaluation), fit.csv (data against the fitted model), fit.png and design-fitted.toml to OUT.
    Exit status: 0 done, 1 the model failed (unstable, no value) or a write failed, 2 bad input or
    OUT in use by another run, 130 interrupted by Ctrl-C, 143 by SIGTERM (finished evaluations are
    kept; run the same command again to go on)."""
    from .sweep_command import consoles, run_locked

    console, errors, say = consoles()
    command = ["taichi-rods", "fit", *([str(design_file)] if design_file else []),
               *([f"--track={track_file}"] if track_file else []), *[f"--target={t}" for t in targets],
               *[f"--free={f}" for f in frees], *[f"--start={s}" for s in starts],
               *([f"--window={window}"] if window else []),
               *(["--drive-peak", repr(drive_peak_s)] if drive_peak_s is not None else []),
               *(["--max-evaluations", str(max_evaluations)] if max_evaluations != 40 else []),
               *(["--scheduler", scheduler] if scheduler is not None else []), "--out", str(out_dir)]
    run_locked(say, out_dir, "fit", command, "finished evaluations",
               lambda lock: _fit(say, console, errors, design_file, track_file, targets, frees, starts, window,
                                 drive_peak_s, max_evaluations, scheduler, out_dir, threads, arch, command, lock))


def parse_inputs(design_file, track_file, targets, frees, starts, window, drive_peak_s, max_evaluations,
                 scheduler, out_dir, threads=None, lock=None):
    """Every input read and checked, before anything compiles: (design, frees, starts, track, targets).
    With a lock (io/folder_lock.py), OUT is taken for this run once it is known to be writable."""
    import math

    from ..io.atomic import remove_leftovers
    from ..io.out_folder import check_not_overwritten, check_out
    from ..runtime.threads import check_threads
    from ..errors import InputError
    from ..tracking.drift_correction import parse_window
    from .design import SwimmerDesign
    from .fit import OUTPUT_NAMES, check_box, fit_design
    from .fit_inputs import load_track, parse_frees, parse_starts, parse_targets

    design = SwimmerDesign.from_toml(design_file) if design_file else SwimmerDesign()
    if (track_file is None) == (not targets):
        raise InputError("give --track TRACK.csv or --target COLUMN=VALUE[+-SIGMA] (one of the two)")
    target_list = parse_targets(targets)
    free_list = parse_frees(frees)
    start_values = parse_starts(starts, free_list, design)
    if max_evaluations < 1:
        raise InputError(f"--max-evaluations: got {max_evaluations}; allowed: an integer >= 1")
    if drive_peak_s is not None and not math.isfinite(drive_peak_s):
        raise InputError(f"--drive-peak: got {drive_peak_s!r}; expected a finite time in s")
    if drive_peak_s is not None and track_file is None:
        raise InputError("--drive-peak: gives the phase of a track; use it with --track")
    if window is not None and track_file is None:
        raise InputError("--window: selects a track's samples; use it with --track")
    track = None
    if track_file is not None:
        track = load_track(track_file, 1.0 / design.muscle_frequency_hz,
                           None if window is None else parse_window(window, "--window"))
    check_box(fit_design(design, track, drive_peak_s is not None), free_list, start_values)
    if scheduler is not None:
        from .scheduler import parse_scheduler

        parse_scheduler(scheduler)
    check_threads(threads)
    check_out(out_dir)
    if lock is not None:
        lock.acquire()
    check_not_overwritten(out_dir, OUTPUT_NAMES, [design_file, track_file])
    remove_leftovers(out_dir, OUTPUT_NAMES)
    return design, free_list, start_values, track, target_list


def _fit(say, console, errors, design_file, track_file, targets, frees, starts, window, drive_peak_s,
         max_evaluations, scheduler, out_dir, threads, arch, command, lock) -> int:
    from ..errors import InputError
    from .fit import FitError, run_fit
    from .sweep_command import progress_bar, progress_lines

    try:
        design, free_list, start_values, track, target_list = parse_inputs(
            design_file, track_file, targets, frees, starts, window, drive_peak_s, max_evaluations, scheduler,
            out_dir, threads, lock)
    except InputError as exc:
        say(f"error: {exc}", "red", errors)
        return 2
    what = (f"track {track_file} ({track.times_s.size} samples over {track.span_s:.4g} s)" if track is not None
            else f"{len(target_list)} target(s)")
    say(f"fitting {', '.join(f.name for f in free_list)} to {what}; {1 + len(free_list)} designs per launch")
    done = progress_bar(console, "fitting") if console.is_terminal else progress_lines(say, "fit")
    with done as progress:
        try:
            result = run_fit(design, free_list, start_values, out_dir, track=track, targets=target_list,
                             drive_peak_s=drive_peak_s, scheduler=scheduler, progress=progress, say=say,
                             threads=threads, arch=arch, max_launches=max_evaluations, command=command)
        except InputError as exc:  # a launch refused (e.g. run.dt_s above its stable estimate)
            say(f"error: {exc}", "red", errors)
            return 2
        except FitError as exc:
            say(f"error: {exc}", "red", errors)
            return 1
        except RuntimeError as exc:  # no CUDA device for --arch cuda; the Dask cluster lost a launch
            say(f"error: {exc}", "red", errors)
            return 1
        except OSError as exc:
            say(f"error: cannot write the results to {out_dir}: {exc}", "red", errors)
            return 1
    for name, value in result.best.items():
        se = result.standard_errors.get(name)
        say(f"{name} = {value:.6g}" + (f" +- {se:.3g}" if se is not None else ""))
    if result.optimizer.get("status") == 0:
        say(f"warning: not converged within --max-evaluations {max_evaluations}; the values are the best point "
            "reached (run again with more to go on from the stored evaluations)", "yellow", errors)
    if result.unconstrained:
        say("warning: the data do not constrain " + ", ".join(result.unconstrained)
            + " (a nearly singular Jacobian, or a standard error larger than the bounds)", "yellow", errors)
    say(("interrupted: " if result.interrupted else "done: ") + f"cost {result.cost:.6g}; ran {result.ran} "
        f"design(s) in {result.launches} launch(es), the rest were stored already; {result.optimizer['message']}")
    for p in result.paths.values():
        if Path(p).exists():
            say(f"wrote {p}")
    return 130 if result.interrupted else 0
