"""Files a swimmer run leaves: trajectory CSV, JSON summary, a picture, and the `simulate` command.

trajectory.csv columns: time_s, head_x_m, head_y_m, head_z_m, tail<k>_tip_x_m ... (and
leg_deflection_m in the full model). summary.json: the measured summary (units in the keys), the
design as given, provenance. trajectory.png: the head's path and the swimmer at the end.
stroke.png, and with --animate swimmer.gif or .mp4: stroke.py. All written atomically.
"""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

import click
import numpy as np
import pandas as pd

from ..io import strict_json
from ..runtime import interrupts
from ..io.atomic import Staged, remove_leftovers
from ..runtime.threads import check_threads
from ..io.out_folder import check_not_overwritten, check_out
from ..io.folder_lock import FolderLock
from ..checks import positive
from ..errors import InputError, InstabilityError
from . import stroke
from .design import SwimmerDesign, check_field
from .run import SwimmerBatch, SwimmerRun, tail_properties


def trajectory_table(run: SwimmerRun) -> pd.DataFrame:
    cols = {"time_s": run.times_s}
    for i, axis in enumerate("xyz"):
        cols[f"head_{axis}_m"] = run.head_m[:, i]
    for k in range(run.tail_tips_m.shape[1]):
        for i, axis in enumerate("xyz"):
            cols[f"tail{k}_tip_{axis}_m"] = run.tail_tips_m[:, k, i]
        cols[f"tail{k}_thrust_n"] = np.einsum("rk,rk->r", run.tail_force_n[:, k], run.body_forward)
    if run.leg_deflection_m is not None:
        cols["leg_deflection_m"] = run.leg_deflection_m
    return pd.DataFrame(cols)


def plot_trajectory(run: SwimmerRun, fh) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.0))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    p = (run.head_m - run.head_m[0]) * 1e6
    ax1.plot(p[:, 0], p[:, 1], lw=0.8)
    ax1.set_xlabel("head x (um)")
    ax1.set_ylabel("head y (um)")
    ax1.set_title("head centre path")
    ax1.set_aspect("equal", adjustable="datalim")
    for name, sl in run.rod_slices.items():
        xy = run.final_positions_m[sl, :2] * 1e3
        ax2.plot(xy[:, 0], xy[:, 1], lw=2.5 if name.startswith(("head", "leg", "muscle")) else 1.0, label=name)
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x (mm)")
    ax2.set_ylabel("y (mm)")
    ax2.set_title(f"swimmer at t = {run.times_s[-1]:.3g} s" if run.times_s.size else "swimmer")
    ax2.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=120)


OUTPUT_NAMES = ("trajectory.csv", "design.toml", "trajectory.png", "stroke.png", "swimmer.gif", "swimmer.mp4",
                "summary.json", "checkpoint.npz")


def write_run(run: SwimmerRun, out_dir: str | Path, extra: dict | None = None,
              files: dict | None = None, animate: bool = False) -> dict[str, Path]:
    """trajectory.csv, design.toml, trajectory.png, stroke.png (and with animate the animation) and,
    last, summary.json in out_dir (after `files`, {path: write(fh)}, e.g. the checkpoint), staged
    (atomic.Staged): nothing is replaced until every file is written, so a write that fails leaves
    the earlier run whole. Then the older summary goes first and the new one comes last: a summary
    is only ever beside the files of its own run. A picture needs two records (the stroke one
    period of them); an older run's picture is removed when this one has none."""
    from ..runtime.provenance import collect

    out = Path(out_dir)
    paths = {"csv": out / "trajectory.csv", "json": out / "summary.json", "png": out / "trajectory.png",
             "design": out / "design.toml"}
    csv_text = trajectory_table(run).to_csv(index=False, float_format="%.10g")
    doc = {"summary": run.summary, "design": run.design.to_dict(), "provenance": collect(), **(extra or {})}
    with Staged() as staged:
        for path, write in (files or {}).items():
            staged.write(path, write)
        staged.remove(paths["json"])  # an older run's summary must not describe the new files
        staged.write(paths["csv"], lambda fh: fh.write(csv_text.encode()))
        staged.write(paths["design"], lambda fh: fh.write(run.design.to_toml().encode()))
        if run.times_s.size > 1:
            staged.write(paths["png"], lambda fh: plot_trajectory(run, fh))
        else:
            staged.remove(paths["png"])
        paths.update(stroke.write_pictures(run, out, staged, animate))
        staged.write(paths["json"], lambda fh: fh.write(strict_json.dumps(doc, indent=2).encode()))
        staged.commit()
    return paths


@click.command("simulate")
@click.argument("design_file", type=click.Path(dir_okay=False, path_type=Path), required=False)
@click.option("--duration", "duration_s", type=float, default=None, help="Simulated time in s (default: run.duration_s).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("swimmer"),
              show_default=True, help="Output folder.")
@click.option("--resume", is_flag=True, help="Continue from OUT/checkpoint.npz of the same design.")
@click.option("--checkpoint-every", "checkpoint_every_s", type=float, default=60.0, show_default=True,
              help="Wall seconds between checkpoints.")
@click.option("--threads", type=int, default=None, help="CPU threads (default: all cores).")
@click.option("--arch", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--animate", is_flag=True, help="Also write OUT/swimmer.gif (swimmer.mp4 where ffmpeg is present): "
              "the swimmer in the lab frame with the head's path.")
@click.option("--integrator", type=click.Choice(["verlet", "implicit"]), default=None,
              help="Override run.integrator: verlet (the paper's scheme) or implicit (BDF2; steps set by the "
                   "motion, run.implicit_steps_per_period per contraction period).")
