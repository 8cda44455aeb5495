"""The per-case figures, drawn like the paper's from each case's CSV tables. Each figure function is
registered (`draws`) under its case's name in taichi_rods_validation.catalog.CASES, the one list of
cases the loader reads too; a case with no figure function is said so in its section."""
from __future__ import annotations

from typing import Callable

import numpy as np
import pandas as pd

from taichi_rods.swimmer.stroke import STROKE_COLUMNS, draw_stroke, draw_tail_detail
from taichi_rods_validation.catalog import CASES
from taichi_rods_validation.paper import paper_entry

from .model import Figure, Para
from .plotting import UM, new_figure, png, scale, styled

Drawer = Callable[[pd.DataFrame], list[Figure]]
# case name (a key of taichi_rods_validation.catalog.CASES) -> [(columns its table needs, figure function)]
FIGURES: dict[str, list[tuple[tuple[str, ...], Drawer]]] = {}
OPTIONAL: set[Drawer] = set()  # figures of tables that results written before them lack: no error line then


def draws(case: str, *columns: str, optional: bool = False) -> Callable[[Drawer], Drawer]:
    """Register a figure function for the catalog's case `case`, drawn from the first of the case's
    tables that has all of `columns` (with optional, a case without such a table gets a note, not an
    error); a name the catalog does not know is refused at import."""
    if case not in CASES:
        raise ValueError(f"figure function for {case!r}: not a case of taichi_rods_validation.catalog.CASES "
                         f"({', '.join(CASES)})")

    def register(draw: Drawer) -> Drawer:
        FIGURES.setdefault(case, []).append((tuple(columns), draw))
        if optional:
            OPTIONAL.add(draw)
        return draw
    return register


def cases_without_figures() -> list[str]:
    """The catalog's cases no figure function is registered for (their tables are plotted generically)."""
    return [case for case in CASES if case not in FIGURES]


def _label(value) -> str:
    try:
        return f"{float(value):g}"
    except (TypeError, ValueError):
        return str(value)


@draws("frequency-response", "length_m", "frequency_hz", "base_amplitude_m", "tip_amplitude_m",
       "analytic_tip_amplitude_m")
def _frequency_response(df: pd.DataFrame) -> list[Figure]:
    fig, (ax,) = new_figure()
    for i, (length, g) in enumerate(df.groupby("length_m", sort=True)):
        g, colour = g.sort_values("frequency_hz"), f"C{i % 10}"
        ax.plot(g["frequency_hz"], g["analytic_tip_amplitude_m"] * UM, "-", color=colour, lw=1.1)
        ax.plot(g["frequency_hz"], g["tip_amplitude_m"] * UM, "o", color=colour, mfc="none",
                label=f"L = {length * 1e3:g} mm")
    base = df["base_amplitude_m"].dropna()
    if len(base):
        ax.axhline(base.median() * UM, color="0.6", ls=":", lw=0.9, label="base amplitude")
    ax.plot([], [], "ko", mfc="none", label="simulation")
    ax.plot([], [], "k-", lw=1.1, label="analytic")
    ax.set(yscale="log", xlabel="frequency (Hz)", ylabel="tip amplitude (µm)")
    ax.legend(ncol=2)
    return [Figure(png(fig), "Fig. S3b: in-vacuum tip amplitude vs base excitation frequency, one colour per "
                             "tail length; markers: simulation, lines: analytic solution.")]


@draws("table-s3", "case", "time_s", "tip_displacement_m", "reference_tip_displacement_m")
def _table_s3(df: pd.DataFrame) -> list[Figure]:
    cases = sorted(df["case"].dropna().unique(), key=_label)
    fig, axes = new_figure(ncols=max(1, len(cases)), height=3.0)
    panels = {"1": "Fig. S3e", "2": "Fig. S3h"}
    for ax, case in zip(axes, cases):
        g = df[df["case"] == case].sort_values("time_s")
        ax.plot(g["time_s"], g["reference_tip_displacement_m"] * UM, "k--", lw=1.2, label="reference")
        ax.plot(g["time_s"], g["tip_displacement_m"] * UM, "-", color="C3", lw=1.1, label="taichi-rods")
        ax.set(title=f"Case {_label(case)} ({panels.get(_label(case), 'Table S3')})", xlabel="time (s)",
               ylabel="tip displacement (µm)")
        ax.legend()
    return [Figure(png(fig), "Figs. S3e and S3h: tip displacement vs time in Table S3's cases, "
                             "taichi-rods (solid) vs the reference (dashed).")]


