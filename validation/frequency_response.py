"""Fig. S3b: frequency response of a PDMS tail in vacuum, base translating as a 10 um sine.

The tail (10 x 100 um, Table S2 E and density; 1 mm and 2 mm) has its base node following
z = 10 um sin(2 pi f t) with the base element's directors held (slope zero), the other end
free, no fluid. Light mass-proportional damping lets the response settle; each run's rate gives
a damping ratio of 0.1 in the mode nearest its frequency (so the lightly damped higher modes
of pure mass-proportional damping do not make the response hypersensitive to the 0.1-1%
frequency shifts of shear, rotary inertia and large slopes), and the analytic Euler-Bernoulli
solution in validation/references/beam_analytic.py carries the same damping, run by run. The steady tip amplitude is
the sinusoid fitted over the last whole periods. The first natural frequency is measured
apart, from the undamped ring-down after a slowly applied tip load is released.
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from taichi_rods import provenance
from taichi_rods.builders import cantilever_tail
from taichi_rods.simulator import Simulator
from taichi_rods.stability import stable_dt
from taichi_rods.system import Model, System
from taichi_rods.waveforms import Sine, Tabulated
from taichi_rods_validation.common import (Tail, check_profile, completed, harmonic_amplitude, no_progress,
                               oscillation_frequency)
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.references.beam_analytic import (base_excitation_tip_amplitude,
                                                  cantilever_natural_frequencies_hz)
from taichi_rods_validation.result import CaseResult, Check, write_result

CASE = "frequency-response"
LENGTHS_M = (1.0e-3, 2.0e-3)
DAMPING_RATIO = 0.1          # in the mode nearest each run's frequency
RESONANCE_EXCLUSION = 0.05   # amplitudes within 5% of a resonance are not held to the bar
SETTINGS = {
    "fast": {"n_elements": 32, "dt_s": None, "fit_periods": 2, "n_log": 24, "batch": 8},
    "paper": {"n_elements": 50, "dt_s": paper_value("time_step"), "fit_periods": 3, "n_log": 40, "batch": 8},
}
NEAR_RESONANCE = (0.85, 0.9, 0.94, 0.97, 1.0, 1.03, 1.06, 1.1, 1.15)


def frequencies_hz(resonances_hz: np.ndarray, n_log: int) -> np.ndarray:
    """Log-spaced over the paper's 1-160 Hz, plus a denser set around each resonance."""
    f_lo, f_hi = paper_value("fea_frequency_min"), paper_value("fea_frequency_max")
    f = list(np.geomspace(f_lo, f_hi, n_log))
    for fr in resonances_hz:
        f += [fr * k for k in NEAR_RESONANCE if f_lo <= fr * k <= f_hi]
    return np.unique(np.round(f, 6))


def _tail_system(tail: Tail, n_elements: int) -> tuple[System, int]:
    rod = cantilever_tail(length_m=tail.length_m, width_m=tail.width_m, thickness_m=tail.thickness_m,
                          n_elements=n_elements, youngs_modulus_pa=tail.youngs_modulus_pa,
                          density_kg_m3=tail.density_kg_m3)
    s = System()
    return s, s.add_rod(rod)


def _time_step(model: Model, dt_s: float | None) -> float:
    return dt_s if dt_s is not None else 0.9 * stable_dt(model)


def damping_rates(freqs: np.ndarray, resonances_hz: np.ndarray) -> np.ndarray:
    """Per-run damping rate (1/s): damping ratio DAMPING_RATIO in the mode nearest in log-frequency."""
    nearest = resonances_hz[np.argmin(np.abs(np.log(freqs[:, None] / resonances_hz[None, :])), axis=1)]
    return 2.0 * DAMPING_RATIO * 2.0 * np.pi * nearest


def sweep(tail: Tail, freqs: np.ndarray, rates: np.ndarray, cfg: dict, progress) -> np.ndarray:
    """Steady tip amplitudes (m) at each frequency, run in batches of similar duration."""
    base = paper_value("fea_base_amplitude")
    durations = 16.0 / rates + cfg["fit_periods"] / freqs  # transients decay as exp(-rate t / 2)
    out = np.empty(len(freqs))
    order = np.argsort(durations)
    groups = [order[i:i + cfg["batch"]] for i in range(0, len(order), cfg["batch"])]
    for gi, group in enumerate(groups):
        systems = []
        for k in group:
            s, rod = _tail_system(tail, cfg["n_elements"])
            s.prescribe_end(rod, 0, Sine(base, float(freqs[k])), direction=(0.0, 0.0, 1.0))
            s.set_damping(float(rates[k]))
            systems.append(s)
        model = Model.stack(systems)
        dt = _time_step(model, cfg["dt_s"])
        record_every = max(1, int(1.0 / (60.0 * freqs[group].max() * dt)))
        sim = Simulator(model, dt)
        rec = completed(sim.run(
            duration_s=float(durations[group].max()), record_every=record_every,
            progress=lambda frac, _t: progress((gi + frac) / len(groups), f"L = {tail.length_m * 1e3:g} mm")))
        t = rec.times_s
        for j, k in enumerate(group):
            window = t >= t[-1] - cfg["fit_periods"] / freqs[k]
            out[k] = harmonic_amplitude(t[window], rec.positions_m[j, window, -1, 2], float(freqs[k]))
    return out


