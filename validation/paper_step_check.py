"""The `paper` profile's time step against the paper's own 1e-7 s, on a representative subset.

`--profile paper` runs the paper's discretisation at 0.9 x the stable time step estimate (the
convergence case decides it). Running whole cases again at exactly 1e-7 s takes hours, so this
check runs the points where a step error would show first, each at both steps, with every other
setting of the paper profile:
- frequency-response: each tail's ring-down f1; its steady tip amplitude at both ends of the
  frequency grid and at the five grid points nearest its first resonance (0.94-1.06 f1);
- table-s3: the tip amplitudes of cases 1 and 2 (the Cosserat runs; the reference beam does not
  depend on the step);
- sperm-collapse: the displacement-driven 10 um swimmer at both ends of the Sp range and at the
  grid point nearest the S10 peak (Sp 1.7; sperm-collapse finds the peak at 1.81).

Every observable's relative difference between the two runs is held to 0.5%. The table
(`paper-step.csv`, SI units in the column names) and a JSON summary are written atomically as
each part finishes, so an interrupted run keeps its finished parts.

    python -m taichi_rods_validation.paper_step_check --out results/paper-step
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import click
import numpy as np
import pandas as pd

from taichi_rods.io import strict_json
from taichi_rods.runtime import provenance
from taichi_rods.io.atomic import write_atomic
from taichi_rods_validation import frequency_response as fr
from taichi_rods_validation import sperm_collapse as sc
from taichi_rods_validation import table_s3
from taichi_rods_validation.common import Tail
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.references.beam_analytic import cantilever_natural_frequencies_hz
from taichi_rods_validation.swimmer_common import length_for_sperm_number, run_by_time_step, swimmer_design

BAR = 0.005
RESONANCE_POINTS = (0.94, 0.97, 1.0, 1.03, 1.06)  # of NEAR_RESONANCE, times the analytic f1
SWIMMER_THICKNESS_M = 10e-6
SWIMMER_SPERM_NUMBERS = (0.8, 1.7, 5.5)  # both ends of SPERM_NUMBERS and its point nearest the S10 peak (1.81)
Row = dict


def subset_frequencies_hz(resonances_hz: np.ndarray, n_log: int) -> np.ndarray:
    """The frequency-response grid's two ends and its points at RESONANCE_POINTS x f1."""
    grid = fr.frequencies_hz(resonances_hz, n_log)
    near = [grid[np.argmin(np.abs(grid - k * resonances_hz[0]))] for k in RESONANCE_POINTS]
    return np.unique([grid[0], *near, grid[-1]])


def beam_rows(dt_s: float | None, settings: dict, progress: Callable[[str], None]) -> list[Row]:
    """The frequency-response and table-s3 observables at one step (None: the paper profile's)."""
    fr_settings = {**settings[fr.CASE.name], "dt_s": dt_s, "batch": 2}
    tails = [Tail(length_m=L) for L in fr.LENGTHS_M]
    rows: list[Row] = []
    progress("ring-down")
    f1s, ring_down_dt = fr.ring_down_frequency(tails, fr_settings)
    for tail, f1 in zip(tails, f1s):
        rows.append({"case": fr.CASE.name, "observable": "f1", "unit": "Hz", "length_m": tail.length_m,
                     "frequency_hz": np.nan, "sperm_number": np.nan, "value": f1, "dt_s": ring_down_dt})
    for tail in tails:
        resonances = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2,
                                                       tail.mass_per_length_kg_per_m, 4)
        freqs = subset_frequencies_hz(resonances, fr_settings["n_log"])
        rates = fr.damping_rates(freqs, resonances)
        tips, steps = fr.steady_tip_amplitudes(tail, freqs, rates, fr_settings,
                                               lambda frac, note: progress(f"{note}: {frac:.0%}"))
        rows += [{"case": fr.CASE.name, "observable": "tip amplitude", "unit": "m", "length_m": tail.length_m,
                  "frequency_hz": f, "sperm_number": np.nan, "value": a, "dt_s": step}
                 for f, a, step in zip(freqs, tips, steps)]
    progress(table_s3.CASE.name)
    s3 = settings[table_s3.CASE.name]
    s3_tips, dt = table_s3.cosserat_tip_amplitudes(s3["n_elements"], dt_s, s3["periods"])
    for study, tip in zip(table_s3.STUDIES, s3_tips):
        rows.append({"case": table_s3.CASE.name, "observable": f"case {study} tip amplitude", "unit": "m",
                     "length_m": 1.0e-3, "frequency_hz": paper_value("case_frequency"), "sperm_number": np.nan,
                     "value": tip, "dt_s": dt})
    return rows


