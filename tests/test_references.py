"""Tests of the independent Euler-Bernoulli references (validation/references).

Each check compares against something computed another way: textbook numbers, limits, a
modal-superposition series, a separately written 4x4 boundary-value solve, the static
cantilever formulas, and the analytic frequency response for the time-domain FD solver.
"""
from __future__ import annotations

import numpy as np
import pytest

from taichi_rods_validation.references.beam_analytic import (base_excitation_tip_amplitude,
                                                 base_excitation_tip_response,
                                                 cantilever_beta_l,
                                                 cantilever_natural_frequencies_hz)
from taichi_rods_validation.references.beam_fd import simulate_base_driven, simulate_tip_force

# PDMS tail (PNAS 2019 FEA section), SI units
E_PA, B_M, H_M = 1.7e6, 100e-6, 10e-6
EI = E_PA * B_M * H_M**3 / 12          # 1.4167e-14 N m^2
RHOA = 965.0 * B_M * H_M               # 9.65e-7 kg/m
MU_PA_S = 0.6e-3


def zeta_perp(length_m: float) -> float:
    """Resistive-force normal drag coefficient 4 pi mu / ln(L/r), r = sqrt(b h / pi)."""
    return 4 * np.pi * MU_PA_S / np.log(length_m / np.sqrt(B_M * H_M / np.pi))


# ---------------------------------------------------------------- independent helpers

def modal_tip_response(frequency_hz, length_m, gamma_1_per_s, base_m, n_modes=60):
    """W(L) by clamped-free modal superposition of the relative motion v = w - Y.

    rhoA v_tt + gamma rhoA v_t + EI v_xxxx = -rhoA (Y_tt + gamma Y_t); mode shapes
    phi_n = cosh - cos - sigma (sinh - sin) (written without overflow), their integrals by
    composite Gauss-Legendre quadrature.
    """
    k = cantilever_beta_l(n_modes) / length_m
    xg, wg = np.polynomial.legendre.leggauss(16)        # composite Gauss, 64 panels
    panels = np.linspace(0.0, length_m, 65)
    half = 0.5 * np.diff(panels)[:, None]
    x = (panels[:-1, None] + half * (xg + 1.0)).ravel()
    wq = (half * wg).ravel()
    W = np.full(np.shape(frequency_hz), complex(base_m))
    s = RHOA * ((2 * np.pi * np.asarray(frequency_hz))**2
                - 1j * gamma_1_per_s * 2 * np.pi * np.asarray(frequency_hz))
    for kn in k:
        z = kn * length_m
        den = 1 + np.exp(-2 * z) + 2 * np.exp(-z) * np.cos(z)
        sigma = (1 - np.exp(-2 * z) - 2 * np.exp(-z) * np.sin(z)) / den

        def phi(xx):
            u = kn * xx
            return (np.exp(u - z) * (np.exp(-z) + np.cos(z) + np.sin(z)) / den
                    + 0.5 * np.exp(-u) * (1 + sigma) - np.cos(u) + sigma * np.sin(u))

        p = phi(x)
        q = s * base_m * np.sum(wq * p) / (np.sum(wq * p * p) * (EI * kn**4 - s))
        W = W + q * phi(length_m)
    return W


def bvp_tip_response(frequency_hz, length_m, gamma_1_per_s, base_m):
    """W(L) from the 4x4 boundary-value system in a scaled exponential basis e^{k (x - x_k)},
    k in {beta, -beta, i beta, -i beta}, x_k = L where Re k > 0 (so every entry is <= 1)."""
    omega = 2 * np.pi * frequency_hz
    beta = (RHOA * (omega**2 - 1j * gamma_1_per_s * omega) / EI) ** 0.25
    ks = beta * np.array([1, -1, 1j, -1j])
    x0 = np.where(ks.real > 0, length_m, 0.0)
    rows = [(0.0, 0), (0.0, 1), (length_m, 2), (length_m, 3)]  # W(0), W'(0), W''(L), W'''(L)
    A = np.array([[(k / beta)**n * np.exp(k * (x - xk)) for k, xk in zip(ks, x0)]
                  for x, n in rows])
    assert np.linalg.cond(A) < 1e6
    c = np.linalg.solve(A, np.array([base_m, 0, 0, 0], dtype=complex))
    return np.sum(c * np.exp(ks * (length_m - x0)))


# ---------------------------------------------------------------- analytic

def test_beta_l_roots_match_textbook():
    np.testing.assert_allclose(cantilever_beta_l(3), [1.87510, 4.69409, 7.85476], atol=1e-5)
    bl = cantilever_beta_l(8)
    assert np.all(np.abs(1 + np.cos(bl) * np.cosh(bl)) < 1e-6 * np.cosh(bl))
    np.testing.assert_allclose(bl[4:], (2 * np.arange(5, 9) - 1) * np.pi / 2, atol=1e-4)


