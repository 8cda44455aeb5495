"""Fig. S4 and Fig. 3D: the double-tail swimmer against the same scaffold with one tail, over tail
length and thickness.

Reduced model with the paper's actuation of the Sp analysis (each tail base displaced by 20 um
across the tail, base angle held; see sperm_collapse.py), at the three thicknesses of Fig. S4 and
lengths that span each thickness's velocity peak. The paper says the double tail is about an
order of magnitude faster; the check is the double/single ratio at the double tail's peak length
for each thickness, against a bar of at least 5. Beside it, in the same batches, the
muscle-driven reference scaffold (1 mm x 10 um tails, bases moved as the leg tips move: this
project's prediction for Fig. 3D).

What the ratio comes from is measured on the single tail at the 10 um peak length: how far its
head swings and yaws, whether its tail's fluid force balances the head's drag over the last
period (the run's own consistency), and how much its velocity moves when the discretisation is
refined to the paper's 50 elements at their own (smaller) stable time step.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods_validation import implicit_companion
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import Check
from taichi_rods_validation.sperm_collapse import DISPLACEMENT_SERIES, THICKNESSES_M, designs_at_sperm_numbers
from taichi_rods_validation.swimmer_common import (SWIMMER_NUMERICS, at_least_check, fluid_force_balance, format_um,
                                                   run_batch, run_by_time_step, swimmer_design, swimmer_settings)

MIN_RATIO = 5.0
# lengths per thickness at these Sperm numbers of the tail (Eq. S10): Fig. S4's lengths, placed
# so that every thickness has its peak (Sp ~ 2) inside
SPERM_NUMBERS = (0.8, 1.4, 1.7, 2.1, 2.6, 3.8)
MUSCLE_SERIES = "muscle-leg-tip"
DESIGNS = (("double tail", 2), ("single tail", 1))  # (label, tail count)
BALANCE_TOLERANCE = 0.01
CONVERGENCE_TOLERANCE = 0.02


def summary_row(name: str, drive: str, r) -> dict:
    s = r.summary
    return {"design": name, "drive": drive, "tail_thickness_m": r.design.tail_thickness_m,
            "tail_length_m": r.design.tail_length_m, "sperm_number": s["sperm_number"],
            "velocity_m_per_s": s["velocity_m_per_s"], "head_lateral_amplitude_m": s["head_lateral_amplitude_m"],
            "head_yaw_amplitude_rad": s["head_yaw_amplitude_rad"],
            "forward_velocity_m_per_s": s["forward_velocity_m_per_s"],
            "base_displacement_amplitude_m": s["base_displacement_amplitude_m"]}


def refined_design(design, settings):
    """The design at the refined element count and the automatic time step that goes with it
    (0.9 x its stable estimate; the convergence run of the single tail)."""
    return design.replace(tail_elements=settings["refined_tail_elements"], run_dt_s=0.0)


def peak_ratios(double: pd.DataFrame, single: pd.DataFrame) -> pd.DataFrame:
    """Per thickness, at the double tail's fastest length: both velocities, their ratio, and how
    the heads move."""
    ratios = []
    for h in THICKNESSES_M:
        dh, sh = double[double.tail_thickness_m == h], single[single.tail_thickness_m == h]
        k = int(dh["velocity_m_per_s"].to_numpy().argmax())
        i = dh.index[k]
        ratios.append({"tail_thickness_m": h, "peak_length_m": float(dh.loc[i, "tail_length_m"]),
                       "sperm_number": float(dh.loc[i, "sperm_number"]),
                       "double_velocity_m_per_s": float(dh.loc[i, "velocity_m_per_s"]),
                       "single_velocity_m_per_s": float(sh.loc[i, "velocity_m_per_s"]),
                       "ratio": float(dh.loc[i, "velocity_m_per_s"] / sh.loc[i, "velocity_m_per_s"]),
                       "single_head_lateral_amplitude_m": float(sh.loc[i, "head_lateral_amplitude_m"]),
                       "single_head_yaw_amplitude_rad": float(sh.loc[i, "head_yaw_amplitude_rad"]),
                       "double_head_lateral_amplitude_m": float(dh.loc[i, "head_lateral_amplitude_m"])})
    return pd.DataFrame(ratios)


def _split(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The displacement-driven rows of the double and of the single tail, each indexed from 0."""
    disp = table[table.drive == DISPLACEMENT_SERIES]
    double, single = (disp[disp.design == n].reset_index(drop=True) for n, _ in DESIGNS)
    return double, single


