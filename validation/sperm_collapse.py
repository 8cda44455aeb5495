"""Fig. S10: double-tail swimming velocity over tail length and thickness, and its collapse onto
one curve of the Sperm number (Eq. S10, omega = 2 pi f).

The judged series is the paper's own input for its Sp analysis: "two tails actuated cyclically
at their base with a displacement amplitude of 20 um" (reduced model, base_motion
"displacement", a sine at the contraction frequency, base angle held to the head). Beside it, in
the same run, the muscle-driven scaffold as this project predicts it (tail bases moved as the
muscle-loaded leg tips move: Eq. S6 pulses with the leg tip's turn, and with heave only): a
labelled prediction, not held to the paper's numbers.

For each thickness the tail lengths are chosen to give the same Sperm numbers, so the collapse
is read directly as the spread across thicknesses at each Sp. Bars (displacement series): peak
within 10% of the paper's 0.96 um/s, Sp at the peak within 25% of 2, the smallest Sp below 25%
of the peak, a flat tail above Sp 4 (last points within 20% of the peak), spread across
thicknesses below 15% of the peak, and agreement with the small-amplitude theory of
linear_theory.py (an independent reference) within 5% from Sp 1.1 up.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.swimmer import stroke
from taichi_rods_validation import implicit_companion, linear_theory
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import (format_um, length_for_sperm_number, run_by_time_step,
                                                   swimmer_design, swimmer_settings)

THICKNESSES_M = (7.5e-6, 10e-6, 12.5e-6)
SPERM_NUMBERS = (0.8, 1.1, 1.4, 1.7, 2.1, 2.6, 3.8, 5.5)
# drive label -> (base_motion, Sperm numbers); the first is the judged series
DISPLACEMENT_SERIES = "displacement"
SERIES = {
    DISPLACEMENT_SERIES: ("displacement", SPERM_NUMBERS),
    "muscle-leg-tip": ("leg-tip", SPERM_NUMBERS),
    "muscle-heave-only": ("heave-only", (1.4, 1.7, 2.1, 2.6)),
}
THEORY_FROM_SP = 1.1        # the displacement series is held to the theory from this Sp up
THEORY_TOLERANCE = 0.05
# the bars of the displacement series (module docstring)
PEAK_TOLERANCE = 0.10
SP_AT_PEAK_TOLERANCE = 0.25
SMALLEST_SP_BAR = 0.25
PLATEAU_BAR = 0.20
COLLAPSE_BAR = 0.15
IMPLICIT_AGREEMENT = 5e-3  # each judged swimmer's velocity, implicit against Verlet
STROKE_TABLE = "sperm-collapse-stroke"
HALVING_TABLE = "sperm-collapse-implicit"  # the judged swimmers by each integrator, and the implicit at half its step  # the fastest judged swimmer's shapes over its last period (stroke.py)


def peak_of_curve(sp: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(Sp, v) at the maximum of a parabola in log Sp through the largest point and its neighbours."""
    k = int(np.argmax(v))
    if 0 < k < len(v) - 1:
        x = np.log(sp[k - 1:k + 2])
        a, b, c = np.polyfit(x, v[k - 1:k + 2], 2)
        if a < 0:
            xm = -b / (2 * a)
            if x[0] <= xm <= x[-1]:
                return float(np.exp(xm)), float(c - b * b / (4 * a))
    return float(sp[k]), float(v[k])


def by_sperm_number(table: pd.DataFrame, column: str = "velocity_m_per_s") -> pd.DataFrame:
    """A column with one row per target Sp (rounded: solved lengths hit it to ~1e-12) and one
    column per thickness."""
    keyed = table.assign(sp=np.round(table["sperm_number"].to_numpy(), 6))
    return keyed.pivot_table(index="sp", columns="tail_thickness_m", values=column).sort_index()


