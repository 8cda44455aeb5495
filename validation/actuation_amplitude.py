"""Fig. S11: swimming velocity of the double-tail swimmer for "hypothetical actuators" whose
muscle force is scaled to give leg deflections of 10 to 40 um (the real one gives 20 um).

Reduced model, one batch. Bar (from the issue): 40 um gives at least 2.5x the velocity at 20 um.
The exponent of velocity vs amplitude is reported (small-amplitude theory: 2), and each velocity
is compared with the small-amplitude theory of linear_theory.py at the same inputs.
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from taichi_rods import provenance
from taichi_rods.swimmer.build import leg_compliance
from taichi_rods_validation import linear_theory
from taichi_rods_validation.common import check_profile, no_progress
from taichi_rods_validation.result import Check, CaseResult, write_result
from taichi_rods_validation.swimmer_common import at_least, reference_design, run_batch, um, velocity_exponent

CASE = "actuation-amplitude"
DEFLECTIONS_M = (10e-6, 15e-6, 20e-6, 30e-6, 40e-6)
MIN_RATIO = 2.5


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    base = reference_design(profile)
    per_newton = leg_compliance(base).deflection_m_per_n
    designs = [base.replace(muscle_peak_force_n=a / per_newton) for a in DEFLECTIONS_M]
    batch, runs = run_batch(designs, progress, 0.0, 1.0, f"{len(designs)} actuators")
    table = pd.DataFrame([{"leg_deflection_m": r.summary["leg_deflection_amplitude_m"],
                           "muscle_peak_force_n": r.design.muscle_peak_force_n,
                           "velocity_m_per_s": r.summary["velocity_m_per_s"],
                           "linear_theory_velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(r.design)}
                          for r in runs])
    v = dict(zip(DEFLECTIONS_M, table["velocity_m_per_s"]))
    ratio = v[40e-6] / v[20e-6]
    exponent = velocity_exponent(table["leg_deflection_m"], table["velocity_m_per_s"])
    small = velocity_exponent(table["leg_deflection_m"][:3], table["velocity_m_per_s"][:3])
    checks = [at_least("velocity_ratio_40um_over_20um", "velocity at 40 um over velocity at 20 um (bar: at least 2.5)",
                       "issue bar; paper Fig. S11: several times higher velocity", MIN_RATIO, ratio, MIN_RATIO)]
    theory = dict(zip(DEFLECTIONS_M, table["linear_theory_velocity_m_per_s"]))
    theory_ratio = float(theory[40e-6] / theory[20e-6])
    deviation = float(np.max(np.abs(table["velocity_m_per_s"] / table["linear_theory_velocity_m_per_s"] - 1.0)))
    checks.append(Check("linear_theory_agreement", "largest |v / v_theory - 1| over the five actuators", "1",
                        "small-amplitude elastohydrodynamics, validation/linear_theory.py", None, deviation,
                        linear_theory.AGREEMENT_TOLERANCE, rel_error=deviation))
    notes = [f"Velocities {', '.join(um(x) + '/s' for x in table['velocity_m_per_s'])} at leg deflections "
             f"{', '.join(um(a) for a in DEFLECTIONS_M)}; 40 um / 20 um = {ratio:.2f}.",
             f"Fitted exponent v ~ A^n over 10-40 um: n = {exponent:.2f} (10-20 um: {small:.2f}); small-amplitude "
             "theory gives 2.",
             f"Small-amplitude theory (validation/linear_theory.py) at the same inputs: 40 um / 20 um = "
             f"{theory_ratio:.2f}; the simulated velocities are within {deviation:.1%} of it. Its ratio is below 4 "
             "because a stronger muscle also turns the tails' mean direction further inward.",
             "The muscle peak force is scaled by the leg's closed-form compliance (bending plus shear) to hit each "
             "deflection; the rest tension is unchanged."]
    result = CaseResult(case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
                        inputs={"leg_deflections": {"value": list(DEFLECTIONS_M), "unit": "m", "paper_key": None},
                                "time_step": {"value": batch.dt_s, "unit": "s", "paper_key": "time_step"}},
                        provenance=provenance.collect())
    if out_dir is not None:
        fit = pd.DataFrame([{"fit_range": "10-40 um", "velocity_exponent": exponent},
                            {"fit_range": "10-20 um", "velocity_exponent": small}])
        write_result(out_dir, result, {CASE: table, "actuation-amplitude-fit": fit})
    return result