@pytest.mark.parametrize("length_m", [1e-3, 2e-3])
def test_natural_frequencies(length_m):
    f = cantilever_natural_frequencies_hz(length_m, EI, RHOA, n_modes=3)
    # textbook (beta L)^2 = 3.5160, 22.0345, 61.6972
    np.testing.assert_allclose(f * 2 * np.pi * length_m**2 / np.sqrt(EI / RHOA),
                               [3.5160, 22.0345, 61.6972], rtol=2e-5)
    if length_m == 1e-3:
        assert f[0] == pytest.approx(67.80, abs=0.01)


@pytest.mark.parametrize("length_m", [1e-3, 2e-3])
def test_base_excitation_limits(length_m):
    f1 = cantilever_natural_frequencies_hz(length_m, EI, RHOA, 1)[0]
    y = 10e-6
    assert base_excitation_tip_response(0.0, length_m, EI, RHOA, y) == pytest.approx(y)
    assert base_excitation_tip_response(1e-3 * f1, length_m, EI, RHOA, y) == \
        pytest.approx(y, rel=1e-5)
    # undamped: diverges approaching f1, below f1 in phase, above f1 in antiphase
    assert base_excitation_tip_amplitude(0.999 * f1, length_m, EI, RHOA, y) > 300 * y
    assert base_excitation_tip_response(0.99 * f1, length_m, EI, RHOA, y).real > 0
    assert base_excitation_tip_response(1.01 * f1, length_m, EI, RHOA, y).real < 0
    # light damping (1 % of critical in mode 1): finite peak within 0.1 % of f1
    gamma = 0.02 * 2 * np.pi * f1
    f = np.linspace(0.9 * f1, 1.1 * f1, 4001)
    amp = base_excitation_tip_amplitude(f, length_m, EI, RHOA, y, gamma)
    assert np.all(np.isfinite(amp)) and 20 * y < amp.max() < 200 * y
    assert f[np.argmax(amp)] == pytest.approx(f1, rel=1e-3)


@pytest.mark.parametrize("length_m", [1e-3, 2e-3])
@pytest.mark.parametrize("gamma_1_per_s", [0.0, 1940.6, 50.0])
def test_base_excitation_vs_modal_and_bvp(length_m, gamma_1_per_s):
    f1 = cantilever_natural_frequencies_hz(length_m, EI, RHOA, 1)[0]
    y = 10e-6
    freqs = f1 * np.array([0.05, 0.5, 0.97, 1.7, 6.0, 20.0])
    W = base_excitation_tip_response(freqs, length_m, EI, RHOA, y, gamma_1_per_s)
    np.testing.assert_allclose(W, modal_tip_response(freqs, length_m, gamma_1_per_s, y),
                               rtol=1e-6)
    # well-conditioned up to beta L ~ 15 (and beyond)
    freqs = np.append(freqs, (15.0 / 1.8751)**2 * f1)
    W = base_excitation_tip_response(freqs, length_m, EI, RHOA, y, gamma_1_per_s)
    bvp = [bvp_tip_response(f, length_m, gamma_1_per_s, y) for f in freqs]
    np.testing.assert_allclose(W, bvp, rtol=1e-9)


# ---------------------------------------------------------------- finite differences

L1 = 1e-3


def test_fd_static_tip_load():
    force_n, t_ramp = 1.5e-9, 0.05
    tip = simulate_tip_force(L1, EI, RHOA, zeta_perp(L1), lambda t: force_n * min(t / t_ramp, 1),
                             0.2, np.array([0.2]), breakpoints_s=[t_ramp])
    assert tip[0] / (force_n * L1**3 / (3 * EI)) == pytest.approx(1.0, rel=2e-4)


def test_fd_slow_triangle_base_is_quasistatic():
    """Paper case 1 base motion (20 um, 1.25 Hz triangle): once the 10 ms relaxation is over the
    beam translates with the base, bent by the uniform drag load -zeta v_b (tip lag
    zeta v_b L^4 / (8 EI)); inertia (rhoA a_b = 0) does not enter."""
    amp_m, f_hz, zeta = 20e-6, 1.25, zeta_perp(L1)

    def tri(t):
        p = (t * f_hz) % 1.0
        return amp_m * (4 * p if p < 0.25 else 2 - 4 * p if p < 0.75 else 4 * p - 4)

    times = np.array([0.15, 0.35, 0.5])   # the base moves at +v_b before 0.2 s, -v_b after
    tip = simulate_base_driven(L1, EI, RHOA, zeta, tri, 0.5, times, breakpoints_s=[0.2])
    lag = tip - np.array([tri(t) for t in times])
    v_b = 4 * amp_m * f_hz
    expected = zeta * v_b * L1**4 / (8 * EI) * np.array([-1, 1, 1])
    assert np.all(np.abs(lag) < 0.1 * amp_m)
    np.testing.assert_allclose(lag, expected, rtol=1e-3)