def simulate_command(design_file: Path | None, duration_s: float | None, out_dir: Path, resume: bool,
                     checkpoint_every_s: float, threads: int | None, arch: str, animate: bool = False,
                     integrator: str | None = None) -> None:
    """Simulate one swimmer design (a TOML file; no file: the paper's two-tail swimmer).

    Exit status: 0 done, 1 unstable (the records up to the instability are written) or a write
    failed (the earlier run is left whole), 2 bad input or --out in use by another run, 130
    interrupted by Ctrl-C, 143 by SIGTERM (what was computed is written; resume with --resume)."""
    from rich.console import Console

    console = Console(stderr=True, highlight=False)

    def say(text: str, style: str | None = None) -> None:  # plain text: nothing in it is markup
        console.print(text, style=style, markup=False, emoji=False, soft_wrap=True)

    lock = FolderLock(out_dir, "simulate")
    try:
        sys.exit(_simulate(say, console, design_file, duration_s, out_dir, resume, checkpoint_every_s, threads, arch,
                           lock, animate, integrator))
    except KeyboardInterrupt:  # before the run started (building, compiling) or while writing
        say(interrupts.stopped_by(), "yellow")
        sys.exit(interrupts.exit_code())
    finally:
        lock.release()


def _simulate(say, console, design_file, duration_s, out_dir, resume, checkpoint_every_s, threads, arch,
              lock: FolderLock, animate: bool = False, integrator: str | None = None) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    try:
        design = SwimmerDesign.from_toml(design_file) if design_file else SwimmerDesign()
        if integrator is not None:
            design = design.replace(run_integrator=integrator)
        if duration_s is not None:
            check_field("run.duration_s", duration_s, label="--duration")
        positive("--checkpoint-every", checkpoint_every_s, unit="s")
        check_threads(threads)
        check_out(out_dir)
        lock.acquire()
        check_not_overwritten(out_dir, OUTPUT_NAMES, [design_file] if design_file else [])
        remove_leftovers(out_dir, OUTPUT_NAMES)
        batch = SwimmerBatch(design, duration_s=duration_s, arch=arch, threads=threads)
        checkpoint = out_dir / "checkpoint.npz"
        if resume:
            batch.load_checkpoint(checkpoint)
    except (InputError, RuntimeError) as exc:  # RuntimeError: no CUDA device for --arch cuda
        say(f"error: {exc}", "red")
        return 2
    say(f"{design.swimmer_model} model, {design.swimmer_tail_count} tail(s), "
        f"Sp = {tail_properties(design)['sperm_number']:.3g}, {batch.integrator}, dt = {batch.dt_s:.3g} s, "
        f"{batch.n_steps:,} steps to t = {batch.n_steps * batch.dt_s:.4g} s")
    unstable = None
    with Progress(TextColumn("simulating"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                  TextColumn("t = {task.fields[t]:.4g} s"), TimeElapsedColumn(), TimeRemainingColumn(),
                  console=console) as bar:
        task = bar.add_task("run", total=1.0, t=batch.sim.state.time_s)
        try:
            done = batch.run(progress=lambda f, t: bar.update(task, completed=f, t=t), checkpoint=checkpoint,
                             checkpoint_every_s=checkpoint_every_s, final_checkpoint=False)
        except InstabilityError as exc:
            done, unstable = False, exc
    run = batch.results()[0]
    with interrupts.DeferredInterrupt() as late:  # a signal now waits until the files are whole
        try:
            # the last checkpoint is staged with the results (never one of an unstable state)
            paths = write_run(run, out_dir, files=None if unstable else {checkpoint: batch.write_checkpoint},
                              animate=animate)
        except OSError as exc:
            kept = ("the files there before are left as they were" if batch.checkpoint_time_s is None else
                    f"the files there before are left as they were, but for {checkpoint.name}, which holds this run "
                    f"at t = {batch.checkpoint_time_s:.4g} s (--resume goes on from there)")
            say(f"error: cannot write the results to {out_dir} ({exc.strerror or exc}); {kept}", "red")
            return 1
    s = run.summary
    v = s.get("velocity_m_per_s")
    state = "unstable: kept " if unstable else "interrupted: kept " if not done else "done: "
    say(state + f"{s['simulated_time_s']:.4g} s simulated in {s['wall_time_s']:.1f} s; velocity "
        + (f"{v * 1e6:.4g} um/s" if v is not None else f"n/a ({s.get('velocity_note')})")
        + f", Sp {s['sperm_number']:.3g}")
    for p in paths.values():
        if p.exists():
            say(f"wrote {p}")
    if unstable is not None:
        say(f"error: {unstable}", "red")
        return 1
    if batch.checkpoint_error is not None:
        exc = batch.checkpoint_error
        say(f"error: cannot write a checkpoint to {checkpoint} during the run ({exc.strerror or exc}); the "
            "results and the last checkpoint are written", "red")
        return 1
    if not done:
        say(f"{interrupts.stopped_by()}; resume with: "
            + shlex.join(resume_command(design_file, out_dir, duration_s, integrator)))
        return interrupts.exit_code()
    if late.requested:
        say(f"{interrupts.stopped_by()} while the files were written; they were finished first")
        return interrupts.exit_code()
    return 0


def resume_command(design_file: Path | None, out_dir: Path, duration_s: float | None,
                   integrator: str | None = None) -> list[str]:
    """The command line that continues an interrupted run to the same end."""
    cmd = ["taichi-rods", "simulate", *([str(design_file)] if design_file else []), "--out", str(out_dir), "--resume"]
    return (cmd + (["--duration", repr(duration_s)] if duration_s is not None else [])
            + (["--integrator", integrator] if integrator is not None else []))
