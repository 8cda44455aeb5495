"""Convergence: what accuracy costs. The mission's observables against element count and time step.

Observables (SI):
- f1: the 1 mm tail's first natural frequency, from its ring-down (as frequency-response measures it);
- the 1 mm tail's steady tip amplitude driven off resonance, at 0.5 f1 of the analytic beam;
- the Table S3 tip amplitudes of case 1 (base-driven) and case 2 (tip force), as table-s3 measures them;
- the displacement-driven double-tail swimmer's velocity near the S10 peak (Sp 1.8, 10 um tails).

Two studies, each reported as every run's relative difference from its finest run:
- elements: 20, 50 and 100 elements per tail in the `paper` profile, 20 and 50 in `fast` (whose
  swimmer cases run 20), at 0.9 x each model's stable time step estimate (the finest: the most);
- time step: the paper's 50 elements at 0.9 x the stable estimate, then at smaller steps down to
  the paper's 1e-7 s in the `paper` profile (the finest: the smallest step).

The time-step study decides the `paper` profile's step: the stable estimate is used where it
changes no observable by more than 0.5% against the finest step. A third, one-run study measures
density scaling (every rod 10x denser, a step-size measure for runs at low Reynolds number, since
the stable step grows as the square root of the density) against the unscaled swimmer: the
swimmer cases do not use it, and this says why.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from taichi_rods.solver.energy import energies
from taichi_rods.model.waveforms import Sine
from taichi_rods_validation import frequency_response as fr
from taichi_rods_validation import table_s3
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.common import Tail, harmonic_amplitude
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.references.beam_analytic import cantilever_natural_frequencies_hz
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import length_for_sperm_number, run_batch, swimmer_design, swimmer_settings

TAIL_LENGTH_M = 1.0e-3
OFF_RESONANCE = 0.5          # drive frequency of the off-resonance amplitude, over the analytic f1
SWIMMER_SPERM_NUMBER = 1.8   # near the S10 peak (sperm-collapse finds it at 1.81)
SWIMMER_THICKNESS_M = 10e-6
DENSITY_SCALE = 10.0
PAPER_STEP_BAR = 0.005       # the paper profile's step may change no observable by more than this
STABLE_RULE = "stable estimate"  # dt_rule of a run at the solver's own step (0.9 x the stable estimate)
FIXED_RULE = "fixed"              # dt_rule of a run at a requested step
ELEMENT_BAR = 0.02           # the judged count against the finest (paper: 50 against 100; fast: 20 against 50)
PAPER_ELEMENTS = 50          # the paper's discretisation, judged against a finer one where the profile has one
OBSERVABLES = {  # name: (unit, what)
    "f1_hz": ("Hz", "first natural frequency, 1 mm tail (ring-down)"),
    "off_resonance_tip_amplitude_m": ("m", "steady tip amplitude at 0.5 f1, 1 mm tail"),
    "table_s3_case1_tip_amplitude_m": ("m", "Table S3 case 1 tip amplitude"),
    "table_s3_case2_tip_amplitude_m": ("m", "Table S3 case 2 tip amplitude"),
    "swimmer_velocity_m_per_s": ("m/s", "displacement-driven swimmer velocity, Sp 1.8, 10 um"),
}


def beam_observables(n_elements: int, dt_s: float | None, settings) -> dict:
    """f1, the off-resonance tip amplitude and the two Table S3 tip amplitudes at one
    discretisation (dt None: 0.9 x the stable estimate of each batch)."""
    tail = Tail(length_m=TAIL_LENGTH_M)
    beam = {"n_elements": n_elements, "dt_s": dt_s, "fit_periods": settings["fit_periods"], "batch": 1}
    (f1,), _ = fr.ring_down_frequency([tail], beam)
    f1_exact = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2,
                                                 tail.mass_per_length_kg_per_m, 3)
    f_drive = np.array([OFF_RESONANCE * f1_exact[0]])
    rates = fr.damping_rates(f_drive, f1_exact)
    (amplitude,), _ = fr.steady_tip_amplitudes(tail, f_drive, rates, beam, lambda *_: None)

    tips, dt = table_s3.cosserat_tip_amplitudes(n_elements, dt_s, settings["table_s3_periods"])
    return {"f1_hz": f1, "off_resonance_tip_amplitude_m": amplitude, "table_s3_case1_tip_amplitude_m": tips[0],
            "table_s3_case2_tip_amplitude_m": tips[1], "beam_dt_s": dt}


def swimmer_design_at(settings, n_elements: int, dt_s: float | None, density_scale: float = 1.0):
    """The displacement-driven swimmer near the S10 peak at one discretisation."""
    d = swimmer_design(settings["swimmer"], tail_elements=n_elements, run_dt_s=0.0 if dt_s is None else dt_s,
                       tail_thickness_m=SWIMMER_THICKNESS_M, swimmer_base_motion="displacement")
    d = d.replace(tail_length_m=length_for_sperm_number(d, SWIMMER_SPERM_NUMBER))
    if density_scale != 1.0:
        d = d.replace(material_pdms_density_kg_m3=d.material_pdms_density_kg_m3 * density_scale)
    return d


def runs_of(settings) -> list[dict]:
    """Every run of both studies: study, element count, time step (None: stable), density scale."""
    runs = [{"study": "elements", "n_elements": n, "dt_s": None, "density_scale": 1.0} for n in settings["elements"]]
    runs += [{"study": "time step", "n_elements": 50, "dt_s": dt, "density_scale": 1.0} for dt in settings["time_steps"]]
    runs.append({"study": "density", "n_elements": 50, "dt_s": None, "density_scale": DENSITY_SCALE})
    return runs


def simulate(settings, progress):
    """Each run's observables; runs with the same discretisation are simulated once."""
    runs = runs_of(settings)
    beams: dict[tuple, dict] = {}
    swimmers: dict[tuple, tuple] = {}
    for k, run in enumerate(runs):
        key = (run["n_elements"], run["dt_s"])
        label = f"{run['study']}: {run['n_elements']} elements, dt {'stable' if run['dt_s'] is None else run['dt_s']}"
        progress(k / len(runs), label)
        if run["density_scale"] == 1.0 and key not in beams:
            beams[key] = beam_observables(run["n_elements"], run["dt_s"], settings)
        skey = (*key, run["density_scale"])
        if skey not in swimmers:
            batch, (result,) = run_batch([swimmer_design_at(settings, run["n_elements"], run["dt_s"],
                                                            run["density_scale"])], lambda *_: None)
            st = batch.sim.state
            e = energies(batch.model, st.x, st.v, st.q, st.w)
            kinetic = float(e["kinetic_translational"][0] + e["kinetic_rotational"][0])
            elastic = float(e["shear_stretch"][0] + e["bend_twist"][0])
            swimmers[skey] = (result.summary, batch.dt_s, kinetic / elastic if elastic > 0 else np.nan)
    progress(1.0, "done")
    rows = []
    for run in runs:
        key = (run["n_elements"], run["dt_s"])
        summary, swimmer_dt, energy_ratio = swimmers[(*key, run["density_scale"])]
        beam = beams.get(key, {}) if run["density_scale"] == 1.0 else {}
        rows.append({"study": run["study"], "n_elements": run["n_elements"],
                     "dt_rule": STABLE_RULE if run["dt_s"] is None else FIXED_RULE,
                     "density_scale": run["density_scale"], "beam_dt_s": beam.get("beam_dt_s", np.nan),
                     "swimmer_dt_s": swimmer_dt,
                     **{name: beam.get(name, np.nan) for name in OBSERVABLES if name != "swimmer_velocity_m_per_s"},
                     "swimmer_velocity_m_per_s": summary["velocity_m_per_s"],
                     "swimmer_kinetic_to_elastic_energy_at_end": energy_ratio})
    return pd.DataFrame(rows)


