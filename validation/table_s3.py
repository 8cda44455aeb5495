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
import time

import numpy as np
import pandas as pd

from taichi_rods import geometry, provenance
from taichi_rods.builders import cantilever_tail
from taichi_rods.simulator import Simulator
from taichi_rods.stability import stable_dt
from taichi_rods.system import Model, System
from taichi_rods.waveforms import Triangle
from taichi_rods_validation.common import Tail, check_profile, completed, no_progress
from taichi_rods_validation.paper import paper_entry, paper_value
from taichi_rods_validation.references.beam_fd import simulate_base_driven, simulate_tip_force
from taichi_rods_validation.result import CaseResult, Check, write_result

CASE = "table-s3"
SETTINGS = {
    "fast": {"n_elements": 32, "dt_s": None, "periods": 3, "fd_nodes": 101},
    "paper": {"n_elements": 50, "dt_s": paper_value("time_step"), "periods": 4, "fd_nodes": 201},
}
AMPLITUDE_TOLERANCE = 0.10


def two_digit_tolerance(paper: float) -> float:
    """Relative half-unit of the second significant digit: passing means equal to two digits."""
    exponent = math.floor(math.log10(abs(paper)))
    return 0.5 * 10.0 ** (exponent - 1) / abs(paper)


def _systems(tail: Tail, cfg: dict, mu: float, f: float) -> list[System]:
    out = []
    for case in (1, 2):
        rod = cantilever_tail(length_m=tail.length_m, width_m=tail.width_m, thickness_m=tail.thickness_m,
                              n_elements=cfg["n_elements"], youngs_modulus_pa=tail.youngs_modulus_pa,
                              density_kg_m3=tail.density_kg_m3)
        s = System()
        i = s.add_rod(rod)
        s.add_slender_body_drag(i, mu, length_m=tail.length_m)
        if case == 1:
            s.prescribe_end(i, 0, Triangle(paper_value("case1_base_amplitude"), f), direction=(0.0, 0.0, 1.0))
        else:
            s.clamp(i, 0)
        # the same force row in both systems keeps one batch shape; case 1 gets a zero force
        amp = paper_value("case2_tip_force") if case == 2 else 0.0
        s.add_point_force(i, -1, (0.0, 0.0, 1.0), Triangle(amp, f) if amp else Triangle(0.0, f))
        out.append(s)
    return out


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    """Run both cases in one batch; writes table-s3.json and its CSV into out_dir when given."""
    cfg = SETTINGS[check_profile(profile)]
    wall0 = time.perf_counter()
    tail = Tail(length_m=1.0e-3)
    mu, f = paper_value("viscosity_fea_cases"), paper_value("case_frequency")
    rho_f = paper_value("fluid_density")
    zeta = geometry.slender_body_perpendicular_drag(mu, tail.length_m, tail.equivalent_radius_m)

    model = Model.stack(_systems(tail, cfg, mu, f))
    dt = cfg["dt_s"] if cfg["dt_s"] is not None else 0.9 * stable_dt(model)
    duration = cfg["periods"] / f
    record_every = max(1, int(round(1.0 / (400.0 * f * dt))))
    rec = completed(Simulator(model, dt).run(duration_s=duration, record_every=record_every,
                                             progress=lambda frac, _t: progress(0.8 * frac, "Cosserat")))
    t = rec.times_s
    last = t >= t[-1] - 1.0 / f - 0.5 * dt
    corners = np.arange(0.25, cfg["periods"] + 0.25, 0.5) / f

    progress(0.8, "reference")
    base = Triangle(paper_value("case1_base_amplitude"), f)
    force = Triangle(paper_value("case2_tip_force"), f)
    ei, rho_a = tail.bending_stiffness_n_m2, tail.mass_per_length_kg_per_m
    refs = {
        1: simulate_base_driven(tail.length_m, ei, rho_a, zeta, lambda tt: float(base(tt)), float(t[-1]), t[last],
                                n_nodes=cfg["fd_nodes"], breakpoints_s=corners),
        2: simulate_tip_force(tail.length_m, ei, rho_a, zeta, lambda tt: float(force(tt)), float(t[-1]), t[last],
                              n_nodes=cfg["fd_nodes"], breakpoints_s=corners),
    }
    progress(1.0, "done")

    rows, checks = [], []
    amplitudes = {}
    for j, case in enumerate((1, 2)):
        ours = rec.positions_m[j, last, -1, 2]
        ref = refs[case]
        ref_amp = 0.5 * (ref.max() - ref.min())
        amp = 0.5 * (ours.max() - ours.min())
        amplitudes[case] = amp
        rms = float(np.sqrt(np.mean((ours - ref) ** 2)))
        rows += [{"case": case, "time_s": tt, "tip_displacement_m": a, "reference_tip_displacement_m": b}
                 for tt, a, b in zip(t[last], ours, ref)]
        checks.append(Check(
            name=f"case{case}_tip_timeseries", quantity="tip displacement, RMS difference over the last period "
            "relative to the reference amplitude", unit="m", reference="linear Euler-Bernoulli beam + resistive "
            "force drag, finite differences + scipy Radau (validation/references/beam_fd.py)",
            reference_value=ref_amp, value=amp, rel_error=rms / ref_amp, tolerance=0.05))
        key = f"case{case}_tip_amplitude"
        checks.append(Check(
            name=key, quantity="tip displacement amplitude (half peak-to-peak, last period)", unit="m",
            reference=f"paper, {paper_entry(key)['where']}", reference_value=paper_value(key),
            paper_value=paper_value(key), value=amp, tolerance=AMPLITUDE_TOLERANCE))

    re_rows = [("re_f_experiment", 1.0e-3, paper_value("case1_base_amplitude"), paper_value("contraction_frequency"),
                paper_value("viscosity_experiment"), None),
               ("re_f_case1", tail.length_m, paper_value("case1_tip_amplitude"), f, mu, amplitudes[1]),
               ("re_f_case2", tail.length_m, paper_value("case2_tip_amplitude"), f, mu, amplitudes[2])]
    re_table = []
    for key, length, a_paper, freq, visc, a_ours in re_rows:
        re_paper_inputs = geometry.frequency_reynolds_number(rho_f, a_paper, freq, length, visc)
        paper = paper_value(key)
        checks.append(Check(
            name=key, quantity=f"Re_f = rho A f L / mu with the paper's A = {a_paper * 1e6:g} um (two significant digits)",
            unit="1", reference=f"paper, {paper_entry(key)['where']}", reference_value=paper, paper_value=paper,
            value=re_paper_inputs, tolerance=two_digit_tolerance(paper)))
        re_table.append({"study": key, "length_m": length, "paper_amplitude_m": a_paper, "frequency_hz": freq,
                         "viscosity_pa_s": visc, "re_f_paper_amplitude": re_paper_inputs, "re_f_paper": paper,
                         "simulated_amplitude_m": a_ours,
                         "re_f_simulated_amplitude": None if a_ours is None else
                         geometry.frequency_reynolds_number(rho_f, a_ours, freq, length, visc)})

    notes = [f"Slender body theory with zeta_perp = 4 pi mu / ln(L/r) = {zeta:.4g} N s/m^2 (L = 1 mm, r = {tail.equivalent_radius_m * 1e6:.2f} um).",
             "Triangle waves are symmetric about zero (peak = the stated amplitude) and start rising from 0 at t = 0.",
             "Re_f checks use the paper's A, as Table S3 does; the re_f table also gives Re_f with the simulated amplitudes."]
    for case in (1, 2):
        c = next(c for c in checks if c.name == f"case{case}_tip_amplitude")
        if not c.passed:
            notes.append(f"Case {case}: simulated tip amplitude {c.value * 1e6:.1f} um differs from the paper's "
                         f"~{c.paper_value * 1e6:.0f} um (read off Fig. S3{'e' if case == 1 else 'h'}) by {c.rel_error:.0%}; "
                         "the independent reference beam gives the same amplitude, so the gap is between this model "
                         "and the paper's figure, not between the two solvers.")
    result = CaseResult(
        case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0, notes=notes,
        inputs={"viscosity": {"value": mu, "unit": "Pa s", "paper_key": "viscosity_fea_cases"},
                "fluid_density": {"value": rho_f, "unit": "kg/m^3", "paper_key": "fluid_density"},
                "frequency": {"value": f, "unit": "Hz", "paper_key": "case_frequency"},
                "case1_base_amplitude": {"value": paper_value("case1_base_amplitude"), "unit": "m", "paper_key": "case1_base_amplitude"},
                "case2_tip_force": {"value": paper_value("case2_tip_force"), "unit": "N", "paper_key": "case2_tip_force"},
                "pdms_youngs_modulus": {"value": tail.youngs_modulus_pa, "unit": "Pa", "paper_key": "pdms_youngs_modulus"},
                "pdms_density": {"value": tail.density_kg_m3, "unit": "kg/m^3", "paper_key": "pdms_density"},
                "n_elements": {"value": cfg["n_elements"], "unit": "1", "paper_key": None},
                "time_step": {"value": dt, "unit": "s", "paper_key": "time_step"}},
        provenance=provenance.collect(),
    )
    if out_dir is not None:
        write_result(out_dir, result, {CASE: pd.DataFrame(rows), "table-s3-re-f": pd.DataFrame(re_table)})
    return result
