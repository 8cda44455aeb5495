"""Fig. 3B: leg deflection under the muscle model (Eqs. S5-S6) in the full swimmer, and the
full model's swimming velocity against the reduced model's at the same design.

Full model: head, legs, tails, a bundle of muscle rods pinned to the leg tips, contact (S7).
The legs' free length was chosen (see taichi_rods/swimmer/design.py) so that F_peak = 7.64 uN at
the tip of a 100 x 100 um PDMS cantilever gives 20 um. Bars (from the issue): peak active
deflection 20 um within 15%; full and reduced velocities within 20% of each other.
"""
from __future__ import annotations

from types import SimpleNamespace

import pandas as pd

from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import format_um, run_batch, swimmer_design, swimmer_settings

DEFLECTION_TOLERANCE = 0.15
VELOCITY_TOLERANCE = 0.20


def simulate(settings, progress):
    """The full model, then the reduced model at the same design."""
    # the full model's stable step is below the paper's 1e-7 s (contact stiffness on light leg and
    # muscle nodes), so it always runs at 0.9 x its own estimate
    full = swimmer_design(settings, swimmer_model="full", run_dt_s=0.0)
    reduced = full.replace(swimmer_model="reduced")
    batch, (rf,) = run_batch([full], progress, 0.0, 0.9, "full model")
    _, (rr,) = run_batch([reduced], progress, 0.9, 1.0, "reduced model")
    return SimpleNamespace(design=full, batch=batch, full=rf, reduced=rr)


def measure(settings, sim) -> Measured:
    """The leg deflection over time (from its rest-tension level), and both models' summaries."""
    sf, sr = sim.full.summary, sim.reduced.summary
    rest = sf["leg_rest_deflection_m"]
    table = pd.DataFrame({"time_s": sim.full.times_s, "leg_deflection_m": sim.full.leg_deflection_m - rest,
                          "leg_deflection_from_unloaded_m": sim.full.leg_deflection_m})
    summary = pd.DataFrame([{"model": s["model"], "velocity_m_per_s": s["velocity_m_per_s"],
                             "leg_deflection_amplitude_m": s["leg_deflection_amplitude_m"],
                             "sperm_number": s["sperm_number"], "dt_s": s["dt_s"], "wall_time_s": s["wall_time_s"]}
                            for s in (sf, sr)])
    return Measured(table, {"full-vs-reduced": summary}, sim=sim, full=sf, reduced=sr,
                    rest_deflection=rest)


def checks(settings, m: Measured) -> list[Check]:
    ref = paper_value("leg_deflection")
    return [
        Check("peak_active_leg_deflection", "peak leg deflection per contraction above the rest-tension level "
              "(median over the contractions after the first period)", "m",
              f"paper, {paper_entry('leg_deflection')['where']}", ref, m.full["leg_peak_active_deflection_m"],
              DEFLECTION_TOLERANCE, paper_value=ref),
        Check("full_vs_reduced_velocity", "full-model swimming velocity against the reduced model's (same design)",
              "m/s", "reduced model: tail bases driven by the closed-form leg-tip motion",
              m.reduced["velocity_m_per_s"], m.full["velocity_m_per_s"], VELOCITY_TOLERANCE),
    ]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    full, batch, sf, sr = m.sim.design, m.sim.batch, m.full, m.reduced
    v_full, v_red = sf["velocity_m_per_s"], sr["velocity_m_per_s"]
    return [f"Full model: {len(batch.model.rod_names)} rods ({full.muscle_rods} muscle rods of "
            f"{full.muscle_elements} elements, legs of {full.legs_elements}, tails of {full.tail_elements}), "
            f"dt = {batch.dt_s:.3g} s (0.9 x the stable estimate {batch.stable_dt_s:.3g} s; contact stiffness "
            f"k = {full.contact_stiffness_kg_per_s2:g} kg/s^2), {settings['periods']:g} periods, "
            f"wall time {sf['wall_time_s']:.0f} s.",
            f"Leg deflection: rest level {format_um(m.rest_deflection)} (rest tension "
            f"{full.muscle_rest_force_n * 1e6:g} uN, ramped in over {full.muscle_ramp_s:g} s), peak active "
            f"{format_um(sf['leg_peak_active_deflection_m'])}; the reduced model's closed-form leg gives "
            f"{format_um(sr['leg_deflection_amplitude_m'])}.",
            f"Velocity: full {format_um(v_full)}/s, reduced {format_um(v_red)}/s, "
            f"difference {v_full / v_red - 1:+.1%}."]


def inputs(settings, m: Measured) -> dict[str, dict]:
    return {**inputs_from(m.sim.design, "muscle_rest_force_n", "muscle_peak_force_n", "muscle_frequency_hz",
                          "muscle_width_constant_1_per_s2", "muscle_youngs_modulus_pa", "muscle_density_kg_m3",
                          "contact_stiffness_kg_per_s2", "contact_damping_kg_per_s", "muscle_elements",
                          "legs_thickness_m", "head_sphere_diameter_m"),
            "time_step": used_input(m.sim.batch.dt_s, paper_key="time_step")}


CASE = Case(
    name="muscle-leg-deflection",
    settings=per_profile(fast=swimmer_settings("fast", periods=5.0), paper=swimmer_settings("paper", periods=12.0)),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("time_s", "leg_deflection_m"))