def finest(table: pd.DataFrame, study: str) -> pd.Series:
    """The study's finest run: the most elements, or the smallest time step."""
    rows = table[table["study"] == study]
    return rows.loc[rows["n_elements"].idxmax()] if study == "elements" else rows.loc[rows["swimmer_dt_s"].idxmin()]


def measure(settings, table: pd.DataFrame) -> Measured:
    """Every run's relative difference from its study's finest run (the density run: from the
    unscaled run at the same discretisation), per observable, in a long table."""
    long = []
    for _, row in table.iterrows():
        ref = (table[(table["study"] == "time step") & (table["dt_rule"] == STABLE_RULE)].iloc[0]
               if row["study"] == "density" else finest(table, row["study"]))
        for name, (unit, what) in OBSERVABLES.items():
            value = row[name]
            if value is None or not np.isfinite(float(value)):
                continue
            value = float(value)
            long.append({"study": row["study"], "n_elements": row["n_elements"], "density_scale": row["density_scale"],
                         "dt_rule": row["dt_rule"],
                         "dt_s": row["swimmer_dt_s"] if name.startswith("swimmer") else row["beam_dt_s"],
                         "observable": name, "unit": unit, "value": value, "reference_value": ref[name],
                         "relative_difference": abs(value - ref[name]) / abs(ref[name])})
    differences = pd.DataFrame(long)
    return Measured(differences, {"convergence-runs": table}, differences=differences, runs=table)


