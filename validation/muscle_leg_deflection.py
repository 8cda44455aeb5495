"""Fig. 3B: leg deflection under the muscle model (Eqs. S5-S6) in the full swimmer, and the
full model's swimming velocity against the reduced model's at the same design.

Full model: head, legs, tails, a bundle of muscle rods pinned to the leg tips, contact (S7).
The legs' free length was chosen (see taichi_rods/swimmer_design.py) so that F_peak = 7.64 uN at
the tip of a 100 x 100 um PDMS cantilever gives 20 um. Bars (from the issue): peak active
deflection 20 um within 15%; full and reduced velocities within 20% of each other.
"""
from __future__ import annotations

import time

import pandas as pd

from taichi_rods import provenance
from taichi_rods_validation.common import check_profile, no_progress
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import CaseResult, Check, write_result
from taichi_rods_validation.swimmer_common import NUMERICS, reference_design, run_batch, um

CASE = "muscle-leg-deflection"


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    periods = NUMERICS[profile]["full_periods"]
    # the full model's stable step is below the paper's 1e-7 s (contact stiffness on light leg and
    # muscle nodes), so it always runs at 0.9 x its own estimate
    full = reference_design(profile, swimmer_model="full", run_dt_s=0.0)
    full = full.replace(run_duration_s=periods / full.muscle_frequency_hz)
    reduced = full.replace(swimmer_model="reduced")
    batch, (rf,) = run_batch([full], progress, 0.0, 0.9, "full model")
    _, (rr,) = run_batch([reduced], progress, 0.9, 1.0, "reduced model")
    sf, sr = rf.summary, rr.summary
    rest = sf["leg_rest_deflection_m"]
    table = pd.DataFrame({"time_s": rf.times_s, "leg_deflection_m": rf.leg_deflection_m - rest,
                          "leg_deflection_from_unloaded_m": rf.leg_deflection_m})
    ref = paper_value("leg_deflection")
    v_full, v_red = sf["velocity_m_per_s"], sr["velocity_m_per_s"]
    checks = [
        Check("peak_active_leg_deflection", "peak leg deflection per contraction above the rest-tension level "
              "(median over the contractions after the first period)", "m",
              f"paper, {paper_entry('leg_deflection')['where']}", ref, sf["leg_peak_active_deflection_m"], 0.15,
              paper_value=ref),
        Check("full_vs_reduced_velocity", "full-model swimming velocity against the reduced model's (same design)",
              "m/s", "reduced model: tail bases driven by the closed-form leg-tip motion", v_red, v_full, 0.20),
    ]
    notes = [f"Full model: {len(batch.model.rod_names)} rods ({full.muscle_rods} muscle rods of "
             f"{full.muscle_elements} elements, legs of {full.legs_elements}, tails of {full.tail_elements}), "
             f"dt = {batch.dt_s:.3g} s (stable estimate {batch.stable_dt_s:.3g} s, set by the contact stiffness "
             f"k = {full.contact_stiffness_kg_per_s2:g} kg/s^2 on the lightest nodes), {periods:g} periods, "
             f"wall time {sf['wall_time_s']:.0f} s.",
             f"Leg deflection: rest level {um(rest)} (rest tension {full.muscle_rest_force_n * 1e6:g} uN, ramped in over "
             f"{full.muscle_ramp_s:g} s), peak active {um(sf['leg_peak_active_deflection_m'])}; the reduced model's "
             f"closed-form leg gives {um(sr['leg_deflection_amplitude_m'])}.",
             f"Velocity: full {um(v_full)}/s, reduced {um(v_red)}/s, difference {v_full / v_red - 1:+.1%}."]
    result = CaseResult(case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
                        inputs={"muscle_rest_force": {"value": full.muscle_rest_force_n, "unit": "N", "paper_key": "muscle_rest_force"},
                                "muscle_peak_force": {"value": full.muscle_peak_force_n, "unit": "N", "paper_key": "muscle_peak_force"},
                                "contraction_frequency": {"value": full.muscle_frequency_hz, "unit": "Hz", "paper_key": "contraction_frequency"},
                                "contraction_width_constant": {"value": full.muscle_width_constant_1_per_s2, "unit": "1/s^2", "paper_key": "contraction_width_constant"},
                                "muscle_youngs_modulus": {"value": full.muscle_youngs_modulus_pa, "unit": "Pa", "paper_key": "muscle_youngs_modulus"},
                                "muscle_density": {"value": full.muscle_density_kg_m3, "unit": "kg/m^3", "paper_key": "muscle_density"},
                                "contact_stiffness": {"value": full.contact_stiffness_kg_per_s2, "unit": "kg/s^2", "paper_key": "contact_stiffness"},
                                "contact_damping": {"value": full.contact_damping_kg_per_s, "unit": "kg/s", "paper_key": "contact_damping"},
                                "muscle_elements": {"value": full.muscle_elements, "unit": "1", "paper_key": "muscle_elements"},
                                "leg_thickness": {"value": full.legs_thickness_m, "unit": "m", "paper_key": "leg_thickness"},
                                "head_sphere_diameter": {"value": full.head_sphere_diameter_m, "unit": "m", "paper_key": "head_sphere_diameter"},
                                "time_step": {"value": batch.dt_s, "unit": "s", "paper_key": "time_step"}},
                        provenance=provenance.collect())
    if out_dir is not None:
        summary = pd.DataFrame([{"model": s["model"], "velocity_m_per_s": s["velocity_m_per_s"],
                                 "leg_deflection_amplitude_m": s["leg_deflection_amplitude_m"],
                                 "sperm_number": s["sperm_number"], "dt_s": s["dt_s"], "wall_time_s": s["wall_time_s"]}
                                for s in (sf, sr)])
        write_result(out_dir, result, {CASE: table, "full-vs-reduced": summary})
    return result