def collapse_measures(table: pd.DataFrame, column: str = "velocity_m_per_s") -> dict:
    """What the S10 checks read from one series: the peak of the mean over thicknesses (parabola
    fit), its Sp, the highest single velocity, the largest spread across thicknesses at one Sp,
    the mean at the smallest Sp and the largest change between the last two points, the last
    three over the highest velocity."""
    v = by_sperm_number(table, column)
    sp = v.index.to_numpy()
    mean = v.mean(axis=1).to_numpy()
    sp_peak, v_peak = peak_of_curve(sp, mean)
    top = float(table[column].max())
    return {"peak": v_peak, "sp_peak": sp_peak, "top": top, "smallest_sp": float(sp[0]),
            "spread": float(((v.max(axis=1) - v.min(axis=1)) / top).max()),
            "smallest": float(mean[0] / top),
            "plateau": max(float(abs(v[h].iloc[-1] - v[h].iloc[-2]) / top) for h in v.columns)}


def designs_at_sperm_numbers(base, motion: str, sperm_numbers) -> list:
    """Swimmers with the given base motion at every thickness, their lengths set for each Sperm number."""
    out = []
    for h in THICKNESSES_M:
        d = base.replace(tail_thickness_m=h, swimmer_base_motion=motion)
        out += [d.replace(tail_length_m=length_for_sperm_number(d, sp)) for sp in sperm_numbers]
    return out


def series_designs(base, drive: str) -> list:
    """The swimmers of one series: every thickness at the series' Sperm numbers."""
    return designs_at_sperm_numbers(base, *SERIES[drive])