def swimmer_rows(dt_s: float | None, settings: dict, progress: Callable[[str], None],
                 sperm_numbers=SWIMMER_SPERM_NUMBERS) -> list[Row]:
    """The sperm-collapse subset at one step (None: the paper profile's)."""
    base = swimmer_design(settings[sc.CASE.name], tail_thickness_m=SWIMMER_THICKNESS_M,
                          swimmer_base_motion=sc.SERIES[sc.DISPLACEMENT_SERIES][0],
                          run_dt_s=0.0 if dt_s is None else dt_s)
    designs = [base.replace(tail_length_m=length_for_sperm_number(base, sp)) for sp in sperm_numbers]
    _, runs = run_by_time_step(designs, lambda frac, text: progress(f"swimmers {frac:.0%} {text}"))
    return [{"case": sc.CASE.name, "observable": "velocity", "unit": "m/s", "length_m": r.design.tail_length_m,
             "frequency_hz": r.design.muscle_frequency_hz, "sperm_number": r.summary["sperm_number"],
             "value": r.summary["velocity_m_per_s"], "dt_s": r.summary["dt_s"]} for r in runs]


def compare(stable: list[Row], exact: list[Row]) -> pd.DataFrame:
    """One row per observable: the paper profile's value beside the 1e-7 s one, and their relative difference."""
    a, b = pd.DataFrame(stable), pd.DataFrame(exact)
    key = ["case", "observable", "unit", "length_m", "frequency_hz", "sperm_number"]
    if len(a) != len(b) or not a[key].equals(b[key]):
        raise ValueError(f"the two runs' rows differ in {', '.join(key)}; they must list the same points in the same order")
    out = a[key].copy()
    out["profile_dt_s"] = a["dt_s"].to_numpy()
    out["profile_value"] = a["value"].to_numpy()
    out["paper_dt_s"] = b["dt_s"].to_numpy()
    out["paper_dt_value"] = b["value"].to_numpy()
    out["relative_difference"] = np.abs(out["profile_value"] - out["paper_dt_value"]) / np.abs(out["paper_dt_value"])
    return out


def write(out_dir: Path, table: pd.DataFrame, summary: dict) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    csv, js = table.to_csv(index=False).encode(), (strict_json.dumps(summary, indent=1) + "\n").encode()
    write_atomic(out_dir / "paper-step.csv", lambda fh: fh.write(csv))
    write_atomic(out_dir / "paper-step.json", lambda fh: fh.write(js))


@click.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("results/paper-step"),
              show_default=True, help="Folder for paper-step.csv and paper-step.json.")
@click.option("--part", "parts", multiple=True, type=click.Choice(["beams", "swimmers"]),
              help="Run only these parts (repeatable); both by default.")
@click.option("--sperm-number", "sperm_numbers", multiple=True, type=click.FloatRange(0.1, 100.0),
              help="Run the swimmers at these Sp only (repeatable); default: "
                   + ", ".join(f"{sp:g}" for sp in SWIMMER_SPERM_NUMBERS) + ".")
def main(out_dir: Path, parts: tuple[str, ...], sperm_numbers: tuple[float, ...]) -> None:
    """Run the subset at the paper profile's step and at exactly 1e-7 s; exit 1 if any differs by more than 0.5%."""
    from taichi_rods import runtime

    settings = {case.name: case.settings_for("paper") for case in (fr.CASE, table_s3.CASE, sc.CASE)}
    paper_dt = paper_value("time_step")
    runtime.init()
    tables, wall = [], {}
    swimmers = lambda dt, st, say: swimmer_rows(dt, st, say, sperm_numbers or SWIMMER_SPERM_NUMBERS)
    for part, rows_at in (("beams", beam_rows), ("swimmers", swimmers)):
        if parts and part not in parts:
            continue
        for label, dt in (("profile step", None), ("1e-7 s", paper_dt)):
            t0 = time.perf_counter()
            rows = rows_at(dt, settings, lambda text: click.echo(f"{part}, {label}: {text}", err=True))
            wall[f"{part} at {label}"] = time.perf_counter() - t0
            if dt is None:
                stable = rows
        tables.append(compare(stable, rows))
        table = pd.concat(tables, ignore_index=True)
        worst = table.loc[table["relative_difference"].idxmax()]
        summary = {"bar": BAR, "passed": bool((table["relative_difference"] <= BAR).all()),
                   "worst_relative_difference": float(worst["relative_difference"]),
                   "worst_at": dict(worst[["case", "observable", "length_m", "frequency_hz", "sperm_number"]]),
                   "wall_time_s": wall, "provenance": provenance.collect()}
        write(out_dir, table, summary)
        click.echo(f"{part}: worst relative difference {table['relative_difference'].max():.3%} so far "
                   f"(bar {BAR:.1%}); {out_dir / 'paper-step.csv'}", err=True)
    raise SystemExit(0 if summary["passed"] else 1)


if __name__ == "__main__":
    main()
