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

from taichi_rods_validation import implicit_companion
from taichi_rods_validation.case import Case, Measured, inputs_from, integrator_of, per_profile, used_input
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import format_um, run_batch, swimmer_design, swimmer_settings

DEFLECTION_TOLERANCE = 0.15
VELOCITY_TOLERANCE = 0.20
IMPLICIT_AGREEMENT = 0.01  # the full model's peak leg deflection, implicit against Verlet
IMPLICIT_TABLE = "muscle-leg-deflection-implicit"  # the full model by each integrator, and the implicit at half its step


def simulate(settings, progress):
    """The full model, then the reduced model at the same design; with Verlet, the full model
    again with the implicit integrator, at its step and at half of it."""
    # the full model's stable step is below the paper's 1e-7 s (contact stiffness on light leg and
    # muscle nodes), so it always runs at 0.9 x its own estimate
    full = swimmer_design(settings, swimmer_model="full", run_dt_s=0.0)
    reduced = full.replace(swimmer_model="reduced")
    companion = implicit_companion.wanted(settings)
    end = 0.8 if companion else 0.9
    (batch, (rf,)), wall = implicit_companion.timed(lambda: run_batch([full], progress, 0.0, end, "full model"))
    _, (rr,) = run_batch([reduced], progress, end, end + 0.1, "reduced model")
    implicit = None
    if companion:
        (_, (at_step,)), wall_i = implicit_companion.timed(lambda: run_batch(
            implicit_companion.implicit_designs([full]), progress, 0.9, 0.95, "full model, implicit"))
        (_, (at_half,)), wall_h = implicit_companion.timed(lambda: run_batch(
            implicit_companion.implicit_designs([full], halved=True), progress, 0.95, 1.0,
            "full model, implicit at half its step"))
        implicit = SimpleNamespace(run=at_step, half=at_half, wall_s=wall_i, half_wall_s=wall_h, verlet_wall_s=wall)
    return SimpleNamespace(design=full, batch=batch, full=rf, reduced=rr, implicit=implicit)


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
    extra = {"full-vs-reduced": summary}
    if sim.implicit is not None:
        extra[IMPLICIT_TABLE] = pd.DataFrame([
            {"integrator": name, "dt_s": r.summary["dt_s"],
             "leg_peak_active_deflection_m": r.summary["leg_peak_active_deflection_m"],
             "velocity_m_per_s": r.summary["velocity_m_per_s"], "wall_time_s": wall}
            for name, r, wall in (("verlet", sim.full, sim.implicit.verlet_wall_s),
                                  ("implicit", sim.implicit.run, sim.implicit.wall_s),
                                  ("implicit, half step", sim.implicit.half, sim.implicit.half_wall_s))])
    return Measured(table, extra, sim=sim, full=sf, reduced=sr, rest_deflection=rest)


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
        *implicit_checks(m),
    ]


def implicit_checks(m: Measured) -> list[Check]:
    """The full model's peak leg deflection and velocity by the implicit integrator against Verlet's
    and against itself at half the step (implicit_companion.py)."""
    if m.sim.implicit is None:
        return []
    at, half = m.sim.implicit.run.summary, m.sim.implicit.half.summary
    peak = "peak leg deflection per contraction above the rest-tension level, full model"
    return [implicit_companion.agreement("implicit_leg_deflection", peak, "m", m.full["leg_peak_active_deflection_m"],
                                         at["leg_peak_active_deflection_m"], IMPLICIT_AGREEMENT),
            implicit_companion.step_halving("implicit_step_halving_leg_deflection", peak, "m",
                                            at["leg_peak_active_deflection_m"], half["leg_peak_active_deflection_m"]),
            implicit_companion.step_halving("implicit_step_halving_velocity", "swimming velocity, full model", "m/s",
                                            at["velocity_m_per_s"], half["velocity_m_per_s"])]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    full, batch, sf, sr = m.sim.design, m.sim.batch, m.full, m.reduced
    v_full, v_red = sf["velocity_m_per_s"], sr["velocity_m_per_s"]
    step = (f"implicit, {full.run_implicit_steps_per_period} steps per contraction period; Verlet's stable "
            f"estimate {batch.stable_dt_s:.3g} s" if integrator_of(settings) == "implicit"
            else f"0.9 x the stable estimate {batch.stable_dt_s:.3g} s")
    return [f"Full model: {len(batch.model.rod_names)} rods ({full.muscle_rods} muscle rods of "
            f"{full.muscle_elements} elements, legs of {full.legs_elements}, tails of {full.tail_elements}), "
            f"dt = {batch.dt_s:.3g} s ({step}; contact stiffness "
            f"k = {full.contact_stiffness_kg_per_s2:g} kg/s^2), {settings['periods']:g} periods, "
            f"wall time {sf['wall_time_s']:.0f} s.",
            f"Leg deflection: rest level {format_um(m.rest_deflection)} (rest tension "
            f"{full.muscle_rest_force_n * 1e6:g} uN, ramped in over {full.muscle_ramp_s:g} s), peak active "
            f"{format_um(sf['leg_peak_active_deflection_m'])}; the reduced model's closed-form leg gives "
            f"{format_um(sr['leg_deflection_amplitude_m'])}.",
            f"Velocity: full {format_um(v_full)}/s, reduced {format_um(v_red)}/s, "
            f"difference {v_full / v_red - 1:+.1%}.",
            *([] if m.sim.implicit is None else [
                f"Implicit integrator (BDF2, {full.run_implicit_steps_per_period} steps per contraction period, the "
                f"contact pairs held over each step) on the full model: {m.sim.implicit.wall_s:.0f} s against "
                f"Verlet's {m.sim.implicit.verlet_wall_s:.0f} s ({m.sim.implicit.verlet_wall_s / m.sim.implicit.wall_s:.1f}x "
                f"less wall time, this run); peak leg deflection "
                f"{format_um(m.sim.implicit.run.summary['leg_peak_active_deflection_m'])}, velocity "
                f"{format_um(m.sim.implicit.run.summary['velocity_m_per_s'])}/s; both integrators and the half step "
                f"in {IMPLICIT_TABLE}."])]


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