def _worst(rows: pd.DataFrame) -> pd.Series:
    return rows.loc[rows["relative_difference"].idxmax()]


def checks(settings, m: Measured) -> list[Check]:
    """The paper profile's step (the stable estimate) against the finest step, and the paper's
    50 elements against the finest count (fast, which has none finer: its 20 against 50), worst
    over the observables."""
    d = m.differences
    steps = d[d["study"] == "time step"]
    stable = _worst(steps[steps["dt_rule"] == STABLE_RULE])
    finest_dt = steps.loc[steps["dt_rule"] == FIXED_RULE, "dt_s"].min()
    elements = d[d["study"] == "elements"]
    finest_n = int(elements["n_elements"].max())
    judged_n = PAPER_ELEMENTS if finest_n > PAPER_ELEMENTS else int(elements["n_elements"].min())
    judged = _worst(elements[elements["n_elements"] == judged_n])
    return [
        Check("time step: stable estimate vs finest", "worst relative change of the five observables between 0.9 x "
              f"the stable estimate and dt = {finest_dt:.3g} s, 50 elements (at {stable['observable']})",
              "1", f"dt = {finest_dt:.3g} s", None, float(stable["relative_difference"]), PAPER_STEP_BAR,
              rel_error=float(stable["relative_difference"])),
        Check(f"elements: {judged_n} vs {finest_n}", "worst relative change of the five observables between "
              f"{judged_n} and {finest_n} elements (at {judged['observable']})", "1", f"{finest_n} elements", None,
              float(judged["relative_difference"]), ELEMENT_BAR, rel_error=float(judged["relative_difference"])),
    ]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    d = m.differences
    out = []
    for study in ("elements", "time step"):
        rows = d[d["study"] == study]
        if study == "time step":
            rows = rows.assign(run=[STABLE_RULE if r == STABLE_RULE else f"dt {dt:.3g} s"
                                    for r, dt in zip(rows["dt_rule"], rows["dt_s"])])
        else:
            rows = rows.assign(run=[f"{int(n)} elements" for n in rows["n_elements"]])
        worst = rows.groupby("run", sort=False)["relative_difference"].max()
        label = str
        out.append(f"{study}: worst relative difference from the finest run, per run: "
                   + ", ".join(f"{label(k)}: {v:.2%}" for k, v in worst.items()))
    dens = d[d["study"] == "density"]
    if len(dens):
        r = dens.iloc[0]
        out.append(f"density x{DENSITY_SCALE:g}: the swimmer's velocity changes by {r['relative_difference']:.1%} against "
                   "the unscaled run, so the swimmer cases run at the real density")
    return out


def inputs(settings, m: Measured) -> dict[str, dict]:
    d = swimmer_design_at(settings, 50, None)
    return {**inputs_from(d, "tail_thickness_m", "fluid_viscosity_pa_s", "swimmer_drive_amplitude_m",
                          "muscle_frequency_hz"),
            "tail_length_beam": used_input(TAIL_LENGTH_M, "m", paper_key=None),
            "swimmer_sperm_number": used_input(SWIMMER_SPERM_NUMBER, "1"),
            "density_scale_studied": used_input(DENSITY_SCALE, "1")}


CASE = Case(
    name="convergence",
    settings=per_profile(
        fast={"elements": (20, 50), "time_steps": (None, 4e-7), "fit_periods": 2, "table_s3_periods": 2,
              "swimmer": swimmer_settings("fast", periods=4.0)},
        paper={"elements": (20, 50, 100), "time_steps": (None, 3e-7, paper_value("time_step")), "fit_periods": 3,
               "table_s3_periods": 4, "swimmer": swimmer_settings("paper", periods=6.0)}),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("study", "n_elements", "density_scale", "dt_rule", "dt_s", "observable", "unit", "value", "reference_value",
                   "relative_difference"),
)