def simulate(settings, progress):
    """The grid and the muscle-driven reference, double then single tail, a batch each; then the
    single tail at the reference thickness's peak length, refined."""
    base = swimmer_design(settings)
    grid = designs_at_sperm_numbers(base, "displacement", SPERM_NUMBERS)
    muscle = base.replace(swimmer_base_motion="leg-tip")
    rows, runs_by, batches = [], {}, []
    for k, (name, count) in enumerate(DESIGNS):
        designs = [d.replace(swimmer_tail_count=count) for d in grid + [muscle]]
        batch, runs = run_by_time_step(designs, progress, 0.4 * k, 0.4 * (k + 1), f"{len(designs)} {name} swimmers")
        batches.append(batch)
        runs_by[name] = runs
        rows += [summary_row(name, DISPLACEMENT_SERIES, r) for r in runs[:-1]]
        rows.append(summary_row(name, MUSCLE_SERIES, runs[-1]))
    table = pd.DataFrame(rows)
    double, single = _split(table)
    ratio_table = peak_ratios(double, single)
    # the single tail at the reference design's thickness, at its peak length
    h = base.tail_thickness_m
    at = ratio_table.index[np.isclose(ratio_table.tail_thickness_m, h)][0]
    j = int(single.index[np.isclose(single.tail_thickness_m, h)
                         & np.isclose(single.tail_length_m, ratio_table.loc[at, "peak_length_m"])][0])
    single_run = runs_by["single tail"][j]
    companion = implicit_companion.wanted(settings)
    fine_batch, (fine,) = run_batch([refined_design(single_run.design, settings)], progress, 0.8,
                                    0.9 if companion else 1.0, "single tail, refined")
    implicit = None
    if companion:  # both designs again with the implicit integrator
        rows_i = []
        t0 = time.perf_counter()
        for k, (name, count) in enumerate(DESIGNS):
            designs = implicit_companion.implicit_designs([d.replace(swimmer_tail_count=count) for d in grid + [muscle]])
            _, runs = run_by_time_step(designs, progress, 0.9 + 0.05 * k, 0.9 + 0.05 * (k + 1),
                                       f"{len(designs)} {name} swimmers, implicit")
            rows_i += [summary_row(name, DISPLACEMENT_SERIES, r) for r in runs[:-1]]
        implicit = SimpleNamespace(ratio_table=peak_ratios(*_split(pd.DataFrame(rows_i))),
                                   wall_s=time.perf_counter() - t0)
    return SimpleNamespace(base=base, grid=grid, muscle=muscle, batches=batches, table=table,
                           ratio_table=ratio_table, single_run=single_run, fine_batch=fine_batch, fine=fine,
                           implicit=implicit)


def measure(settings, sim) -> Measured:
    """The double/single ratios at the peaks; the refined single tail's force balance and velocities."""
    balance = fluid_force_balance(sim.single_run, sim.batches[1].period_s)
    table = sim.table
    m_double, m_single = (table[(table.drive == MUSCLE_SERIES) & (table.design == n)].iloc[0] for n, _ in DESIGNS)
    return Measured(table, {"tail-count-ratios": sim.ratio_table}, sim=sim, ratios=sim.ratio_table,
                    balance=balance, v_fast=sim.single_run.summary["velocity_m_per_s"],
                    v_fine=sim.fine.summary["velocity_m_per_s"], muscle_double=m_double, muscle_single=m_single)


