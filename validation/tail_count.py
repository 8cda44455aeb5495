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

import numpy as np
import pandas as pd

from taichi_rods import provenance
from taichi_rods_validation.common import check_profile, no_progress
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import CaseResult, Check, write_result
from taichi_rods_validation.sperm_collapse import DISPLACEMENT, THICKNESSES_M, designs_at
from taichi_rods_validation.swimmer_common import NUMERICS, at_least, fluid_force_balance, reference_design, run_batch, um

CASE = "tail-count"
MIN_RATIO = 5.0
# lengths per thickness at these Sperm numbers of the tail (Eq. S10): Fig. S4's lengths, placed
# so that every thickness has its peak (Sp ~ 2) inside
SPERM_NUMBERS = (0.8, 1.4, 1.7, 2.1, 2.6, 3.8)
MUSCLE = "muscle-leg-tip"
BALANCE_TOLERANCE = 0.01
CONVERGENCE_TOLERANCE = 0.02
CONVERGED_THICKNESS_M = 10e-6


def _row(name: str, drive: str, r) -> dict:
    s = r.summary
    return {"design": name, "drive": drive, "tail_thickness_m": r.design.tail_thickness_m,
            "tail_length_m": r.design.tail_length_m, "sperm_number": s["sperm_number"],
            "velocity_m_per_s": s["velocity_m_per_s"], "head_lateral_amplitude_m": s["head_lateral_amplitude_m"],
            "head_yaw_amplitude_rad": s["head_yaw_amplitude_rad"],
            "forward_velocity_m_per_s": s["forward_velocity_m_per_s"],
            "base_displacement_amplitude_m": s["base_displacement_amplitude_m"]}