@draws("muscle-leg-deflection", "time_s", "leg_deflection_m")
def _leg_deflection(df: pd.DataFrame) -> list[Figure]:
    fig, (ax,) = new_figure(height=3.0)
    g = df.sort_values("time_s")
    ax.plot(g["time_s"], g["leg_deflection_m"] * UM, "-", color="C0", lw=1.1, label="taichi-rods")
    peak = paper_entry("leg_deflection")
    ax.axhline(peak["value"] * UM, color="k", ls="--", lw=0.9,
               label=f"paper peak {peak['value'] * UM:g} µm ({peak['where']})")
    ax.set(xlabel="time (s)", ylabel="leg deflection (µm)")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2)
    return [Figure(png(fig), "Fig. 3B: leg deflection vs time under the muscle contraction model.")]



@draws("muscular-flagella", "time_s", "com_x_m", "com_y_m", "source", "run")
def _muscular_flagella(df: pd.DataFrame) -> list[Figure]:
    fig, axes = new_figure(nrows=3, height=6.0)
    styles = {"cpp": ("k", "-", 1.6), "pyelastica": ("C1", "--", 1.2)}
    cpp = df[df["source"] == "cpp"].sort_values("time_s")
    for i, (run, g) in enumerate(df.groupby("run", sort=False)):
        g = g.sort_values("time_s")
        source = g["source"].iloc[0]
        colour, ls, lw = styles.get(source, (f"C{(i + 1) % 10}", ":", 1.2))
        label = run if source != "taichi_rods" else f"taichi-rods, {run}"
        for ax, col in zip(axes, ("com_x_m", "com_y_m")):
            ax.plot(g["time_s"], (g[col] - g[col].iloc[0]) * UM, ls, color=colour, lw=lw, label=label)
        if source != "cpp" and len(cpp):
            t = cpp["time_s"][cpp["time_s"] <= g["time_s"].iloc[-1] + 1e-9]
            ours = np.interp(t, g["time_s"], g["com_x_m"] - g["com_x_m"].iloc[0])
            ref = np.interp(t, cpp["time_s"], cpp["com_x_m"] - cpp["com_x_m"].iloc[0])
            axes[2].plot(t, (ours - ref) * UM, ls, color=colour, lw=lw)
    axes[0].set(ylabel="x displacement (µm)")
    axes[1].set(ylabel="y displacement (µm)")
    axes[2].set(xlabel="time (s)", ylabel="x minus C++ (µm)")
    axes[0].legend(loc="lower left", fontsize=6.5)
    return [Figure(png(fig), "PyElastica's muscular flagellum: displacement of the body's middle node, the C++ "
                             "Elastica's data (the example's own), PyElastica 1.0 and taichi-rods; below, each "
                             "run's x displacement minus the C++ data's.")]

def _per_thickness(ax, df: pd.DataFrame, x: str, factor: float, style: str = "o-", label: str = "",
                   theory: bool = False) -> None:
    """One line per tail thickness (colour), optionally with the theory at the same points (dashed)."""
    for i, (h, g) in enumerate(df.groupby("tail_thickness_m", sort=True)):
        g = g.sort_values(x)
        ax.plot(g[x] * factor, g["velocity_m_per_s"] * UM, style, color=f"C{i % 10}", lw=1.0, mfc="none"
                if style.startswith("s") else None, label=f"{label}h = {h * UM:g} µm")
        if theory and "linear_theory_velocity_m_per_s" in g:
            ax.plot(g[x] * factor, g["linear_theory_velocity_m_per_s"] * UM, "--", color=f"C{i % 10}", lw=0.8)


