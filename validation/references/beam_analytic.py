"""Analytic results for a linear Euler-Bernoulli cantilever (no Taichi, no taichi_rods).

Beam equation on 0 < x < L (SI units throughout)::

    rhoA w_tt + gamma rhoA w_t + EI w_xxxx = 0

EI: bending stiffness (N m^2), rhoA: mass per length (kg/m), gamma: mass-proportional damping
rate (1/s) acting on the absolute (lab-frame) velocity, i.e. a drag force -gamma m v per node.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


def cantilever_beta_l(n_modes: int) -> np.ndarray:
    """First `n_modes` roots of the clamped-free frequency equation 1 + cos(x) cosh(x) = 0.

    Solved as cos(x) + 1/cosh(x) = 0 (same roots, bounded), which has exactly one root in each
    interval ((n-1) pi, n pi).
    """
    f = lambda x: np.cos(x) + 1.0 / np.cosh(x)
    return np.array([brentq(f, (n - 1) * np.pi, n * np.pi, xtol=1e-15, rtol=1e-15)
                     for n in range(1, n_modes + 1)])


def cantilever_natural_frequencies_hz(length_m: float, bending_stiffness_n_m2: float,
                                      mass_per_length_kg_per_m: float,
                                      n_modes: int = 3) -> np.ndarray:
    """Undamped clamped-free frequencies f_n = (beta_n L)^2 / (2 pi L^2) sqrt(EI / rhoA) (Hz)."""
    bl = cantilever_beta_l(n_modes)
    return bl**2 / (2 * np.pi * length_m**2) * np.sqrt(bending_stiffness_n_m2
                                                        / mass_per_length_kg_per_m)


def base_excitation_tip_response(frequency_hz, length_m: float, bending_stiffness_n_m2: float,
                                 mass_per_length_kg_per_m: float, base_amplitude_m: float,
                                 damping_rate_1_per_s: float = 0.0):
    """Complex steady-state amplitude W(L) of the absolute tip displacement (m).

    Solves rhoA w_tt + gamma rhoA w_t + EI w_xxxx = 0 with w(0,t) = Re[Y e^{i omega t}],
    w_x(0,t) = 0, w_xx(L,t) = w_xxx(L,t) = 0 and w(L,t) = Re[W(L) e^{i omega t}].
    With beta^4 = rhoA (omega^2 - i gamma omega) / EI and W(x) written in the Krylov-Duncan
    functions S, T, U, V of beta x, the base conditions give W = Y S + C U + D V, the tip
    conditions a 2x2 system for C, D, and eliminating them gives the closed form

        W(L) = Y (cosh z + cos z) / (1 + cosh z cos z),   z = beta L (complex).

    It is evaluated as Y (1 + cos z sech z) / (sech z + cos z), which neither overflows nor
    cancels for |z| up to several hundred, and tends to Y as z -> 0. Vectorised over frequency.
    """
    omega = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
    beta4 = mass_per_length_kg_per_m * (omega**2 - 1j * damping_rate_1_per_s * omega) \
        / bending_stiffness_n_m2
    z = beta4 ** 0.25 * length_m  # principal root; any of the four roots gives the same W(L)
    sech, cos = 1.0 / np.cosh(z), np.cos(z)
    with np.errstate(divide="ignore", invalid="ignore"):
        w_tip = base_amplitude_m * (1.0 + cos * sech) / (sech + cos)
    return w_tip[()] if np.ndim(w_tip) == 0 else w_tip


def base_excitation_tip_amplitude(frequency_hz, length_m: float, bending_stiffness_n_m2: float,
                                  mass_per_length_kg_per_m: float, base_amplitude_m: float,
                                  damping_rate_1_per_s: float = 0.0):
    """|W(L)| (m): steady-state absolute tip amplitude; see base_excitation_tip_response."""
    return np.abs(base_excitation_tip_response(frequency_hz, length_m, bending_stiffness_n_m2,
                                               mass_per_length_kg_per_m, base_amplitude_m,
                                               damping_rate_1_per_s))