def refined(design):
    """The design at the paper's element count and the automatic time step that goes with it
    (0.9 x its stable estimate; the convergence run of the single tail)."""
    return design.replace(tail_elements=NUMERICS["paper"]["tail_elements"], run_dt_s=0.0)


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    base = reference_design(profile)
    grid = designs_at(base, "displacement", SPERM_NUMBERS)
    muscle = base.replace(swimmer_base_motion="leg-tip")
    rows, runs_by = [], {}
    batches = []
    for k, (name, count) in enumerate((("double tail", 2), ("single tail", 1))):
        designs = [d.replace(swimmer_tail_count=count) for d in grid + [muscle]]
        batch, runs = run_batch(designs, progress, 0.4 * k, 0.4 * (k + 1), f"{len(designs)} {name} swimmers")
        batches.append(batch)
        runs_by[name] = runs
        rows += [_row(name, DISPLACEMENT, r) for r in runs[:-1]] + [_row(name, MUSCLE, runs[-1])]
    table = pd.DataFrame(rows)
    disp = table[table.drive == DISPLACEMENT]
    double, single = (disp[disp.design == n].reset_index(drop=True) for n in ("double tail", "single tail"))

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
    ratio_table = pd.DataFrame(ratios)

    # the single tail at the 10 um peak: force balance of its run, and the same design refined
    at = ratio_table.index[np.isclose(ratio_table.tail_thickness_m, CONVERGED_THICKNESS_M)][0]
    j = int(single.index[np.isclose(single.tail_thickness_m, CONVERGED_THICKNESS_M)
                         & np.isclose(single.tail_length_m, ratio_table.loc[at, "peak_length_m"])][0])
    single_run = runs_by["single tail"][j]
    balance = fluid_force_balance(single_run, batches[1].period_s)
    fine_batch, (fine,) = run_batch([refined(single_run.design)], progress, 0.8, 1.0,
                                    "single tail, refined")
    v_fast, v_fine = single_run.summary["velocity_m_per_s"], fine.summary["velocity_m_per_s"]

    paper_ratio = paper_value("tail_count_speed_ratio")
    where = paper_entry("tail_count_speed_ratio")["where"]
    checks = [at_least(f"double_over_single_velocity_{h * 1e6:g}um",
                       f"double-tail over single-tail velocity at the double tail's peak length, {h * 1e6:g} um tails "
                       f"(bar: at least {MIN_RATIO:g})", f"paper: about an order of magnitude, {where}",
                       paper_ratio, r, MIN_RATIO, paper_value=paper_ratio)
              for h, r in zip(ratio_table.tail_thickness_m, ratio_table.ratio)]
    checks += [
        Check("single_tail_force_balance", f"single tail at the {CONVERGED_THICKNESS_M * 1e6:g} um peak length: mean "
              "fluid force on the tail over the last period against the head sphere's drag at its mean velocity",
              "N", "momentum balance over a period: F_tail = 6 pi mu R <v> (S9)", balance[1], balance[0],
              BALANCE_TOLERANCE, rel_error=balance[2]),
        Check("single_tail_convergence", f"single tail at the {CONVERGED_THICKNESS_M * 1e6:g} um peak length: "
              f"velocity against the same design with {fine.design.tail_elements} elements, dt "
              f"{fine_batch.dt_s:.3g} s",
              "m/s", "the refined run", v_fine, v_fast, CONVERGENCE_TOLERANCE),
    ]
    m_double, m_single = (table[(table.drive == MUSCLE) & (table.design == n)].iloc[0]
                          for n in ("double tail", "single tail"))
    notes = [
        f"Reduced model, tail bases displaced by a {um(base.swimmer_drive_amplitude_m)} "
        f"{base.swimmer_drive_waveform} across the tail (the paper's input for Fig. S4); {len(grid)} lengths x "
        f"thicknesses per design, double and single tail in two batches, dt = {batches[0].dt_s:.3g} s; wall time "
        f"{sum(b.wall_s for b in batches) + fine_batch.wall_s:.0f} s.",
        "Double/single velocity at the double tail's peak length: " + "; ".join(
            f"h = {um(r.tail_thickness_m)}, L = {r.peak_length_m * 1e3:.2f} mm: {um(r.double_velocity_m_per_s)}/s "
            f"against {um(r.single_velocity_m_per_s)}/s, ratio {r.ratio:.2f}" for r in ratio_table.itertuples())
        + f" (paper: about {paper_ratio:g}).",
        "Why the single tail is slower, measured at the same peak lengths: its head swings "
        + ", ".join(f"{um(r.single_head_lateral_amplitude_m)}" for r in ratio_table.itertuples())
        + " across its path and yaws "
        + ", ".join(f"{r.single_head_yaw_amplitude_rad:.3f} rad" for r in ratio_table.itertuples())
        + f" per contraction (double tail: {um(ratio_table.double_head_lateral_amplitude_m.max())} at most), so part "
        f"of the base's {um(base.swimmer_drive_amplitude_m)} goes into moving the head instead of the tail, and the "
        "head's swing costs drag."
        + ("" if ratio_table.ratio.min() >= MIN_RATIO else
           f" Below the bar of {MIN_RATIO:g} the single tail loses less to its head's swing than the paper's order of "
           "magnitude needs."),
        f"Single tail at the {CONVERGED_THICKNESS_M * 1e6:g} um peak: tail fluid force {balance[0]:.4g} N against head "
        f"drag {balance[1]:.4g} N ({balance[2]:.2%} apart); velocity {um(v_fast)}/s against {um(v_fine)}/s refined "
        f"({v_fast / v_fine - 1:+.2%}).",
        f"Muscle-driven reference scaffold (1 mm x 10 um tails, bases moved and turned as the leg tips; a prediction, "
        f"not judged): double {um(m_double.velocity_m_per_s)}/s, single {um(m_single.velocity_m_per_s)}/s, ratio "
        f"{m_double.velocity_m_per_s / m_single.velocity_m_per_s:.2f}.",
        f"A ratio check passes when the ratio is at least {MIN_RATIO:g}; its rel. error is how far below it falls.",
    ]
    result = CaseResult(
        case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
        inputs={"tail_base_displacement": {"value": base.swimmer_drive_amplitude_m, "unit": "m",
                                           "paper_key": "tail_base_displacement"},
                "tail_thicknesses": {"value": list(THICKNESSES_M), "unit": "m", "paper_key": "tail_thickness"},
                "sperm_numbers": {"value": list(SPERM_NUMBERS), "unit": "1", "paper_key": None},
                "tail_elements": {"value": base.tail_elements, "unit": "1", "paper_key": "scaffold_elements"},
                "time_step": {"value": batches[0].dt_s, "unit": "s", "paper_key": "time_step"}},
        provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, {CASE: table, "tail-count-ratios": ratio_table})
    return result
