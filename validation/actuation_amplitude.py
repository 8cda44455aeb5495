"""Fig. S11: swimming velocity of the double-tail swimmer for "hypothetical actuators" whose
muscle force is scaled to give leg deflections of 10 to 40 um (the real one gives 20 um).

Reduced model, one batch. Bar (from the issue): 40 um gives at least 2.5x the velocity at 20 um.
The exponent of velocity vs amplitude is reported (small-amplitude theory: 2), and each velocity
is compared with the small-amplitude theory of linear_theory.py at the same inputs.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.swimmer.build import leg_compliance
from taichi_rods_validation import implicit_companion, linear_theory
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import (at_least_check, format_um, run_batch, swimmer_design,
                                                   swimmer_settings, velocity_exponent)

DEFLECTIONS_M = (10e-6, 15e-6, 20e-6, 30e-6, 40e-6)
MIN_RATIO = 2.5
IMPLICIT_AGREEMENT = 0.01  # the 40 um / 20 um ratio, implicit against Verlet
SQUARE_LAW_RATIO = (40e-6 / 20e-6) ** 2  # what v ~ A^2 would give for 40 um over 20 um


def simulate(settings, progress):
    """The reference swimmer with its muscle's peak force scaled to each leg deflection, one batch."""
    base = swimmer_design(settings)
    per_newton = leg_compliance(base).deflection_m_per_n
    designs = [base.replace(muscle_peak_force_n=a / per_newton) for a in DEFLECTIONS_M]
    companion = implicit_companion.wanted(settings)
    (batch, runs), wall = implicit_companion.timed(lambda: run_batch(
        designs, progress, 0.0, 0.8 if companion else 1.0, f"{len(designs)} actuators"))
    implicit = None
    if companion:  # the same actuators with the implicit integrator
        (_, runs_i), wall_i = implicit_companion.timed(lambda: run_batch(
            implicit_companion.implicit_designs(designs), progress, 0.8, 1.0, f"{len(designs)} actuators, implicit"))
        implicit = SimpleNamespace(runs=runs_i, wall_s=wall_i, verlet_wall_s=wall)
    return SimpleNamespace(base=base, batch=batch, runs=runs, implicit=implicit)


def measure(settings, sim) -> Measured:
    """Velocity against leg deflection, ours and the small-amplitude theory's, and the fitted exponents."""
    table = pd.DataFrame([{"leg_deflection_m": r.summary["leg_deflection_amplitude_m"],
                           "muscle_peak_force_n": r.design.muscle_peak_force_n,
                           "velocity_m_per_s": r.summary["velocity_m_per_s"],
                           "linear_theory_velocity_m_per_s": linear_theory.double_tail_velocity_m_per_s(r.design)}
                          for r in sim.runs])
    v = dict(zip(DEFLECTIONS_M, table["velocity_m_per_s"]))
    exponent = velocity_exponent(table["leg_deflection_m"], table["velocity_m_per_s"])
    small = velocity_exponent(table["leg_deflection_m"][:3], table["velocity_m_per_s"][:3])
    theory = dict(zip(DEFLECTIONS_M, table["linear_theory_velocity_m_per_s"]))
    fit = pd.DataFrame([{"fit_range": "10-40 um", "velocity_exponent": exponent},
                        {"fit_range": "10-20 um", "velocity_exponent": small}])
    return Measured(
        table, {"actuation-amplitude-fit": fit}, sim=sim,
        ratio=v[40e-6] / v[20e-6], exponent=exponent, small_exponent=small,
        theory_ratio=float(theory[40e-6] / theory[20e-6]),
        theory_exponent=velocity_exponent(table["leg_deflection_m"], table["linear_theory_velocity_m_per_s"]),
        deviation=float(np.max(np.abs(table["velocity_m_per_s"] / table["linear_theory_velocity_m_per_s"] - 1.0))),
        implicit_ratio=None if sim.implicit is None else
        sim.implicit.runs[DEFLECTIONS_M.index(40e-6)].summary["velocity_m_per_s"]
        / sim.implicit.runs[DEFLECTIONS_M.index(20e-6)].summary["velocity_m_per_s"])


def checks(settings, m: Measured) -> list[Check]:
    return [at_least_check("velocity_ratio_40um_over_20um", "velocity at 40 um over velocity at 20 um (bar: at least "
                           f"{MIN_RATIO:g})", "issue bar; paper Fig. S11: several times higher velocity", MIN_RATIO,
                           m.ratio, MIN_RATIO),
            Check("linear_theory_agreement", "largest |v / v_theory - 1| over the five actuators", "1",
                  "small-amplitude elastohydrodynamics, validation/linear_theory.py", None, m.deviation,
                  linear_theory.AGREEMENT_TOLERANCE, rel_error=m.deviation),
            *([] if m.implicit_ratio is None else [implicit_companion.agreement(
                "implicit_velocity_ratio", "velocity at 40 um over velocity at 20 um", "1", m.ratio, m.implicit_ratio,
                IMPLICIT_AGREEMENT)])]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    theory = (f"Small-amplitude theory (validation/linear_theory.py) at the same inputs: 40 um / 20 um = "
              f"{m.theory_ratio:.2f}, exponent {m.theory_exponent:.2f}; the simulated velocities are within "
              f"{m.deviation:.1%} of it.")
    if m.theory_ratio < SQUARE_LAW_RATIO:
        theory += (f" Its ratio is below the {SQUARE_LAW_RATIO:g} of v ~ A^2 because a stronger muscle also turns "
                   "the tails' mean direction further inward.")
    return [f"Velocities {', '.join(format_um(x) + '/s' for x in m.table['velocity_m_per_s'])} at leg deflections "
            f"{', '.join(format_um(a) for a in DEFLECTIONS_M)}; 40 um / 20 um = {m.ratio:.2f}.",
            f"Fitted exponent v ~ A^n over 10-40 um: n = {m.exponent:.2f} (10-20 um: {m.small_exponent:.2f}).",
            theory,
            "The muscle peak force is scaled by the leg's closed-form compliance (bending plus shear) to hit each "
            "deflection; the rest tension is unchanged.",
            *([] if m.sim.implicit is None else [
                f"Implicit integrator (BDF2, {m.sim.base.run_implicit_steps_per_period} steps per contraction period): "
                f"40 um / 20 um = {m.implicit_ratio:.3f}, in {m.sim.implicit.wall_s:.0f} s against Verlet's "
                f"{m.sim.implicit.verlet_wall_s:.0f} s."])]


def inputs(settings, m: Measured) -> dict[str, dict]:
    return {"leg_deflections": used_input(list(DEFLECTIONS_M), "m"),
            **inputs_from(m.sim.base, "muscle_rest_force_n"),
            "time_step": used_input(m.sim.batch.dt_s, paper_key="time_step")}


CASE = Case(
    name="actuation-amplitude",
    settings=per_profile(fast=swimmer_settings("fast"), paper=swimmer_settings("paper")),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("leg_deflection_m", "muscle_peak_force_n", "velocity_m_per_s"))
