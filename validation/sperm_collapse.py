"""Fig. S10: double-tail swimming velocity over tail length and thickness, and its collapse onto
one curve of the Sperm number (Eq. S10, omega = 2 pi f).

The judged series is the paper's own input for its Sp analysis: "two tails actuated cyclically
at their base with a displacement amplitude of 20 um" (reduced model, base_motion
"displacement", a sine at the contraction frequency, base angle held to the head). Beside it, in
the same batch, the muscle-driven scaffold as this project predicts it (tail bases moved as the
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

import time

import numpy as np
import pandas as pd

from taichi_rods import provenance
from taichi_rods_validation import linear_theory
from taichi_rods_validation.common import check_profile, no_progress
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import CaseResult, Check, write_result
from taichi_rods_validation.swimmer_common import length_for_sperm_number, reference_design, run_batch, um

CASE = "sperm-collapse"
THICKNESSES_M = (7.5e-6, 10e-6, 12.5e-6)
SPERM_NUMBERS = (0.8, 1.1, 1.4, 1.7, 2.1, 2.6, 3.8, 5.5)
# drive label -> (base_motion, Sperm numbers); the first is the judged series
DISPLACEMENT = "displacement"
SERIES = {
    DISPLACEMENT: ("displacement", SPERM_NUMBERS),
    "muscle-leg-tip": ("leg-tip", SPERM_NUMBERS),
    "muscle-heave-only": ("heave-only", (1.4, 1.7, 2.1, 2.6)),
}
THEORY_FROM_SP = 1.1        # the displacement series is held to the theory from this Sp up
THEORY_TOLERANCE = 0.05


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


def designs_at(base, motion: str, sperm_numbers) -> list:
    """Swimmers with the given base motion at every thickness, their lengths set for each Sperm number."""
    out = []
    for h in THICKNESSES_M:
        d = base.replace(tail_thickness_m=h, swimmer_base_motion=motion)
        out += [d.replace(tail_length_m=length_for_sperm_number(d, sp)) for sp in sperm_numbers]
    return out


def series_designs(base, drive: str) -> list:
    """The swimmers of one series: every thickness at the series' Sperm numbers."""
    return designs_at(base, *SERIES[drive])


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


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    base = reference_design(profile)
    designs, drives = [], []
    for drive in SERIES:
        members = series_designs(base, drive)
        designs += members
        drives += [drive] * len(members)
    batch, runs = run_batch(designs, progress, 0.0, 1.0, f"{len(designs)} swimmers")
    rows = [{"drive": drive, "tail_thickness_m": r.design.tail_thickness_m, "tail_length_m": r.design.tail_length_m,
             "sperm_number": r.summary["sperm_number"], "velocity_m_per_s": r.summary["velocity_m_per_s"],
             "forward_velocity_m_per_s": r.summary["forward_velocity_m_per_s"],
             "base_displacement_amplitude_m": r.summary["base_displacement_amplitude_m"],
             "frequency_reynolds_number": r.summary["frequency_reynolds_number"],
             "linear_theory_velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(r.design)}
            for drive, r in zip(drives, runs)]
    table = pd.DataFrame(rows)
    table["theory_deviation"] = table["velocity_m_per_s"] / table["linear_theory_velocity_m_per_s"] - 1.0
    judged = table[table.drive == DISPLACEMENT]
    m = collapse_measures(judged)
    muscle = {drive: collapse_measures(table[table.drive == drive]) for drive in SERIES if drive != DISPLACEMENT}

    held = judged[judged.sperm_number >= THEORY_FROM_SP - 1e-9]
    theory_dev = float(held["theory_deviation"].abs().max())
    worst = held.loc[held["theory_deviation"].abs().idxmax()]
    judged_all_dev = float(judged["theory_deviation"].abs().max())
    others = table[table.drive != DISPLACEMENT]
    muscle_dev = float(others["theory_deviation"].abs().max())
    theory = theory_curves(base)

    ref_v = paper_value("peak_velocity_simulation")
    exp_v = paper_value("peak_velocity_experiment")
    amplitude = base.swimmer_drive_amplitude_m
    checks = [
        Check("peak_velocity", "peak double-tail velocity, 20 um base displacement (parabola in log Sp through the "
              "mean curve's top 3 points)", "m/s", f"paper simulation, {paper_entry('peak_velocity_simulation')['where']}",
              ref_v, m["peak"], 0.10, paper_value=ref_v),
        Check("sperm_number_at_peak", "Sp at the velocity peak", "1",
              f"paper, {paper_entry('sperm_number_at_peak')['where']}", paper_value("sperm_number_at_peak"),
              m["sp_peak"], 0.25, paper_value=paper_value("sperm_number_at_peak")),
        Check("velocity_at_smallest_sp", f"velocity at Sp = {m['smallest_sp']:g} over the peak (bar: below 0.25)", "1",
              "acceptance bar: falls towards zero for small Sp", None, m["smallest"], 0.25, rel_error=m["smallest"]),
        Check("plateau_above_sp4", "largest change between the last two points (Sp > 4) of each thickness, over the peak",
              "1", "acceptance bar: the curve flattens for Sp > 4", None, m["plateau"], 0.20, rel_error=m["plateau"]),
        Check("collapse_spread", "largest spread across thicknesses at one Sp, over the peak", "1",
              "acceptance bar: the curves collapse onto one", None, m["spread"], 0.15, rel_error=m["spread"]),
        Check("linear_theory_agreement", f"largest |v / v_theory - 1| of the displacement series from Sp "
              f"{THEORY_FROM_SP:g} up", "1", "small-amplitude elastohydrodynamics, validation/linear_theory.py", None,
              theory_dev, THEORY_TOLERANCE, rel_error=theory_dev),
        Check("linear_theory_agreement_muscle", "largest |v / v_theory - 1| of the muscle-driven series (leg-tip and "
              "heave-only, every Sp)", "1", "small-amplitude elastohydrodynamics, validation/linear_theory.py", None,
              muscle_dev, linear_theory.AGREEMENT_TOLERANCE, rel_error=muscle_dev),
    ]
    counts = ", ".join(f"{(table.drive == k).sum()} {k}" for k in SERIES)
    leg_tip, heave = muscle["muscle-leg-tip"], muscle["muscle-heave-only"]
    turn = linear_theory.leg_tip_compliance(base)[1] * base.muscle_peak_force_n
    heave_amp = linear_theory.leg_tip_compliance(base)[0] * base.muscle_peak_force_n
    notes = [
        f"Reduced model, {len(designs)} swimmers in one batch ({counts}; {len(THICKNESSES_M)} thicknesses), "
        f"{base.tail_elements} elements per tail, dt = {batch.dt_s:.3g} s, {batch.duration_s:.3g} s simulated, "
        f"velocity fitted from period {base.run_steady_start_periods:g} on; wall time {batch.wall_s:.0f} s.",
        f"Judged series (drive = displacement): each tail base displaced by a {um(amplitude)} "
        f"{base.swimmer_drive_waveform} across the tail at {base.muscle_frequency_hz:g} Hz relative to the head, base "
        f"angle held, the paper's stated input for Figs. S4 and S10. Peak {um(m['peak'])}/s at Sp = "
        f"{m['sp_peak']:.2f}; the paper's simulation gives {um(ref_v)}/s and its experiment {um(exp_v)}/s (ours is "
        f"{m['peak'] / exp_v - 1:+.0%} from the experiment; not a bar). Spread across thicknesses "
        f"{m['spread']:.1%} of the peak.",
        f"Independent check: the small-amplitude theory (linearised tail under S8 drag, thrust balanced against S9 "
        f"and the tails' drag; validation/linear_theory.py, which derives every input from the design's raw fields) "
        f"gives the displacement series within {theory_dev:.1%} from Sp {THEORY_FROM_SP:g} up (worst at h = "
        f"{um(worst.tail_thickness_m)}, Sp = {worst.sperm_number:.2g}) and within {judged_all_dev:.1%} over every Sp. "
        f"On a fine Sp grid it peaks at {um(theory[DISPLACEMENT]['peak'])}/s (Sp "
        f"{theory[DISPLACEMENT]['sp_peak']:.2f}) with a spread of {theory[DISPLACEMENT]['spread']:.0%}.",
        f"Prediction for the muscle-driven scaffold (not judged against the paper): the tail bases move as the "
        f"muscle-loaded leg tips do, {um(heave_amp)} and {turn:.3f} rad per contraction for this design's legs, as "
        f"Eq. S6 pulses. With the turn (drive = muscle-leg-tip) the peak is {um(leg_tip['peak'])}/s at Sp "
        f"{leg_tip['sp_peak']:.2f} and the spread {leg_tip['spread']:.0%}; with heave only (drive = "
        f"muscle-heave-only) the highest velocity is {um(heave['top'])}/s. The theory gives these to within "
        f"{muscle_dev:.1%} (peaks {um(theory['muscle-leg-tip']['peak'])}/s and "
        f"{um(theory['muscle-heave-only']['top'])}/s on its fine grid). The leg tip's turn moves a tail across by "
        f"about theta L / Sp within its bending length, which at one Sp grows with L, i.e. with thickness, so "
        f"this series does not collapse onto one Sp curve.",
    ]
    result = CaseResult(
        case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
        inputs={"tail_base_displacement": {"value": amplitude, "unit": "m", "paper_key": "tail_base_displacement"},
                "tail_thicknesses": {"value": list(THICKNESSES_M), "unit": "m", "paper_key": "tail_thickness"},
                "sperm_numbers": {"value": list(SPERM_NUMBERS), "unit": "1", "paper_key": None},
                "viscosity": {"value": base.fluid_viscosity_pa_s, "unit": "Pa s", "paper_key": "viscosity_experiment"},
                "tail_elements": {"value": base.tail_elements, "unit": "1", "paper_key": "scaffold_elements"},
                "time_step": {"value": batch.dt_s, "unit": "s", "paper_key": "time_step"}},
        provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, {CASE: table})
    return result
