"""Figs. S3c-h and Table S3: a 1 mm tail in fluid with slender body theory (Eq. S8).

Case 1: base displaced by a 20 um, 1.25 Hz triangle wave, base directors held, free tip.
Case 2: base clamped, a 1.5 nN, 1.25 Hz triangle-wave force on the tip.
Viscosity 0.60 mPa s. Reference: validation/references/beam_fd.py, a linear Euler-Bernoulli
beam with resistive-force drag zeta_perp on finite differences, integrated by scipy, run on
the same inputs. Compared over the last period: the RMS tip-displacement difference relative
to the reference amplitude; the tip amplitudes against the paper's ~20 um and ~33 um; and the
Re_f column of Table S3.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.model import geometry
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Triangle
from taichi_rods_validation import implicit_companion
from taichi_rods_validation.case import Case, Measured, integrator_of, per_profile, used_input
from taichi_rods_validation.common import Tail, finished_records
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.references.beam_fd import simulate_base_driven, simulate_tip_force
from taichi_rods_validation.result import Check

AMPLITUDE_TOLERANCE = 0.10
IMPLICIT_AGREEMENT = 1e-3  # the implicit integrator's tip amplitudes against Verlet's
TIMESERIES_TOLERANCE = 0.05
STUDIES = (1, 2)  # Case 1: base-driven; Case 2: tip force


def two_digit_tolerance(paper: float) -> float:
    """Relative half-unit of the second significant digit: passing means equal to two digits."""
    exponent = math.floor(math.log10(abs(paper)))
    return 0.5 * 10.0 ** (exponent - 1) / abs(paper)


def _systems(tail: Tail, settings, mu: float, f: float) -> list[System]:
    out = []
    for study in STUDIES:
        rod = cantilever_tail(length_m=tail.length_m, width_m=tail.width_m, thickness_m=tail.thickness_m,
                              n_elements=settings["n_elements"], youngs_modulus_pa=tail.youngs_modulus_pa,
                              density_kg_m3=tail.density_kg_m3)
        s = System()
        i = s.add_rod(rod)
        s.add_slender_body_drag(i, mu, length_m=tail.length_m)
        if study == 1:
            s.prescribe_end(i, 0, Triangle(paper_value("case1_base_amplitude"), f), direction=(0.0, 0.0, 1.0))
        else:
            s.clamp(i, 0)
        # the same force row in both systems keeps one batch shape; case 1 gets a zero force
        amp = paper_value("case2_tip_force") if study == 2 else 0.0
        s.add_point_force(i, -1, (0.0, 0.0, 1.0), Triangle(amp, f))
        out.append(s)
    return out


IMPLICIT_STEPS_PER_PERIOD = 400  # the implicit integrator's step: a record interval


def cosserat_run(n_elements: int, dt_s: float | None, periods: float, progress=None, integrator: str = "verlet",
                 implicit_steps_per_period: int = IMPLICIT_STEPS_PER_PERIOD):
    """Both studies in one Cosserat batch of the 1 mm tail for `periods` drive periods (dt_s None:
    0.9 x the stable estimate with Verlet, a period / implicit_steps_per_period with the implicit
    integrator): the records (400 per period), the mask of the last period's, and the step.
    progress(fraction, time_s) as Simulator.run calls it."""
    tail = Tail(length_m=1.0e-3)
    mu, f = paper_value("viscosity_fea_cases"), paper_value("case_frequency")
    model = Model.stack(_systems(tail, {"n_elements": n_elements}, mu, f))
    if dt_s is not None:
        dt = dt_s
    else:
        dt = 0.9 * stable_dt(model) if integrator == "verlet" else 1.0 / (implicit_steps_per_period * f)
    sim = Simulator(model, dt, integrator=integrator)
    rec = finished_records(sim.run(duration_s=periods / f, record_every=max(1, int(round(1.0 / (400.0 * f * dt)))),
                                   progress=progress))
    last = rec.times_s >= rec.times_s[-1] - 1.0 / f - 0.5 * dt
    return rec, last, dt


def cosserat_tip_amplitudes(n_elements: int, dt_s: float | None, periods: float) -> tuple[list[float], float]:
    """Both studies' Cosserat tip amplitudes (m) over the last of `periods` drive periods, and the
    step they ran at (dt_s None: 0.9 x the stable estimate)."""
    rec, last, dt = cosserat_run(n_elements, dt_s, periods)
    return [0.5 * float(np.ptp(rec.positions_m[j, last, -1, 2])) for j in range(len(STUDIES))], dt


def simulate(settings, progress):
    """Both studies in one Cosserat batch, then the finite-difference reference beam on the same
    inputs; with Verlet, also the implicit integrator at its step and at half of it."""
    tail = Tail(length_m=1.0e-3)
    mu, f = paper_value("viscosity_fea_cases"), paper_value("case_frequency")
    zeta = geometry.slender_body_perpendicular_drag(mu, tail.length_m, tail.equivalent_radius_m)

    integrator = integrator_of(settings)
    (rec, last, dt), wall = implicit_companion.timed(lambda: cosserat_run(
        settings["n_elements"], settings["dt_s"], settings["periods"], lambda frac, _t: progress(0.6 * frac, "Cosserat"),
        integrator))
    implicit = None
    if implicit_companion.wanted(settings):
        runs = {}
        for label, k in (("step", IMPLICIT_STEPS_PER_PERIOD), ("half", 2 * IMPLICIT_STEPS_PER_PERIOD)):
            (r, lst, _), w = implicit_companion.timed(lambda k=k: cosserat_run(
                settings["n_elements"], None, settings["periods"], None, "implicit", k))
            runs[label] = SimpleNamespace(records=r, last=lst, wall_s=w)
        implicit = SimpleNamespace(runs=runs, verlet_wall_s=wall)
    t = rec.times_s
    corners = np.arange(0.25, settings["periods"] + 0.25, 0.5) / f

    progress(0.8, "reference")
    base = Triangle(paper_value("case1_base_amplitude"), f)
    force = Triangle(paper_value("case2_tip_force"), f)
    ei, rho_a = tail.bending_stiffness_n_m2, tail.mass_per_length_kg_per_m
    refs = {
        1: simulate_base_driven(tail.length_m, ei, rho_a, zeta, lambda tt: float(base(tt)), float(t[-1]), t[last],
                                n_nodes=settings["fd_nodes"], breakpoints_s=corners),
        2: simulate_tip_force(tail.length_m, ei, rho_a, zeta, lambda tt: float(force(tt)), float(t[-1]), t[last],
                              n_nodes=settings["fd_nodes"], breakpoints_s=corners),
    }
    progress(1.0, "done")
    return SimpleNamespace(tail=tail, viscosity=mu, frequency=f, zeta=zeta, dt=dt, records=rec, last=last,
                           references=refs, integrator=integrator, implicit=implicit)


def measure(settings, sim) -> Measured:
    """Per study over the last period: the tip amplitude, ours and the reference's, and their RMS
    difference; Re_f of each study of Table S3 with the paper's amplitude and with ours."""
    rec, last, f, mu = sim.records, sim.last, sim.frequency, sim.viscosity
    t = rec.times_s
    rows, tips = [], {}
    for j, study in enumerate(STUDIES):
        ours = rec.positions_m[j, last, -1, 2]
        ref = sim.references[study]
        tips[study] = SimpleNamespace(reference_amplitude=0.5 * (ref.max() - ref.min()),
                                      amplitude=0.5 * (ours.max() - ours.min()),
                                      rms_difference=float(np.sqrt(np.mean((ours - ref) ** 2))))
        rows += [{"case": study, "time_s": tt, "tip_displacement_m": a, "reference_tip_displacement_m": b}
                 for tt, a, b in zip(t[last], ours, ref)]

    rho_f = paper_value("fluid_density")
    tail_length = sim.tail.length_m
    re_rows = [("re_f_experiment", 1.0e-3, paper_value("case1_base_amplitude"), paper_value("contraction_frequency"),
                paper_value("viscosity_experiment"), None),
               ("re_f_case1", tail_length, paper_value("case1_tip_amplitude"), f, mu, tips[1].amplitude),
               ("re_f_case2", tail_length, paper_value("case2_tip_amplitude"), f, mu, tips[2].amplitude)]
    re_table = []
    for key, length, a_paper, freq, visc, a_ours in re_rows:
        re_table.append({"study": key, "length_m": length, "paper_amplitude_m": a_paper, "frequency_hz": freq,
                         "viscosity_pa_s": visc,
                         "re_f_paper_amplitude": geometry.frequency_reynolds_number(rho_f, a_paper, freq, length, visc),
                         "re_f_paper": paper_value(key), "simulated_amplitude_m": a_ours,
                         "re_f_simulated_amplitude": None if a_ours is None else
                         geometry.frequency_reynolds_number(rho_f, a_ours, freq, length, visc)})
    tables = {"table-s3-re-f": pd.DataFrame(re_table)}
    implicit = None
    if sim.implicit is not None:
        amplitude = {label: [0.5 * float(np.ptp(r.records.positions_m[j, r.last, -1, 2])) for j in range(len(STUDIES))]
                     for label, r in sim.implicit.runs.items()}
        implicit = SimpleNamespace(amplitude=amplitude, wall_s=sim.implicit.runs["step"].wall_s,
                                   verlet_wall_s=sim.implicit.verlet_wall_s)
        tables["table-s3-integrators"] = pd.DataFrame(
            [{"case": study, "integrator": integ, "steps_per_period": k, "tip_amplitude_m": a}
             for j, study in enumerate(STUDIES)
             for integ, k, a in (("verlet", round(1.0 / (f * sim.dt)), tips[study].amplitude),
                                 ("implicit", IMPLICIT_STEPS_PER_PERIOD, amplitude["step"][j]),
                                 ("implicit", 2 * IMPLICIT_STEPS_PER_PERIOD, amplitude["half"][j]))])
    return Measured(pd.DataFrame(rows), tables, sim=sim, tips=tips, reynolds=re_table, fluid_density=rho_f,
                    implicit=implicit)


