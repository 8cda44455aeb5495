"""The stroke of a swimmer, to look at: its shape at evenly spaced phases of its last contraction
period in the head's frame (stroke.png, as the paper draws it in Figs. S3c and S9), and the whole
run in the lab frame with the head's path (swimmer.gif, or swimmer.mp4 where ffmpeg is present).

The head frame has its origin at the head centre, x along the body axis (head first) and y across
it, both in the swimming plane (metrics.body_axes). Lengths are in m in the tables, in mm on the
pictures.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ..io.atomic import Staged
from . import metrics
from .run import SwimmerRun

PHASES = 8
STROKE_COLUMNS = ("phase", "time_s", "rod", "node", "x_m", "y_m")


def phase_records(times_s: np.ndarray, period_s: float, phases: int = PHASES) -> np.ndarray | None:
    """Indices of the records nearest to `phases` evenly spaced times of the last whole period
    (t_end - period to t_end, the last excluded); None when the records span less than a period."""
    times_s = np.asarray(times_s, dtype=float)
    if times_s.size < 2 or times_s[-1] - times_s[0] < period_s * (1.0 - 1e-9):
        return None
    wanted = times_s[-1] - period_s + period_s * np.arange(phases) / phases
    return np.abs(times_s[None, :] - wanted[:, None]).argmin(axis=1)


def in_head_frame(positions_m: np.ndarray, head: slice, centre_m: np.ndarray) -> np.ndarray:
    """(K, N, 2) in-plane coordinates of every node in the head's frame, from (K, N, 3) lab positions
    and the (K, 3) head centre."""
    forward, across = metrics.body_axes(positions_m[:, head.start].copy(), positions_m[:, head.stop - 1].copy())
    rel = positions_m - centre_m[:, None, :]
    return np.stack([np.einsum("knc,kc->kn", rel, forward), np.einsum("knc,kc->kn", rel, across)], axis=-1)


def stroke_table(run: SwimmerRun, phases: int = PHASES) -> pd.DataFrame:
    """One row per node and phase of the last period, in the head's frame (STROKE_COLUMNS; empty when
    the run kept no node records or is shorter than one period)."""
    if run.positions_m is None:
        return pd.DataFrame(columns=list(STROKE_COLUMNS))
    picks = phase_records(run.times_s, 1.0 / run.design.muscle_frequency_hz, phases)
    if picks is None:
        return pd.DataFrame(columns=list(STROKE_COLUMNS))
    xy = in_head_frame(run.positions_m[picks], run.rod_slices["head"], run.head_m[picks])
    rows = []
    for k, r in enumerate(picks):
        for name, sl in run.rod_slices.items():
            for node in range(sl.stop - sl.start):
                rows.append((k, float(run.times_s[r]), name, node, *map(float, xy[k, sl.start + node])))
    return pd.DataFrame(rows, columns=list(STROKE_COLUMNS))


def _width(rod: str) -> float:
    return 2.5 if rod.startswith(("head", "leg", "muscle")) else 1.2


def draw_stroke(ax, table: pd.DataFrame, title: str = "") -> None:
    """The shapes of a stroke table on a matplotlib axis, one colour per phase, in mm."""
    from matplotlib import colormaps

    phases = sorted(table["phase"].unique())
    cmap = colormaps["viridis"]
    for k in phases:
        colour = cmap(k / max(1, len(phases) - 1))
        for j, (rod, nodes) in enumerate(table[table["phase"] == k].groupby("rod", sort=False)):
            nodes = nodes.sort_values("node")
            ax.plot(nodes["x_m"] * 1e3, nodes["y_m"] * 1e3, color=colour, lw=_width(str(rod)),
                    label=f"{k}/{len(phases)} T" if j == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("along the body, head first (mm)")
    ax.set_ylabel("across the body (mm)")
    ax.set_title(title or f"stroke: {len(phases)} phases of the last period, head frame")
    ax.legend(fontsize=6, loc="best", title="phase", title_fontsize=6)


def draw_tail_detail(ax, table: pd.DataFrame, rod: str = "tail0") -> None:
    """One tail's shapes at every phase, across the body relative to its mean base position (µm)
    against along the body (mm): the bending wave that the equal-aspect picture is too flat to show."""
    from matplotlib import colormaps

    tail = table[table["rod"] == rod]
    phases = sorted(tail["phase"].unique())
    base = tail[tail["node"] == 0]["y_m"].mean()
    cmap = colormaps["viridis"]
    for k in phases:
        nodes = tail[tail["phase"] == k].sort_values("node")
        ax.plot(nodes["x_m"] * 1e3, (nodes["y_m"] - base) * 1e6, color=cmap(k / max(1, len(phases) - 1)), lw=1.2)
    ax.set_xlabel("along the body, head first (mm)")
    ax.set_ylabel(f"{rod} across the body (µm)")
    ax.set_title(f"{rod}, across the body magnified")


def plot_stroke(run: SwimmerRun, fh) -> None:
    """stroke.png: the shapes at PHASES phases of the last period, in the head's frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.2))
    FigureCanvasAgg(fig)
    whole, detail = fig.subplots(1, 2)
    table = stroke_table(run)
    draw_stroke(whole, table)
    draw_tail_detail(detail, table)
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=120)