def theory_curves(base, sperm_numbers=np.geomspace(0.8, 5.5, 60)) -> dict:
    """Linear-theory collapse measures per series on a fine Sp grid."""
    out = {}
    for drive, (motion, _) in SERIES.items():
        rows = []
        for h in THICKNESSES_M:
            d = base.replace(tail_thickness_m=h, swimmer_base_motion=motion)
            for sp in sperm_numbers:
                dd = d.replace(tail_length_m=length_for_sperm_number(d, sp))
                rows.append({"tail_thickness_m": h, "sperm_number": sp,
                             "velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(dd)})
        out[drive] = collapse_measures(pd.DataFrame(rows))
    return out


def simulate(settings, progress):
    """Every series' swimmers, in batches cut by time step (run_by_time_step)."""
    base = swimmer_design(settings)
    designs, drives = [], []
    for drive in SERIES:
        members = series_designs(base, drive)
        designs += members
        drives += [drive] * len(members)
    companion = implicit_companion.wanted(settings)
    (batch, runs), wall = implicit_companion.timed(lambda: run_by_time_step(
        designs, progress, 0.0, 0.8 if companion else 1.0, f"{len(designs)} swimmers"))
    implicit = None
    if companion:  # every swimmer again with the implicit integrator, the judged series also at half its step
        judged = [d for d, drive in zip(designs, drives) if drive == DISPLACEMENT_SERIES]
        (_, at_step), wall_i = implicit_companion.timed(lambda: run_by_time_step(
            implicit_companion.implicit_designs(designs), progress, 0.8, 0.9, f"{len(designs)} swimmers, implicit"))
        _, at_half = run_by_time_step(implicit_companion.implicit_designs(judged, halved=True), progress, 0.9, 1.0,
                                      f"{len(judged)} swimmers, implicit at half its step")
        implicit = SimpleNamespace(runs=at_step, half=at_half, wall_s=wall_i, verlet_wall_s=wall)
    return SimpleNamespace(base=base, batch=batch, runs=runs, drives=drives, implicit=implicit)


def measure(settings, sim) -> Measured:
    """Each swimmer's velocity beside the small-amplitude theory's; the collapse measures of each
    series; the theory's own on a fine Sp grid; the stroke of the fastest judged swimmer."""
    rows = [{"drive": drive, "tail_thickness_m": r.design.tail_thickness_m, "tail_length_m": r.design.tail_length_m,
             "sperm_number": r.summary["sperm_number"], "velocity_m_per_s": r.summary["velocity_m_per_s"],
             "forward_velocity_m_per_s": r.summary["forward_velocity_m_per_s"],
             "base_displacement_amplitude_m": r.summary["base_displacement_amplitude_m"],
             "frequency_reynolds_number": r.summary["frequency_reynolds_number"],
             "linear_theory_velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(r.design)}
            for drive, r in zip(sim.drives, sim.runs)]
    table = pd.DataFrame(rows)
    table["theory_deviation"] = table["velocity_m_per_s"] / table["linear_theory_velocity_m_per_s"] - 1.0
    judged = table[table.drive == DISPLACEMENT_SERIES]
    held = judged[judged.sperm_number >= THEORY_FROM_SP - 1e-9]
    others = table[table.drive != DISPLACEMENT_SERIES]
    compliance = linear_theory.leg_tip_compliance(sim.base)
    fastest = max((r for drive, r in zip(sim.drives, sim.runs) if drive == DISPLACEMENT_SERIES),
                  key=lambda r: r.summary["velocity_m_per_s"] or -np.inf)
    extra = {}
    if sim.implicit is not None:
        table["implicit_velocity_m_per_s"] = [r.summary["velocity_m_per_s"] for r in sim.implicit.runs]
        judged_rows = table[table.drive == DISPLACEMENT_SERIES]
        extra[HALVING_TABLE] = judged_rows[["tail_thickness_m", "tail_length_m", "sperm_number", "velocity_m_per_s",
                                            "implicit_velocity_m_per_s"]].assign(
            implicit_half_step_velocity_m_per_s=[r.summary["velocity_m_per_s"] for r in sim.implicit.half])
    return Measured(
        table, {**extra, STROKE_TABLE: stroke.stroke_table(fastest).assign(
            swimmer_tail_thickness_m=fastest.design.tail_thickness_m, swimmer_tail_length_m=fastest.design.tail_length_m,
            swimmer_sperm_number=fastest.summary["sperm_number"],
            swimmer_velocity_m_per_s=fastest.summary["velocity_m_per_s"])},
        sim=sim,
        judged=collapse_measures(judged),
        muscle={drive: collapse_measures(table[table.drive == drive]) for drive in SERIES
                if drive != DISPLACEMENT_SERIES},
        theory_deviation=float(held["theory_deviation"].abs().max()),
        worst=held.loc[held["theory_deviation"].abs().idxmax()],
        judged_all_deviation=float(judged["theory_deviation"].abs().max()),
        muscle_deviation=float(others["theory_deviation"].abs().max()),
        theory=theory_curves(sim.base),
        leg_tip_turn_rad=compliance.rotation_rad_per_n * sim.base.muscle_peak_force_n,
        leg_tip_heave_m=compliance.deflection_m_per_n * sim.base.muscle_peak_force_n)


def checks(settings, m: Measured) -> list[Check]:
    j = m.judged
    ref_v = paper_value("peak_velocity_simulation")
    sp_ref = paper_value("sperm_number_at_peak")
    amplitude = format_um(m.sim.base.swimmer_drive_amplitude_m)
    return [
        Check("peak_velocity", f"peak double-tail velocity, {amplitude} base displacement (parabola in log Sp "
              "through the mean curve's top 3 points)", "m/s",
              f"paper simulation, {paper_entry('peak_velocity_simulation')['where']}", ref_v, j["peak"],
              PEAK_TOLERANCE, paper_value=ref_v),
        Check("sperm_number_at_peak", "Sp at the velocity peak", "1",
              f"paper, {paper_entry('sperm_number_at_peak')['where']}", sp_ref, j["sp_peak"], SP_AT_PEAK_TOLERANCE,
              paper_value=sp_ref),
        Check("velocity_at_smallest_sp", f"velocity at Sp = {j['smallest_sp']:g} over the peak (bar: below "
              f"{SMALLEST_SP_BAR:g})", "1", "acceptance bar: falls towards zero for small Sp", None, j["smallest"],
              SMALLEST_SP_BAR, rel_error=j["smallest"]),
        Check("plateau_above_sp4",
              "largest change between the last two points (Sp > 4) of each thickness, over the peak", "1",
              "acceptance bar: the curve flattens for Sp > 4", None, j["plateau"], PLATEAU_BAR, rel_error=j["plateau"]),
        Check("collapse_spread", "largest spread across thicknesses at one Sp, over the peak", "1",
              "acceptance bar: the curves collapse onto one", None, j["spread"], COLLAPSE_BAR, rel_error=j["spread"]),
        Check("linear_theory_agreement", f"largest |v / v_theory - 1| of the displacement series from Sp "
              f"{THEORY_FROM_SP:g} up", "1", "small-amplitude elastohydrodynamics, validation/linear_theory.py", None,
              m.theory_deviation, THEORY_TOLERANCE, rel_error=m.theory_deviation),
        Check("linear_theory_agreement_muscle", "largest |v / v_theory - 1| of the muscle-driven series (leg-tip and "
              "heave-only, every Sp)", "1", "small-amplitude elastohydrodynamics, validation/linear_theory.py", None,
              m.muscle_deviation, linear_theory.AGREEMENT_TOLERANCE, rel_error=m.muscle_deviation),
        *implicit_checks(m),
    ]


def implicit_checks(m: Measured) -> list[Check]:
    """The implicit integrator against Verlet (every judged swimmer) and against itself at half the
    step (implicit_companion.py); the wall times are in the notes (speed is the bench's to judge)."""
    if m.sim.implicit is None:
        return []
    judged = m.more_tables[HALVING_TABLE]
    n = len(judged)
    worst = judged.loc[(judged.implicit_velocity_m_per_s / judged.velocity_m_per_s - 1).abs().idxmax()]
    halving = judged.loc[(judged.implicit_velocity_m_per_s / judged.implicit_half_step_velocity_m_per_s - 1)
                         .abs().idxmax()]
    return [implicit_companion.agreement("implicit_velocity", f"the largest difference of the {n} judged swimmers' "
                                         "velocities", "m/s", worst.velocity_m_per_s, worst.implicit_velocity_m_per_s,
                                         IMPLICIT_AGREEMENT),
            implicit_companion.step_halving("implicit_step_halving", f"the largest change of the {n} judged "
                                            "swimmers' velocities", "m/s", halving.implicit_velocity_m_per_s,
                                            halving.implicit_half_step_velocity_m_per_s)]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    base, batch, table, j = m.sim.base, m.sim.batch, m.table, m.judged
    ref_v, exp_v = paper_value("peak_velocity_simulation"), paper_value("peak_velocity_experiment")
    counts = ", ".join(f"{(table.drive == k).sum()} {k}" for k in SERIES)
    leg_tip, heave = m.muscle["muscle-leg-tip"], m.muscle["muscle-heave-only"]
    theory = m.theory
    if leg_tip["spread"] > COLLAPSE_BAR:
        collapse = (f"Its spread across thicknesses, {leg_tip['spread']:.0%} of the peak, is above the "
                    f"{COLLAPSE_BAR:.0%} bar of the displacement series: the leg tip's turn moves a tail across by "
                    "about theta L / Sp within its bending length, which at one Sp grows with L, i.e. with "
                    "thickness, so this series does not collapse onto one Sp curve.")
    else:
        collapse = (f"Its spread across thicknesses, {leg_tip['spread']:.0%} of the peak, is within the "
                    f"{COLLAPSE_BAR:.0%} bar of the displacement series.")
    return [
        f"{base.swimmer_model.capitalize()} model, {len(m.sim.runs)} swimmers ({counts}; "
        f"{len(THICKNESSES_M)} thicknesses), {base.tail_elements} elements per tail, {batch.describe_steps()}, "
        f"{batch.duration_s:.3g} s simulated, velocity fitted from period {base.run_steady_start_periods:g} on; "
        f"wall time {batch.wall_s:.0f} s.",
        f"Judged series (drive = displacement): each tail base displaced by a "
        f"{format_um(base.swimmer_drive_amplitude_m)} {base.swimmer_drive_waveform} across the tail at "
        f"{base.muscle_frequency_hz:g} Hz relative to the head, base angle held, the paper's stated input for "
        f"Figs. S4 and S10. Peak {format_um(j['peak'])}/s at Sp = {j['sp_peak']:.2f}; the paper's simulation gives "
        f"{format_um(ref_v)}/s and its experiment "
        f"{format_um(exp_v)}/s (ours is {j['peak'] / exp_v - 1:+.0%} from the experiment; not a bar). Spread across "
        f"thicknesses {j['spread']:.1%} of the peak.",
        f"Independent check: the small-amplitude theory (linearised tail under S8 drag, thrust balanced against S9 "
        f"and the tails' drag; validation/linear_theory.py, which derives every input from the design's raw fields) "
        f"gives the displacement series within {m.theory_deviation:.1%} from Sp {THEORY_FROM_SP:g} up (worst at h = "
        f"{format_um(m.worst.tail_thickness_m)}, Sp = {m.worst.sperm_number:.2g}) and within "
        f"{m.judged_all_deviation:.1%} over every Sp. On a fine Sp grid it peaks at "
        f"{format_um(theory[DISPLACEMENT_SERIES]['peak'])}/s (Sp {theory[DISPLACEMENT_SERIES]['sp_peak']:.2f}) with a "
        f"spread of {theory[DISPLACEMENT_SERIES]['spread']:.0%}.",
        f"Prediction for the muscle-driven scaffold (not judged against the paper): the tail bases move as the "
        f"muscle-loaded leg tips do, {format_um(m.leg_tip_heave_m)} and {m.leg_tip_turn_rad:.3f} rad per contraction "
        f"for this design's legs, as Eq. S6 pulses. With the turn (drive = muscle-leg-tip) the peak is "
        f"{format_um(leg_tip['peak'])}/s at Sp {leg_tip['sp_peak']:.2f}; with heave only (drive = muscle-heave-only) "
        f"the highest velocity is {format_um(heave['top'])}/s. The theory gives these to within "
        f"{m.muscle_deviation:.1%} (peaks {format_um(theory['muscle-leg-tip']['peak'])}/s and "
        f"{format_um(theory['muscle-heave-only']['top'])}/s on its fine grid). " + collapse,
        *([] if m.sim.implicit is None else [
            f"Implicit integrator (BDF2, {base.run_implicit_steps_per_period} steps per contraction period) on every "
            f"swimmer: {m.sim.implicit.wall_s:.0f} s against Verlet's {m.sim.implicit.verlet_wall_s:.0f} s "
            f"({m.sim.implicit.verlet_wall_s / m.sim.implicit.wall_s:.1f}x less wall time, this run); the velocities "
            f"of both are in the table, and the judged series' at half the implicit step in {HALVING_TABLE}."]),
    ]


def inputs(settings, m: Measured) -> dict[str, dict]:
    base = m.sim.base
    return {**inputs_from(base, "swimmer_drive_amplitude_m", "fluid_viscosity_pa_s",
                          tail_elements="scaffold_elements"),
            "tail_thicknesses": used_input(list(THICKNESSES_M), paper_key="tail_thickness"),
            "sperm_numbers": used_input(list(SPERM_NUMBERS), "1"),
            "time_step": used_input(m.sim.batch.dt_s, paper_key="time_step")}


CASE = Case(
    name="sperm-collapse",
    settings=per_profile(fast=swimmer_settings("fast"), paper=swimmer_settings("paper")),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("drive", "tail_thickness_m", "tail_length_m", "sperm_number", "velocity_m_per_s"))
