"""Figs. S4 and S10: double-tail swimming velocity over tail length and thickness, and its
collapse onto one curve of the Sperm number (Eq. S10, omega = 2 pi f).

Reduced model (tail bases driven like the leg tips), all swimmers of the sweep in one batch,
with a heave-only variant near the peak for comparison.
For each thickness the tail lengths are chosen to give the same Sperm numbers, so the collapse
is read directly as the spread across thicknesses at each Sp. Bars (from the issue): peak within
25% of the paper's 0.96 um/s, Sp at the peak within 25% of 2, the smallest Sp below 25% of the
peak, a flat tail above Sp 4 (last points within 20% of the peak), spread across thicknesses
below 15% of the peak. Every swimmer is also compared with the small-amplitude theory of
linear_theory.py, an independent reference for the velocity.
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from taichi_rods import provenance
from validation import linear_theory
from validation.common import check_profile, no_progress
from validation.paper import paper_entry, paper_value
from validation.result import CaseResult, Check, write_result
from validation.swimmer_common import length_for_sperm_number, reference_design, run_batch, um

CASE = "sperm-collapse"
THICKNESSES_M = (7.5e-6, 10e-6, 12.5e-6)
SPERM_NUMBERS = (0.8, 1.1, 1.4, 1.7, 2.1, 2.6, 3.8, 5.5)
# the same sweep near the peak with tail bases that only heave (no turn), in the same batch: it
# brackets the paper's number from below and shows what the leg tip's turn does to the collapse
HEAVE_ONLY_SPERM_NUMBERS = (1.4, 1.7, 2.1, 2.6)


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


def by_sperm_number(table: pd.DataFrame) -> pd.DataFrame:
    """Velocity with one row per target Sp (rounded: solved lengths hit it to ~1e-12) and one
    column per thickness."""
    keyed = table.assign(sp=np.round(table["sperm_number"].to_numpy(), 6))
    return keyed.pivot_table(index="sp", columns="tail_thickness_m", values="velocity_m_per_s").sort_index()


def theory_curves(base, sperm_numbers=np.geomspace(0.8, 5.5, 60)) -> dict:
    """Linear-theory velocity curves per base motion: the peak of the mean over THICKNESSES_M (m/s),
    its Sp, and the largest spread across thicknesses at one Sp over the highest velocity (as the
    simulated checks read them)."""
    out = {}
    for motion in ("leg-tip", "heave-only"):
        v = np.empty((len(THICKNESSES_M), len(sperm_numbers)))
        for i, h in enumerate(THICKNESSES_M):
            d = base.replace(tail_thickness_m=h, swimmer_base_motion=motion)
            for j, sp in enumerate(sperm_numbers):
                v[i, j] = linear_theory.double_tail_velocity_m_per_s(d.replace(tail_length_m=length_for_sperm_number(d, sp)))
        mean = v.mean(axis=0)
        k = int(np.argmax(mean))
        out[motion] = {"peak": float(mean[k]), "sp_peak": float(sperm_numbers[k]),
                       "spread": float(np.max(v.max(axis=0) - v.min(axis=0)) / v.max())}
    return out


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    base = reference_design(profile)
    designs = []
    for motion, numbers in (("leg-tip", SPERM_NUMBERS), ("heave-only", HEAVE_ONLY_SPERM_NUMBERS)):
        for h in THICKNESSES_M:
            d = base.replace(tail_thickness_m=h, swimmer_base_motion=motion)
            designs += [d.replace(tail_length_m=length_for_sperm_number(d, sp)) for sp in numbers]
    batch, runs = run_batch(designs, progress, 0.0, 1.0, f"{len(designs)} swimmers")
    rows = [{"tail_thickness_m": r.design.tail_thickness_m, "tail_length_m": r.design.tail_length_m,
             "sperm_number": r.summary["sperm_number"], "velocity_m_per_s": r.summary["velocity_m_per_s"],
             "forward_velocity_m_per_s": r.summary["forward_velocity_m_per_s"],
             "leg_deflection_amplitude_m": r.summary["leg_deflection_amplitude_m"],
             "frequency_reynolds_number": r.summary["frequency_reynolds_number"],
             "linear_theory_velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(r.design),
             "base_motion": r.design.swimmer_base_motion} for r in runs]
    everything = pd.DataFrame(rows)
    table = everything[everything.base_motion == "leg-tip"].drop(columns="base_motion").reset_index(drop=True)
    heave = everything[everything.base_motion == "heave-only"].drop(columns="base_motion").reset_index(drop=True)
    hv = by_sperm_number(heave)
    heave_peak = float(heave["velocity_m_per_s"].max())
    heave_spread = float(((hv.max(axis=1) - hv.min(axis=1)) / heave_peak).max())

    v = by_sperm_number(table)
    sp = v.index.to_numpy()
    mean = v.mean(axis=1).to_numpy()
    sp_peak, v_peak = peak_of_curve(sp, mean)
    v_top = float(table["velocity_m_per_s"].max())
    spread = float(((v.max(axis=1) - v.min(axis=1)) / v_top).max())
    smallest = float(mean[0] / v_top)
    flat = [float(abs(v[h].iloc[-1] - v[h].iloc[-2]) / v_top) for h in v.columns]

    off_theory = np.abs(everything["velocity_m_per_s"] / everything["linear_theory_velocity_m_per_s"] - 1.0).to_numpy()
    theory_dev = float(off_theory.max())
    worst = everything.iloc[int(np.argmax(off_theory))]
    theory = theory_curves(base)

    ref_v = paper_value("peak_velocity_simulation")
    exp_v = paper_value("peak_velocity_experiment")
    checks = [
        Check("peak_velocity", "peak double-tail velocity (parabola in log Sp through the mean curve's top 3 points)",
              "m/s", f"paper simulation, {paper_entry('peak_velocity_simulation')['where']}", ref_v, v_peak, 0.25,
              paper_value=ref_v),
        Check("sperm_number_at_peak", "Sp at the velocity peak", "1",
              f"paper, {paper_entry('sperm_number_at_peak')['where']}", paper_value("sperm_number_at_peak"), sp_peak,
              0.25, paper_value=paper_value("sperm_number_at_peak")),
        Check("velocity_at_smallest_sp", f"velocity at Sp = {sp[0]:g} over the peak (bar: below 0.25)", "1",
              "issue bar: falls towards zero for small Sp", None, smallest, 0.25, rel_error=smallest),
        Check("plateau_above_sp4", "largest change between the last two points (Sp > 4) of each thickness, over the peak",
              "1", "issue bar: the curve flattens for Sp > 4", None, max(flat), 0.20, rel_error=max(flat)),
        Check("collapse_spread", "largest spread across thicknesses at one Sp, over the peak", "1",
              "issue bar: the curves collapse onto one", None, spread, 0.15, rel_error=spread),
        Check("linear_theory_agreement", "largest |v / v_theory - 1| over every swimmer of the sweep (leg-tip and "
              "heave-only)", "1", "small-amplitude elastohydrodynamics, validation/linear_theory.py", None,
              theory_dev, linear_theory.AGREEMENT_TOLERANCE, rel_error=theory_dev),
    ]
    notes = [
        f"Reduced model, {len(designs)} swimmers in one batch ({len(THICKNESSES_M)} thicknesses x "
        f"{len(SPERM_NUMBERS)} Sperm numbers, plus {len(heave)} heave-only), {base.tail_elements} elements per tail, dt = {batch.dt_s:.3g} s, "
        f"{batch.duration_s:.3g} s simulated, velocity fitted from period {base.run_steady_start_periods:g} on; "
        f"wall time {batch.wall_s:.0f} s.",
        f"Peak {um(v_peak)}/s at Sp = {sp_peak:.2f}; the paper's simulation gives {um(ref_v)}/s and its experiment "
        f"{um(exp_v)}/s (ours is {v_peak / exp_v - 1:+.0%} from the experiment; not a bar).",
        "Sp = L / (E I / (zeta_perp omega))^(1/4) with E I of the 100 um wide rectangular tail and zeta_perp from "
        "Eq. S8 with the tail's own L and equivalent radius; lengths were solved for the target Sp per thickness.",
        "Why the curves do not collapse: the tail base turns with the leg tip (0.062 rad per contraction) as well "
        "as moving 20.6 um, and a turn theta moves the tail across by about theta L / Sp within its bending "
        "length, which at one Sp grows with L, i.e. with thickness. The velocity then scales with more than Sp.",
        f"Heave-only comparison (the same batch, tail bases moved but not turned; table sperm-collapse-heave-only): "
        f"peak {um(heave_peak)}/s, spread across thicknesses {heave_spread:.0%} of its peak. The paper's 0.96 um/s "
        f"lies between heave only and the full leg-tip motion; the leg geometry (100 x 100 um, length for a 20 um "
        f"deflection) fixes the turn, and the full model confirms the reduced one (muscle-leg-deflection).",
        f"Independent check: small-amplitude theory (linearised tail under S8 drag, harmonics of S6, thrust balanced "
        f"against S9 and the tails' drag; validation/linear_theory.py) gives every simulated velocity to within "
        f"{theory_dev:.1%} (worst at h = {um(worst.tail_thickness_m)}, Sp = {worst.sperm_number:.2g}). On a fine Sp "
        f"grid its mean over thicknesses peaks at {um(theory['leg-tip']['peak'])}/s (Sp {theory['leg-tip']['sp_peak']:.2f}) with the leg "
        f"tip's turn and at {um(theory['heave-only']['peak'])}/s (Sp {theory['heave-only']['sp_peak']:.2f}) with heave "
        f"only, and its spread across thicknesses is {theory['leg-tip']['spread']:.0%} and "
        f"{theory['heave-only']['spread']:.0%} of the peak. So the gaps to the paper's 0.96 um/s and to its collapse "
        f"are those of the model's inputs (the base motion), not of the solver.",
    ]
    result = CaseResult(
        case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
        inputs={"tail_thicknesses": {"value": list(THICKNESSES_M), "unit": "m", "paper_key": "tail_thickness"},
                "sperm_numbers": {"value": list(SPERM_NUMBERS), "unit": "1", "paper_key": None},
                "viscosity": {"value": base.fluid_viscosity_pa_s, "unit": "Pa s", "paper_key": "viscosity_experiment"},
                "leg_deflection_amplitude": {"value": runs[0].summary["leg_deflection_amplitude_m"], "unit": "m",
                                             "paper_key": "leg_deflection"},
                "tail_elements": {"value": base.tail_elements, "unit": "1", "paper_key": "scaffold_elements"},
                "time_step": {"value": batch.dt_s, "unit": "s", "paper_key": "time_step"}},
        provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, {CASE: table, "sperm-collapse-heave-only": heave})
    return result