def _fd_frequency_response(freq_hz, n_nodes, y_m=10e-6):
    """Complex tip amplitude from the FD solver: base Y sin(w t), fit of two periods after
    0.15 s (transient decays as e^{-99 t})."""
    t0 = np.ceil(0.15 * freq_hz) / freq_hz
    t = np.linspace(t0, t0 + 2 / freq_hz, 81)
    tip = simulate_base_driven(L1, EI, RHOA, zeta_perp(L1),
                               lambda s: y_m * np.sin(2 * np.pi * freq_hz * s), t[-1], t,
                               n_nodes=n_nodes)
    a, b = np.linalg.lstsq(np.c_[np.cos(2 * np.pi * freq_hz * t), np.sin(2 * np.pi * freq_hz * t)],
                           tip, rcond=None)[0]
    return 1j * (a - 1j * b)   # Y sin = Re[-i Y e^{iwt}]; return the response to Y e^{iwt}


def test_fd_matches_analytic_frequency_response_and_converges():
    y, f = 10e-6, 20.0
    exact = base_excitation_tip_response(f, L1, EI, RHOA, y, zeta_perp(L1) / RHOA)
    errs = [abs(_fd_frequency_response(f, n, y) - exact) / abs(exact) for n in (51, 101, 201)]
    assert errs[1] < 1e-3
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5  # second order


def test_fd_matches_analytic_at_first_natural_frequency():
    f1 = cantilever_natural_frequencies_hz(L1, EI, RHOA, 1)[0]
    exact = base_excitation_tip_response(f1, L1, EI, RHOA, 10e-6, zeta_perp(L1) / RHOA)
    assert abs(_fd_frequency_response(f1, 101) - exact) / abs(exact) < 1e-3


def test_fd_free_vibration_frequency():
    """No drag: tip force ramped on smoothly, released at 0.1 s; period from zero crossings."""
    f1 = cantilever_natural_frequencies_hz(L1, EI, RHOA, 1)[0]
    t_rel, force_n = 0.1, 1e-9
    force = lambda t: force_n * 0.5 * (1 - np.cos(np.pi * t / t_rel)) if t < t_rel else 0.0
    t = np.linspace(t_rel, t_rel + 6 / f1, 3001)
    tip = simulate_tip_force(L1, EI, RHOA, 0.0, force, t[-1], t, n_nodes=51,
                             breakpoints_s=[t_rel])
    i = np.nonzero(np.sign(tip[1:]) != np.sign(tip[:-1]))[0]
    crossings = t[i] - tip[i] * (t[i + 1] - t[i]) / (tip[i + 1] - tip[i])
    f_fd = (len(crossings) - 1) / (2 * (crossings[-1] - crossings[0]))
    assert len(crossings) >= 10
    assert f_fd == pytest.approx(f1, rel=2e-3)


def _reference_bits(flush: bool) -> str:
    """Digest of the Table S3 reference beams and a few theory velocities, computed in a fresh process
    that is (flush=True) or is not left flushing subnormals to zero by ti.init."""
    import subprocess
    import sys

    script = f"""
import hashlib, numpy as np
if {flush}:
    import taichi as ti
    ti.init(arch=ti.cpu, log_level=ti.ERROR)
from taichi_rods.runtime import fpenv
assert fpenv.flushes_subnormals() == {flush}
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods_validation import linear_theory
from taichi_rods_validation.references.beam_fd import simulate_base_driven, simulate_tip_force
ei, mass, drag, t = 1.7e6 * 100e-6 * 1e-15 / 12, 965 * 1e-9, 2.9e-3, np.linspace(0.0, 1.6, 50)
out = [simulate_base_driven(1e-3, ei, mass, drag, lambda s: 20e-6 * np.sin(2 * np.pi * 1.25 * s), 1.6, t, n_nodes=40),
       simulate_tip_force(1e-3, ei, mass, drag, lambda s: 1.5e-9 * np.sin(2 * np.pi * 1.25 * s), 1.6, t, n_nodes=40),
       np.array([linear_theory.double_tail_velocity_m_per_s(SwimmerDesign(swimmer_base_motion=m, tail_length_m=L))
                 for m in ("leg-tip", "displacement") for L in (0.4e-3, 3e-3)])]
print(hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in out)).hexdigest())
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().splitlines()[-1]


def test_references_do_not_depend_on_flushing_subnormals():
    """ti.init leaves the calling thread flushing subnormals to zero (taichi_rods.runtime.fpenv restores the
    default); the references computed in the same process (the finite-difference beams under scipy
    Radau, the small-amplitude theory) give the same bits with flushing on as with it off."""
    assert _reference_bits(True) == _reference_bits(False)