def ring_down_frequency(tails: list[Tail], cfg: dict) -> list[float]:
    """First natural frequency (Hz) of each tail from its free vibration after a tip load is released."""
    systems, plan = [], []
    for tail in tails:
        f1 = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2,
                                               tail.mass_per_length_kg_per_m, 1)[0]
        load = 0.02 * tail.length_m * 3.0 * tail.bending_stiffness_n_m2 / tail.length_m**3
        ramp, release = 6.0 / f1, 7.0 / f1

        def force(t, load=load, ramp=ramp, release=release):
            up = load * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / ramp, 0.0, 1.0)))
            return np.where(t < release, up, 0.0)

        s, rod = _tail_system(tail, cfg["n_elements"])
        s.clamp(rod, 0)
        s.add_point_force(rod, -1, (0.0, 0.0, 1.0), Tabulated.from_function(force, release + 1.0 / f1, 1e-3 / f1))
        systems.append(s)
        plan.append((f1, release))
    model = Model.stack(systems)
    dt = _time_step(model, cfg["dt_s"])
    f_min = min(p[0] for p in plan)
    duration = max(p[1] for p in plan) + 12.0 / f_min
    record_every = max(1, int(1.0 / (80.0 * max(p[0] for p in plan) * dt)))
    rec = completed(Simulator(model, dt).run(duration_s=duration, record_every=record_every))
    out = []
    for j, (f1, release) in enumerate(plan):
        window = (rec.times_s > release + 0.1 / f1) & (rec.times_s < release + 10.1 / f1)
        out.append(oscillation_frequency(rec.times_s[window], rec.positions_m[j, window, -1, 2]))
    return out


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    """Run the case; writes frequency-response.json and its CSV into out_dir when given."""
    cfg = SETTINGS[check_profile(profile)]
    wall0 = time.perf_counter()
    tails = [Tail(length_m=L) for L in LENGTHS_M]
    base = paper_value("fea_base_amplitude")
    rows, checks = [], []
    progress(0.0, "ring-down")
    measured_f1 = ring_down_frequency(tails, cfg)
    for li, tail in enumerate(tails):
        ei, rho_a = tail.bending_stiffness_n_m2, tail.mass_per_length_kg_per_m
        resonances = cantilever_natural_frequencies_hz(tail.length_m, ei, rho_a, 4)
        freqs = frequencies_hz(resonances, cfg["n_log"])
        rates = damping_rates(freqs, resonances)
        tip = sweep(tail, freqs, rates, cfg, lambda frac, note: progress((li + frac) / len(tails), note))
        analytic = np.array([base_excitation_tip_amplitude(f, tail.length_m, ei, rho_a, base, g)
                             for f, g in zip(freqs, rates)])
        near = np.min(np.abs(freqs[:, None] / resonances[None, :] - 1.0), axis=1) <= RESONANCE_EXCLUSION
        err = np.abs(tip - analytic) / analytic
        for f, a, an, g, nr, e in zip(freqs, tip, analytic, rates, near, err):
            rows.append({"length_m": tail.length_m, "frequency_hz": f, "base_amplitude_m": base,
                         "tip_amplitude_m": a, "analytic_tip_amplitude_m": an,
                         "damping_rate_1_per_s": g, "near_resonance": bool(nr), "rel_error": e})
        mm = f"{tail.length_m * 1e3:g}mm"
        checks.append(Check(
            name=f"first_natural_frequency_{mm}", quantity="first natural frequency (undamped ring-down)",
            unit="Hz", reference="analytic Euler-Bernoulli (beta L = 1.8751)", reference_value=float(resonances[0]),
            value=measured_f1[li], tolerance=0.01))
        worst = int(np.argmax(np.where(near, -1.0, err)))
        checks.append(Check(
            name=f"tip_amplitude_off_resonance_{mm}",
            quantity=f"steady tip amplitude, worst of {int((~near).sum())} frequencies >5% from a resonance "
                     f"(at {freqs[worst]:.3g} Hz)",
            unit="m", reference="analytic Euler-Bernoulli base excitation, same damping",
            reference_value=float(analytic[worst]), value=float(tip[worst]), tolerance=0.05))
    frame = pd.DataFrame(rows)
    result = CaseResult(
        case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0,
        notes=[f"Mass-proportional damping, damping ratio {DAMPING_RATIO} in the mode nearest each run's frequency, "
               "is applied in the simulation and in the analytic solution alike so that a steady state exists.",
               f"Frequencies within {RESONANCE_EXCLUSION:.0%} of an analytic resonance are shown but not held to the "
               "5% amplitude bar.",
               "The held base element straddles the base point (taichi_rods.builders.cantilever_tail)."],
        inputs={"pdms_youngs_modulus": {"value": Tail().youngs_modulus_pa, "unit": "Pa", "paper_key": "pdms_youngs_modulus"},
                "pdms_density": {"value": Tail().density_kg_m3, "unit": "kg/m^3", "paper_key": "pdms_density"},
                "tail_width": {"value": Tail().width_m, "unit": "m", "paper_key": "tail_width"},
                "tail_thickness": {"value": Tail().thickness_m, "unit": "m", "paper_key": "tail_thickness"},
                "base_amplitude": {"value": base, "unit": "m", "paper_key": "fea_base_amplitude"},
                "n_elements": {"value": cfg["n_elements"], "unit": "1", "paper_key": None},
                "time_step": {"value": cfg["dt_s"] if cfg["dt_s"] else "0.9 x stable estimate", "unit": "s",
                              "paper_key": "time_step"}},
        provenance=provenance.collect(),
    )
    if out_dir is not None:
        write_result(out_dir, result, {CASE: frame})
    return result