def checks(settings, m: Measured) -> list[Check]:
    paper_ratio = paper_value("tail_count_speed_ratio")
    where = paper_entry("tail_count_speed_ratio")["where"]
    h_ref = m.sim.base.tail_thickness_m
    out = [at_least_check(f"double_over_single_velocity_{h * 1e6:g}um",
                          f"double-tail over single-tail velocity at the double tail's peak length, {h * 1e6:g} um "
                          f"tails (bar: at least {MIN_RATIO:g})", f"paper: about an order of magnitude, {where}",
                          paper_ratio, r, MIN_RATIO, paper_value=paper_ratio)
           for h, r in zip(m.ratios.tail_thickness_m, m.ratios.ratio)]
    out += [
        Check("single_tail_force_balance", f"single tail at the {h_ref * 1e6:g} um peak length: mean "
              "fluid force on the tail over the last period against the head sphere's drag at its mean velocity",
              "N", "momentum balance over a period: F_tail = 6 pi mu R <v> (S9)", m.balance.head_drag_n,
              m.balance.tail_force_n, BALANCE_TOLERANCE, rel_error=m.balance.relative_difference),
        Check("single_tail_convergence", f"single tail at the {h_ref * 1e6:g} um peak length: "
              f"velocity against the same design with {m.sim.fine.design.tail_elements} elements, dt "
              f"{m.sim.fine_batch.dt_s:.3g} s",
              "m/s", "the refined run", m.v_fine, m.v_fast, CONVERGENCE_TOLERANCE),
    ]
    if m.sim.implicit is not None:
        ours = m.sim.implicit.ratio_table
        out += [implicit_companion.agreement(f"implicit_ratio_{h * 1e6:g}um", f"double over single velocity, "
                                             f"{h * 1e6:g} um tails", "1", r, ri, IMPLICIT_AGREEMENT)
                for h, r, ri in zip(m.ratios.tail_thickness_m, m.ratios.ratio, ours.ratio)]
    return out


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    base, muscle, batches, ratios, balance = m.sim.base, m.sim.muscle, m.sim.batches, m.ratios, m.balance
    paper_ratio = paper_value("tail_count_speed_ratio")
    amplitude = format_um(base.swimmer_drive_amplitude_m)
    v_double, v_single = m.muscle_double.velocity_m_per_s, m.muscle_single.velocity_m_per_s
    return [
        f"{base.swimmer_model.capitalize()} model, tail bases displaced by a {amplitude} "
        f"{base.swimmer_drive_waveform} across the tail (the paper's input for Fig. S4); {len(m.sim.grid)} lengths x "
        f"thicknesses per design, double tail {batches[0].describe_steps()}, single tail {batches[1].describe_steps()}; "
        f"wall time "
        f"{sum(b.wall_s for b in batches) + m.sim.fine_batch.wall_s:.0f} s.",
        "Double/single velocity at the double tail's peak length: " + "; ".join(
            f"h = {format_um(r.tail_thickness_m)}, L = {r.peak_length_m * 1e3:.2f} mm: "
            f"{format_um(r.double_velocity_m_per_s)}/s against {format_um(r.single_velocity_m_per_s)}/s, "
            f"ratio {r.ratio:.2f}" for r in ratios.itertuples())
        + f" (paper: about {paper_ratio:g}).",
        "Why the single tail is slower, measured at the same peak lengths: its head swings "
        + ", ".join(f"{format_um(r.single_head_lateral_amplitude_m)}" for r in ratios.itertuples())
        + " across its path and yaws "
        + ", ".join(f"{r.single_head_yaw_amplitude_rad:.3f} rad" for r in ratios.itertuples())
        + f" per contraction (double tail: {format_um(ratios.double_head_lateral_amplitude_m.max())} at most), so "
        f"part of the base's {amplitude} goes into moving the head instead of the tail, and the head's swing costs "
        "drag."
        + ("" if ratios.ratio.min() >= MIN_RATIO else
           f" Below the bar of {MIN_RATIO:g} the single tail loses less to its head's swing than the paper's order of "
           "magnitude needs."),
        f"Single tail at the {base.tail_thickness_m * 1e6:g} um peak: tail fluid force {balance.tail_force_n:.4g} N "
        f"against head drag {balance.head_drag_n:.4g} N ({balance.relative_difference:.2%} apart); velocity "
        f"{format_um(m.v_fast)}/s against {format_um(m.v_fine)}/s refined ({m.v_fast / m.v_fine - 1:+.2%}).",
        f"Muscle-driven reference scaffold ({muscle.tail_length_m * 1e3:g} mm x {format_um(muscle.tail_thickness_m)} "
        f"tails, bases moved and turned as the leg tips; a prediction, not judged): double {format_um(v_double)}/s, "
        f"single {format_um(v_single)}/s, ratio {v_double / v_single:.2f}.",
        f"A ratio check passes when the ratio is at least {MIN_RATIO:g}; its rel. error is how far below it falls.",
        *([] if m.sim.implicit is None else [
            f"Implicit integrator (BDF2, {base.run_implicit_steps_per_period} steps per contraction period) on both "
            f"designs' swimmers: {m.sim.implicit.wall_s:.0f} s against Verlet's "
            f"{sum(b.wall_s for b in batches):.0f} s; ratios "
            + ", ".join(f"{r:.3f}" for r in m.sim.implicit.ratio_table.ratio) + "."]),
    ]


def inputs(settings, m: Measured) -> dict[str, dict]:
    base = m.sim.base
    return {**inputs_from(base, "swimmer_drive_amplitude_m", tail_elements="scaffold_elements"),
            "tail_thicknesses": used_input(list(THICKNESSES_M), paper_key="tail_thickness"),
            "sperm_numbers": used_input(list(SPERM_NUMBERS), "1"),
            # the muscle-driven reference scaffold's tails, and the thickness of the refined single tail
            **inputs_from(m.sim.muscle, "tail_length_m", "tail_thickness_m"),
            "time_step": used_input(min(b.dt_s for b in m.sim.batches), paper_key="time_step")}


IMPLICIT_AGREEMENT = 0.01  # the double/single ratios, implicit against Verlet
REFINED_TAIL_ELEMENTS = SWIMMER_NUMERICS["paper"]["tail_elements"]  # the convergence run, in both profiles
CASE = Case(
    name="tail-count",
    settings=per_profile(fast=swimmer_settings("fast", refined_tail_elements=REFINED_TAIL_ELEMENTS),
                         paper=swimmer_settings("paper", refined_tail_elements=REFINED_TAIL_ELEMENTS)),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("design", "drive", "tail_thickness_m", "tail_length_m", "sperm_number", "velocity_m_per_s",
                   "head_lateral_amplitude_m", "head_yaw_amplitude_rad"))