def animation_writer() -> tuple[str, object]:
    """('mp4', an ffmpeg writer) where matplotlib finds ffmpeg, else ('gif', its pillow writer)."""
    from matplotlib import animation

    if animation.writers.is_available("ffmpeg"):
        return "mp4", animation.FFMpegWriter(fps=20)
    return "gif", animation.PillowWriter(fps=20)


def write_animation(run: SwimmerRun, out_dir: str | Path, staged: Staged, max_frames: int = 200) -> Path | None:
    """OUT/swimmer.gif (or .mp4), staged with the run's other files: every rod in the lab frame,
    the head's path so far drawn behind it, at most max_frames frames evenly spread over the
    records; None without two node records. Rendered in a temporary folder first."""
    if run.positions_m is None or run.times_s.size < 2:
        return None
    from matplotlib.animation import FuncAnimation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kind, writer = animation_writer()
    path = Path(out_dir) / f"swimmer.{kind}"
    frames = np.unique(np.linspace(0, run.times_s.size - 1, min(max_frames, run.times_s.size)).round().astype(int))
    xy = run.positions_m[:, :, :2] * 1e3
    head = run.head_m[:, :2] * 1e3
    fig = Figure(figsize=(6.0, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    lo, hi = np.nanmin(xy, axis=(0, 1)), np.nanmax(xy, axis=(0, 1))
    pad = 0.05 * float(max(hi - lo))
    ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), xlabel="x (mm)", ylabel="y (mm)")
    ax.set_aspect("equal")
    path_line, = ax.plot([], [], color="0.6", lw=0.8)
    lines = {name: ax.plot([], [], lw=_width(name))[0] for name in run.rod_slices}
    label = ax.set_title("")

    def draw(r: int):
        path_line.set_data(head[: r + 1, 0], head[: r + 1, 1])
        for name, sl in run.rod_slices.items():
            lines[name].set_data(xy[r, sl, 0], xy[r, sl, 1])
        label.set_text(f"t = {run.times_s[r]:.3f} s")
        return [path_line, label, *lines.values()]

    with tempfile.TemporaryDirectory() as scratch:
        rendered = Path(scratch) / path.name
        FuncAnimation(fig, draw, frames=frames, blit=False).save(str(rendered), writer=writer)
        return staged.write(path, lambda fh: fh.write(rendered.read_bytes()))


def write_pictures(run: SwimmerRun, out_dir: str | Path, staged: Staged, animate: bool = False) -> dict[str, Path]:
    """stroke.png (where the records span a period) and, with animate, the animation, in out_dir,
    staged with the run's other files; an older run's stroke or animation is removed with them, so
    none describes another run."""
    out = Path(out_dir)
    written = {}
    for stale in ("stroke.png", "swimmer.gif", "swimmer.mp4"):
        staged.remove(out / stale)
    if phase_records(run.times_s, 1.0 / run.design.muscle_frequency_hz) is not None and run.positions_m is not None:
        written["stroke"] = staged.write(out / "stroke.png", lambda fh: plot_stroke(run, fh))
    if animate:
        movie = write_animation(run, out, staged)
        if movie is not None:
            written["animation"] = movie
    return written