def checks(settings, m: Measured) -> list[Check]:
    out = []
    for study in STUDIES:
        tip = m.tips[study]
        out.append(Check(
            name=f"case{study}_tip_timeseries", quantity="tip displacement, RMS difference over the last period "
            "relative to the reference amplitude", unit="m", reference="linear Euler-Bernoulli beam + resistive "
            "force drag, finite differences + scipy Radau (validation/references/beam_fd.py)",
            reference_value=tip.reference_amplitude, value=tip.amplitude,
            rel_error=tip.rms_difference / tip.reference_amplitude, tolerance=TIMESERIES_TOLERANCE))
        key = f"case{study}_tip_amplitude"
        out.append(Check(
            name=key, quantity="tip displacement amplitude (half peak-to-peak, last period)", unit="m",
            reference=f"paper, {paper_entry(key)['where']}", reference_value=paper_value(key),
            paper_value=paper_value(key), value=tip.amplitude, tolerance=AMPLITUDE_TOLERANCE))
    for row in m.reynolds:
        key, paper = row["study"], row["re_f_paper"]
        out.append(Check(
            name=key, quantity=f"Re_f = rho A f L / mu with the paper's A = {row['paper_amplitude_m'] * 1e6:g} um "
            "(two significant digits)", unit="1", reference=f"paper, {paper_entry(key)['where']}",
            reference_value=paper, paper_value=paper, value=row["re_f_paper_amplitude"],
            tolerance=two_digit_tolerance(paper)))
    if m.implicit is not None:
        for j, study in enumerate(STUDIES):
            a = m.implicit.amplitude
            out.append(implicit_companion.agreement(
                f"case{study}_implicit_tip_amplitude", "tip displacement amplitude (last period)", "m",
                m.tips[study].amplitude, a["step"][j], IMPLICIT_AGREEMENT))
            out.append(implicit_companion.step_halving(
                f"case{study}_implicit_step_halving", "tip displacement amplitude (last period)", "m",
                a["step"][j], a["half"][j]))
    return out


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    tail = m.sim.tail
    out = [f"Slender body theory with zeta_perp = 4 pi mu / ln(L/r) = {m.sim.zeta:.4g} N s/m^2 "
           f"(L = {tail.length_m * 1e3:g} mm, r = {tail.equivalent_radius_m * 1e6:.2f} um).",
           "Triangle waves are symmetric about zero (peak = the stated amplitude) and start rising from 0 at t = 0.",
           "Re_f checks use the paper's A, as Table S3 does; the re_f table also gives Re_f with the simulated "
           "amplitudes."]
    if m.implicit is not None:
        out.append(f"Implicit integrator (BDF2, {IMPLICIT_STEPS_PER_PERIOD} steps per period, dt = "
                   f"{1.0 / (IMPLICIT_STEPS_PER_PERIOD * m.sim.frequency):.3g} s) beside Verlet (dt = {m.sim.dt:.3g} s): "
                   f"wall time {m.implicit.wall_s:.1f} s against {m.implicit.verlet_wall_s:.1f} s; its amplitudes "
                   "at both steps are in table-s3-integrators.")
    by_name = {c.name: c for c in checks}
    for study in STUDIES:
        c, tip = by_name[f"case{study}_tip_amplitude"], m.tips[study]
        if c.passed:
            continue
        text = (f"Case {study}: simulated tip amplitude {c.value * 1e6:.1f} um differs from the paper's "
                f"~{c.paper_value * 1e6:.0f} um (read off Fig. S3{'e' if study == 1 else 'h'}) by {c.rel_error:.0%}; "
                f"the independent reference beam gives {tip.reference_amplitude * 1e6:.1f} um")
        if by_name[f"case{study}_tip_timeseries"].passed:
            text += (", and the two tip signals agree within the time-series bar, so the gap is between this model "
                     "and the paper's figure, not between the two solvers.")
        else:
            text += "."
        out.append(text)
    return out


