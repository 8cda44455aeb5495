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

from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.solver.batch_cost import cheapest_batches
from taichi_rods.model.builders import cantilever_tail
from taichi_rods.solver.lanes import supports as lane_supports
from taichi_rods.solver.simulator import Simulator
from taichi_rods.solver.stability import stable_dt
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Sine, Tabulated
from taichi_rods_validation.case import Case, Measured, per_profile, used_input
from taichi_rods_validation.common import Tail, finished_records, harmonic_amplitude, oscillation_frequency
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.references.beam_analytic import (base_excitation_tip_amplitude,
                                                             cantilever_natural_frequencies_hz)
from taichi_rods_validation.result import Check

LENGTHS_M = (1.0e-3, 2.0e-3)
DAMPING_RATIO = 0.1          # in the mode nearest each run's frequency
RESONANCE_EXCLUSION = 0.05   # amplitudes within 5% of a resonance are not held to the bar
AMPLITUDE_TOLERANCE = 0.05
FREQUENCY_TOLERANCE = 0.01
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


def steady_tip_amplitudes(tail: Tail, freqs: np.ndarray, rates: np.ndarray, settings,
                          progress) -> tuple[np.ndarray, np.ndarray]:
    """Steady tip amplitudes (m) at each frequency, run in batches of consecutive durations cut
    where the estimated wall time is least (batch_cost.cheapest_batches, at most settings["batch"]
    each, None: no limit), and the time step (s) each ran at (its batch's)."""
    base = paper_value("fea_base_amplitude")
    durations = 16.0 / rates + settings["fit_periods"] / freqs  # transients decay as exp(-rate t / 2)
    out = np.empty(len(freqs))
    steps = np.empty(len(freqs))

    def driven(k):
        s, rod = _tail_system(tail, settings["n_elements"])
        s.prescribe_end(rod, 0, Sine(base, float(freqs[k])), direction=(0.0, 0.0, 1.0))
        s.set_damping(float(rates[k]))
        return s

    # every run of a tail has the same time step, so its cost is its duration
    in_lanes = lane_supports(Model.stack([driven(0)]))
    groups = cheapest_batches(list(durations), in_lanes, settings["batch"])
    for gi, group in enumerate(groups):
        model = Model.stack([driven(k) for k in group])
        dt = _time_step(model, settings["dt_s"])
        steps[group] = dt
        record_every = max(1, int(1.0 / (60.0 * freqs[group].max() * dt)))
        sim = Simulator(model, dt)
        rec = finished_records(sim.run(
            duration_s=float(durations[group].max()), record_every=record_every,
            progress=lambda frac, _t: progress((gi + frac) / len(groups), f"L = {tail.length_m * 1e3:g} mm")))
        t = rec.times_s
        for j, k in enumerate(group):
            window = t >= t[-1] - settings["fit_periods"] / freqs[k]
            out[k] = harmonic_amplitude(t[window], rec.positions_m[j, window, -1, 2], float(freqs[k]))
    return out, steps


def ring_down_frequency(tails: list[Tail], settings) -> tuple[list[float], float]:
    """First natural frequency (Hz) of each tail from its free vibration after a tip load is
    released, and the time step (s) of their one batch."""
    systems, plan = [], []
    for tail in tails:
        f1 = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2,
                                               tail.mass_per_length_kg_per_m, 1)[0]
        load = 0.02 * tail.length_m * 3.0 * tail.bending_stiffness_n_m2 / tail.length_m**3
        ramp, release = 6.0 / f1, 7.0 / f1

        def force(t, load=load, ramp=ramp, release=release):
            up = load * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / ramp, 0.0, 1.0)))
            return np.where(t < release, up, 0.0)

        s, rod = _tail_system(tail, settings["n_elements"])
        s.clamp(rod, 0)
        s.add_point_force(rod, -1, (0.0, 0.0, 1.0), Tabulated.from_function(force, release + 1.0 / f1, 1e-3 / f1))
        systems.append(s)
        plan.append((f1, release))
    model = Model.stack(systems)
    dt = _time_step(model, settings["dt_s"])
    f_min = min(p[0] for p in plan)
    duration = max(p[1] for p in plan) + 12.0 / f_min
    record_every = max(1, int(1.0 / (80.0 * max(p[0] for p in plan) * dt)))
    rec = finished_records(Simulator(model, dt).run(duration_s=duration, record_every=record_every))
    out = []
    for j, (f1, release) in enumerate(plan):
        window = (rec.times_s > release + 0.1 / f1) & (rec.times_s < release + 10.1 / f1)
        out.append(oscillation_frequency(rec.times_s[window], rec.positions_m[j, window, -1, 2]))
    return out, dt