def _drives(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(judged displacement series, muscle-driven series); a table without a drive column is judged."""
    if "drive" not in df.columns:
        return df, df.iloc[0:0]
    judged = df["drive"] == "displacement"
    return df[judged], df[~judged]


@draws("sperm-collapse", "tail_thickness_m", "tail_length_m", "sperm_number", "velocity_m_per_s")
def _sperm_collapse(df: pd.DataFrame) -> list[Figure]:
    judged, muscle = _drives(df)
    fig, axes = new_figure(ncols=2 if len(muscle) else 1, width=7.2, height=3.4)
    ax = axes[0]
    _per_thickness(ax, judged, "sperm_number", 1.0, theory=True)
    if "linear_theory_velocity_m_per_s" in judged:
        ax.plot([], [], "k--", lw=0.8, label="small-amplitude theory")
    peak, sp = paper_entry("peak_velocity_simulation"), paper_entry("sperm_number_at_peak")
    exp = paper_entry("peak_velocity_experiment")
    ax.plot(sp["value"], peak["value"] * UM, "*", ms=11, color="k", label=f"paper simulation, {peak['value'] * UM:g} µm/s")
    ax.plot(sp["value"], exp["value"] * UM, "P", ms=8, color="0.45", label=f"paper experiment, {exp['value'] * UM:g} µm/s")
    ax.set(title="paper's actuation: 20 µm base displacement", xlabel="sperm number Sp", ylabel="velocity (µm/s)")
    ax.legend()
    if len(muscle):
        ax = axes[1]
        for name, style in (("muscle-leg-tip", "o-"), ("muscle-heave-only", "s:")):
            part = muscle[muscle["drive"] == name]
            if len(part):
                _per_thickness(ax, part, "sperm_number", 1.0, style=style, label=f"{name.split('-', 1)[1]}, ",
                               theory=True)
        ax.set(title="muscle-driven scaffold (prediction)", xlabel="sperm number Sp", ylabel="velocity (µm/s)")
        ax.legend(fontsize=6)
    return [Figure(png(fig), "Fig. S10: double-tail swimming velocity vs sperm number, one colour per tail "
                             "thickness. Left, judged against the paper: tail bases displaced by 20 µm (the paper's "
                             "input for its Sp analysis); the star and cross are the paper's peak. "
                   + ("Right: this project's prediction for the muscle-driven scaffold (bases moved and turned as "
                      "the leg tips, or moved only). " if len(muscle) else "")
                   + "Dashed: small-amplitude theory at the same points (validation/linear_theory.py).")]


@draws("sperm-collapse", *STROKE_COLUMNS, optional=True)
def _sperm_collapse_stroke(df: pd.DataFrame) -> list[Figure]:
    fig, (ax, detail) = new_figure(ncols=2, width=7.2, height=3.4)
    draw_stroke(ax, df, "stroke of the fastest swimmer, head frame")
    draw_tail_detail(detail, df)
    about = ""
    if {"swimmer_tail_thickness_m", "swimmer_tail_length_m", "swimmer_sperm_number"} <= set(df.columns):
        first = df.iloc[0]
        about = (f" ({first['swimmer_tail_thickness_m'] * UM:g} µm thick, {first['swimmer_tail_length_m'] * 1e3:.3g} "
                 f"mm long tails, Sp {first['swimmer_sperm_number']:.2f})")
    return [Figure(png(fig), "Beside Fig. S10: the stroke of the judged series' fastest swimmer" + about + ": its "
                             "head and tails at 8 phases of its last contraction period, in the head's frame "
                             "(x along the body, head first), as the paper draws the stroke in Figs. S3c and S9; right, one "
                             "tail with its displacement across the body magnified.")]


@draws("tail-count", "design", "drive", "tail_thickness_m", "tail_length_m", "velocity_m_per_s",
       "head_lateral_amplitude_m")
def _tail_count(df: pd.DataFrame) -> list[Figure]:
    judged, muscle = _drives(df)
    fig, (ax,) = new_figure()
    for name, style in (("double tail", "o-"), ("single tail", "s--")):
        part = judged[judged["design"] == name]
        if len(part):
            _per_thickness(ax, part, "tail_length_m", 1e3, style=style, label=f"{name}, ")
    ax.set(yscale="log", xlabel="tail length (mm)", ylabel="velocity (µm/s)")
    ax.legend(fontsize=6, ncol=2)
    out = [Figure(png(fig), "Fig. S4: swimming velocity vs tail length of the double-tail (circles) and the "
                            "single-tail (squares) design, one colour per tail thickness; tail bases displaced by "
                            "20 µm.")]
    ref = muscle if len(muscle) else judged.iloc[0:0]
    if len(ref):
        fig, axes = new_figure(ncols=2, height=3.0)
        names = [str(d) for d in ref["design"]]
        for ax, column, label in ((axes[0], "velocity_m_per_s", "velocity (µm/s)"),
                                  (axes[1], "head_lateral_amplitude_m", "head lateral amplitude (µm)")):
            ax.bar(names, ref[column] * UM, color=[f"C{i % 10}" for i in range(len(names))], width=0.6)
            ax.set(ylabel=label, xlabel="design")
        out.append(Figure(png(fig), "Fig. 3D: swimming velocity and head lateral amplitude of the muscle-driven "
                                    "reference scaffold (1 mm tails) with two tails and with one (prediction)."))
    return out


@draws("convergence", "study", "n_elements", "observable", "relative_difference", "dt_s")
def _convergence(df: pd.DataFrame) -> list[Figure]:
    fig, axes = new_figure(ncols=2, height=3.0)
    floor = 1e-9  # differences of zero (the finest run itself) drawn at the axis floor
    for ax, study, x, xlabel in ((axes[0], "elements", "n_elements", "elements per tail"),
                                 (axes[1], "time step", "dt_s", "time step (s)")):
        part = df[df["study"] == study]
        for i, (name, g) in enumerate(part.groupby("observable", sort=False)):
            g = g.sort_values(x)
            ax.plot(g[x], np.maximum(g["relative_difference"], floor), "o-", color=f"C{i % 10}", ms=3, lw=1.0,
                    label=name.replace("_", " "))
        ax.axhline(0.005, color="k", lw=0.6, ls=":")
        ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel="relative difference from the finest run")
    axes[0].legend(fontsize=5.5)
    return [Figure(png(fig), "Convergence: each observable's relative difference from its study's finest run, "
                             "against the elements per tail (at 0.9 x the stable time step) and against the time "
                             "step (50 elements); dotted: 0.5%.")]


@draws("actuation-amplitude", "leg_deflection_m", "velocity_m_per_s")
def _actuation(df: pd.DataFrame) -> list[Figure]:
    fig, (ax,) = new_figure(height=3.0)
    g = df.sort_values("leg_deflection_m")
    ax.plot(g["leg_deflection_m"] * UM, g["velocity_m_per_s"] * UM, "o-", color="C0", lw=1.0, label="taichi-rods")
    theory = "linear_theory_velocity_m_per_s" in g.columns
    if theory:
        ax.plot(g["leg_deflection_m"] * UM, g["linear_theory_velocity_m_per_s"] * UM, "k--", lw=0.9,
                label="small-amplitude theory")
        ax.legend()
    ax.set(xlabel="leg deflection (µm)", ylabel="velocity (µm/s)")
    return [Figure(png(fig), "Fig. S11: swimming velocity vs actuation amplitude (leg deflection)"
                   + ("; dashed: small-amplitude theory (validation/linear_theory.py)." if theory else "."))]


@draws("single-tail-trajectory", "design", "time_s", "head_x_m", "head_y_m")
def _single_tail_paths(df: pd.DataFrame) -> list[Figure]:
    fig, (ax,) = new_figure(width=5.0, height=3.6)
    for i, (name, g) in enumerate(df.groupby("design", sort=False)):
        ax.plot(g["head_x_m"] * UM, g["head_y_m"] * UM, "-", color=f"C{i % 10}", lw=0.5, alpha=0.35,
                label=None if "periods" in g else str(name))
        if "periods" in g:
            strobe = g[np.abs(g["periods"] - np.round(g["periods"])) < 1e-6]
            ax.plot(strobe["head_x_m"] * UM, strobe["head_y_m"] * UM, "o-", ms=2.5, color=f"C{i % 10}", lw=1.2,
                    label=str(name))
    ax.set(xlabel="head x (µm)", ylabel="head y (µm)", aspect="equal", adjustable="datalim")
    ax.legend(fontsize=7)
    return [Figure(png(fig), "Fig. S5a,d: single-tail head trajectories for perturbed opening angle and tail length "
                             "(thin: the swing within each contraction; points: once per period).")]


@draws("single-tail-trajectory", "design", "phase", "thrust_n", "lateral_force_n")
def _single_tail_forces(df: pd.DataFrame) -> list[Figure]:
    fig, axes = new_figure(ncols=2, height=3.0)
    for i, (name, g) in enumerate(df.groupby("design", sort=False)):
        for ax, column in zip(axes, ("thrust_n", "lateral_force_n")):
            ax.plot(g["phase"], g[column] * 1e9, "-", color=f"C{i % 10}", lw=1.0, label=str(name))
    axes[0].set(xlabel="phase of the contraction period", ylabel="thrust (nN)")
    axes[1].set(xlabel="phase of the contraction period", ylabel="lateral force (nN)")
    axes[1].legend(fontsize=7)
    return [Figure(png(fig), "Fig. S5b,c,e,f: thrust and lateral force of the fluid on the tail over one "
                             "contraction period.")]


def _axis_pair(columns: list[str]) -> tuple[str, str] | None:
    xs = [c for c in columns if c in ("x", "x_m") or c.endswith(("_x", "_x_m"))]
    for x in xs:
        y = x[::-1].replace("x", "y", 1)[::-1]
        if y in columns:
            return x, y
    return None


def generic_figures(name: str, df: pd.DataFrame, label: str = "") -> list[Figure]:
    """Whatever is plottable in a table: numeric columns vs time, and a y-vs-x trajectory."""
    numeric = list(df.select_dtypes("number").columns)
    if len(numeric) < 2:
        raise ValueError("fewer than two numeric columns, nothing to plot")
    prefix = f"{label} table '{name}'" if label else f"Table '{name}'"
    out: list[Figure] = []
    pair = _axis_pair(numeric)
    if pair:
        fig, (ax,) = new_figure(width=4.8, height=3.4)
        fx, lx = scale(pair[0])
        fy, ly = scale(pair[1])
        ax.plot(df[pair[0]] * fx, df[pair[1]] * fy, "-", color="C0", lw=1.0)
        ax.set(xlabel=lx, ylabel=ly, aspect="equal", adjustable="datalim")
        out.append(Figure(png(fig), f"{prefix}: trajectory, {pair[1]} vs {pair[0]}."))
    times = [c for c in numeric if "time" in c.lower() or c in ("t", "t_s")]
    if times or not pair:
        x = times[0] if times else numeric[0]
        ys = [c for c in numeric if c != x][:4]
        fig, axes = new_figure(nrows=len(ys), height=1.3 + 1.2 * len(ys))
        fx, lx = scale(x)
        for ax, y in zip(axes, ys):
            fy, ly = scale(y)
            ax.plot(df[x] * fx, df[y] * fy, "-", color="C0", lw=1.0)
            ax.set(ylabel=ly)
        axes[-1].set(xlabel=lx)
        out.append(Figure(png(fig), f"{prefix}: {', '.join(ys)} vs {x}."))
    return out


def _error(text: str) -> Para:
    return Para(f"Error: {text}", "error")


def case_figures(case: str, frames: dict[str, pd.DataFrame]) -> tuple[list, set[str]]:
    """The figure blocks (or error lines) for one case, and the names of the tables they drew. A case
    with no figure function (one the catalog lacks, or one this module has none for) says so, and its
    tables are plotted generically (and still previewed)."""
    blocks: list = []
    used: set[str] = set()
    with styled():
        if case not in FIGURES:
            why = ("no figure function is registered for it in the report" if case in CASES else
                   "it is not a case of the validation catalog (taichi_rods_validation.catalog)")
            blocks.append(Para(f"Note: no paper figure is drawn for {case}: {why}; its tables are plotted as "
                               "they are.", "note"))
            for name, frame in frames.items():
                try:
                    blocks += generic_figures(name, frame, case)
                except Exception as exc:  # noqa: BLE001
                    blocks.append(Para(f"table '{name}': not plotted ({exc})", "muted"))
            return blocks, used
        for columns, draw in FIGURES[case]:
            name = next((n for n, f in frames.items() if set(columns) <= set(f.columns)), None)
            if name is None:
                text = f"no table with the columns {', '.join(columns)}; figure not drawn"
                blocks.append(Para(f"Note: {text} (the results predate it)", "muted") if draw in OPTIONAL
                              else _error(text))
                continue
            used.add(name)
            try:
                blocks += draw(frames[name])
            except Exception as exc:  # noqa: BLE001 - a bad table gives an error line, not a crash
                blocks.append(_error(f"table '{name}': figure failed ({type(exc).__name__}: {exc})"))
    return blocks, used