def inputs(settings, m: Measured) -> dict[str, dict]:
    tail = m.sim.tail
    return {"viscosity": used_input(m.sim.viscosity, paper_key="viscosity_fea_cases"),
            "fluid_density": used_input(m.fluid_density, paper_key="fluid_density"),
            "frequency": used_input(m.sim.frequency, paper_key="case_frequency"),
            "case1_base_amplitude": used_input(paper_value("case1_base_amplitude"), paper_key="case1_base_amplitude"),
            "case2_tip_force": used_input(paper_value("case2_tip_force"), paper_key="case2_tip_force"),
            "pdms_youngs_modulus": used_input(tail.youngs_modulus_pa, paper_key="pdms_youngs_modulus"),
            "pdms_density": used_input(tail.density_kg_m3, paper_key="pdms_density"),
            "n_elements": used_input(settings["n_elements"], "1"),
            "time_step": used_input(m.sim.dt, paper_key="time_step")}


CASE = Case(
    name="table-s3",
    settings=per_profile(fast={"n_elements": 32, "dt_s": None, "periods": 3, "fd_nodes": 101},
                         paper={"n_elements": 50, "dt_s": None, "periods": 4, "fd_nodes": 201}),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("case", "time_s", "tip_displacement_m", "reference_tip_displacement_m"))