def simulate(settings, progress):
    """The ring-down of both tails, then each tail's base-excitation sweep over frequency."""
    tails = [Tail(length_m=L) for L in LENGTHS_M]
    progress(0.0, "ring-down")
    measured_f1, _ = ring_down_frequency(tails, settings)
    sweeps = []
    for li, tail in enumerate(tails):
        resonances = cantilever_natural_frequencies_hz(tail.length_m, tail.bending_stiffness_n_m2,
                                                       tail.mass_per_length_kg_per_m, 4)
        freqs = frequencies_hz(resonances, settings["n_log"])
        rates = damping_rates(freqs, resonances)
        tip, _ = steady_tip_amplitudes(tail, freqs, rates, settings,
                                       lambda frac, note: progress((li + frac) / len(tails), note))
        sweeps.append(SimpleNamespace(tail=tail, resonances=resonances, frequencies=freqs, rates=rates,
                                      tip_amplitudes=tip, ring_down_f1=measured_f1[li]))
    return sweeps


def measure(settings, sweeps) -> Measured:
    """Per tail: the analytic amplitudes with the same damping, which frequencies are near a
    resonance, and the worst relative error away from them."""
    base = paper_value("fea_base_amplitude")
    rows = []
    for sw in sweeps:
        tail = sw.tail
        ei, rho_a = tail.bending_stiffness_n_m2, tail.mass_per_length_kg_per_m
        freqs, tip, rates = sw.frequencies, sw.tip_amplitudes, sw.rates
        sw.analytic = np.array([base_excitation_tip_amplitude(f, tail.length_m, ei, rho_a, base, g)
                                for f, g in zip(freqs, rates)])
        sw.near = np.min(np.abs(freqs[:, None] / sw.resonances[None, :] - 1.0), axis=1) <= RESONANCE_EXCLUSION
        err = np.abs(tip - sw.analytic) / sw.analytic
        for f, a, an, g, nr, e in zip(freqs, tip, sw.analytic, rates, sw.near, err):
            rows.append({"length_m": tail.length_m, "frequency_hz": f, "base_amplitude_m": base,
                         "tip_amplitude_m": a, "analytic_tip_amplitude_m": an,
                         "damping_rate_1_per_s": g, "near_resonance": bool(nr), "rel_error": e})
        sw.worst = int(np.argmax(np.where(sw.near, -1.0, err)))
    return Measured(pd.DataFrame(rows), sweeps=sweeps, base_amplitude=base)


def checks(settings, m: Measured) -> list[Check]:
    out = []
    for sw in m.sweeps:
        mm = f"{sw.tail.length_m * 1e3:g}mm"
        out.append(Check(
            name=f"first_natural_frequency_{mm}", quantity="first natural frequency (undamped ring-down)",
            unit="Hz", reference="analytic Euler-Bernoulli (beta L = 1.8751)", reference_value=float(sw.resonances[0]),
            value=sw.ring_down_f1, tolerance=FREQUENCY_TOLERANCE))
        out.append(Check(
            name=f"tip_amplitude_off_resonance_{mm}",
            quantity=f"steady tip amplitude, worst of {int((~sw.near).sum())} frequencies "
                     f">{RESONANCE_EXCLUSION:.0%} from a resonance (at {sw.frequencies[sw.worst]:.3g} Hz)",
            unit="m", reference="analytic Euler-Bernoulli base excitation, same damping",
            reference_value=float(sw.analytic[sw.worst]), value=float(sw.tip_amplitudes[sw.worst]),
            tolerance=AMPLITUDE_TOLERANCE))
    return out


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    return [f"Mass-proportional damping, damping ratio {DAMPING_RATIO} in the mode nearest each run's frequency, "
            "is applied in the simulation and in the analytic solution alike so that a steady state exists.",
            f"Frequencies within {RESONANCE_EXCLUSION:.0%} of an analytic resonance are shown but not held to the "
            f"{AMPLITUDE_TOLERANCE:.0%} amplitude bar.",
            "The held base element straddles the base point (taichi_rods.model.builders.cantilever_tail)."]


def inputs(settings, m: Measured) -> dict[str, dict]:
    tail = Tail()
    return {"pdms_youngs_modulus": used_input(tail.youngs_modulus_pa, paper_key="pdms_youngs_modulus"),
            "pdms_density": used_input(tail.density_kg_m3, paper_key="pdms_density"),
            "tail_width": used_input(tail.width_m, paper_key="tail_width"),
            "tail_thickness": used_input(tail.thickness_m, paper_key="tail_thickness"),
            "base_amplitude": used_input(m.base_amplitude, paper_key="fea_base_amplitude"),
            "n_elements": used_input(settings["n_elements"], "1"),
            "time_step": used_input(settings["dt_s"] if settings["dt_s"] else "0.9 x stable estimate",
                                    paper_key="time_step")}


CASE = Case(
    name="frequency-response",
    settings=per_profile(fast={"n_elements": 32, "dt_s": None, "fit_periods": 2, "n_log": 24, "batch": None},
                         paper={"n_elements": 50, "dt_s": None, "fit_periods": 3, "n_log": 40,
                                "batch": None}),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("length_m", "frequency_hz", "base_amplitude_m", "tip_amplitude_m", "analytic_tip_amplitude_m"))
