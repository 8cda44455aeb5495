"""Finite-difference linear Euler-Bernoulli beam in a quiescent viscous fluid (no Taichi).

Equation on 0 < x < L (SI units)::

    rhoA w_tt + zeta_perp w_t + EI w_xxxx = 0

zeta_perp (N s/m^2) is a resistive-force drag on the absolute velocity (fluid at rest).
Space: uniform grid x_j = j h, j = 0..N-1, second-order central differences; the boundary
conditions enter through ghost nodes w_{-1}, w_N, w_{N+1}:

* base x = 0: w_0 prescribed (u_b(t) or 0), slope zero by w_{-1} = w_1;
* free tip x = L: w_xx = 0 and EI w_xxx = -F(t) by central differences about x_{N-1}.

Sign convention: a positive tip force F points along +w and gives positive deflection
(static tip deflection F L^3 / (3 EI)). The base node is never differentiated in time, so a
non-smooth base motion (corners) is fine. Time: scipy.integrate.solve_ivp, stiff method with
the constant sparse Jacobian, integrated piecewise between the caller's breakpoints.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp


def _fourth_derivative_operator(length_m: float, n_nodes: int):
    """(K, k_base, k_tip) with w_xxxx at nodes 1..N-1 = K w + k_base w_0 + k_tip F/EI."""
    if n_nodes < 6:
        raise ValueError("n_nodes must be at least 6")
    n, h = n_nodes, length_m / (n_nodes - 1)
    # P maps [w_0, w_1, ..., w_{N-1}, F/EI] to the extended vector w_{-1}, w_0, ..., w_{N+1}.
    P = np.zeros((n + 3, n + 1))
    P[0, 1] = 1.0                                  # w_{-1} = w_1      (w_x(0) = 0)
    P[1:n + 1, :n] = np.eye(n)                     # w_0 .. w_{N-1}
    P[n + 1, [n - 1, n - 2]] = 2.0, -1.0           # w_N = 2 w_{N-1} - w_{N-2}      (w_xx = 0)
    P[n + 2, [n - 1, n - 2, n - 3, n]] = 4.0, -4.0, 1.0, -2.0 * h**3  # EI w_xxx = -F
    D4 = np.zeros((n - 1, n + 3))                  # rows: nodes 1..N-1; column e <-> w_{e-1}
    for row, j in enumerate(range(1, n)):
        D4[row, j - 1:j + 4] = np.array([1.0, -4.0, 6.0, -4.0, 1.0]) / h**4
    M = D4 @ P
    return sp.csr_matrix(M[:, 1:n]), M[:, 0].copy(), M[:, n].copy()


def simulate_beam(length_m: float, bending_stiffness_n_m2: float,
                  mass_per_length_kg_per_m: float, drag_per_length_n_s_per_m2: float,
                  times_s: np.ndarray, base_displacement: Callable[[float], float] | None = None,
                  tip_force: Callable[[float], float] | None = None, n_nodes: int = 101,
                  breakpoints_s=(), method: str = "Radau", rtol: float = 1e-7,
                  atol_m: float | None = None, max_step_s: float = np.inf):
    """Deflection w(x_j, t) (m) at `times_s`, shape (len(times_s), n_nodes), from rest.

    base_displacement u_b(t) (m, default 0) is imposed on node 0, tip_force F(t) (N, default 0)
    at x = L. breakpoints_s: times where u_b or F have corners or jumps; the integration is
    restarted there. Returns (x_m, w).

    method: 'Radau' (default, L-stable). 'BDF' is allowed but its orders 3-5 are not A-stable
    and the lightly damped high-wavenumber modes (eigenvalues near the imaginary axis) make it
    creep along at tiny steps. atol_m (m): absolute displacement tolerance, default 1e-8 times
    the larger of max|u_b| and max|F| L^3/(3 EI) sampled on [0, t_end]; far tighter values run
    into the round-off of the h^-4 stencil and the step size collapses. rtol 1e-7 (default): for
    table-s3's two studies on 201 nodes, 1e-8 moves the last period's tip series by 8e-8 and
    5e-9 of its amplitude and takes 27 s and 134 s against 7 s and 12 s.
    """
    times_s = np.asarray(times_s, dtype=float)
    if times_s.ndim != 1 or np.any(np.diff(times_s) <= 0) or times_s[0] < 0 or times_s[-1] <= 0:
        raise ValueError("times_s must be strictly increasing, >= 0 and end after t = 0")
    ub = base_displacement or (lambda t: 0.0)
    force = tip_force or (lambda t: 0.0)
    EI, rhoA, zeta = bending_stiffness_n_m2, mass_per_length_kg_per_m, drag_per_length_n_s_per_m2
    K, k_base, k_tip = _fourth_derivative_operator(length_m, n_nodes)
    m = n_nodes - 1
    a_kw, a_kt = -(EI / rhoA) * K, -(1.0 / rhoA) * k_tip

    # A rigid zero-slope translation has zero w_xxxx, so K 1 = -k_base and the elastic force
    # can be taken from w - u_b (less cancellation than K w + k_base u_b, same value).
    if not np.allclose(K @ np.ones(m), -k_base, atol=1e-9 * np.abs(k_base).max()):
        raise AssertionError("stencil does not annihilate rigid translation")

    def rhs(t, y):
        w, v = y[:m], y[m:]
        return np.concatenate([v, a_kw @ (w - ub(t)) + a_kt * force(t) - (zeta / rhoA) * v])

    jac = sp.bmat([[None, sp.identity(m)], [a_kw, -(zeta / rhoA) * sp.identity(m)]], format="csc")
    t_end = times_s[-1]
    if atol_m is None:
        ts = np.union1d(np.linspace(0.0, t_end, 2001), times_s)
        scale = max(max(abs(ub(t)) for t in ts),
                    max(abs(force(t)) for t in ts) * length_m**3 / (3 * EI))
        atol_m = 1e-8 * scale if scale > 0 else 1e-12 * length_m
    # Velocity tolerance = displacement tolerance x the grid's highest angular frequency
    # (Gershgorin bound 4 sqrt(EI/rhoA)/h^2): every mode gets about the same displacement
    # tolerance. A slow-mode scale here makes the solver resolve the (physically negligible)
    # grid-scale ringing after each corner with ~1e-7 s steps.
    omega_max = 4.0 * np.sqrt(EI / rhoA) * ((n_nodes - 1) / length_m) ** 2
    atol = np.concatenate([np.full(m, atol_m), np.full(m, atol_m * omega_max)])

    edges = np.unique(np.concatenate([[0.0], [b for b in breakpoints_s if 0 < b < t_end], [t_end]]))
    y = np.zeros(2 * m)
    w_out = np.empty((times_s.size, n_nodes))
    for k, (ta, tb) in enumerate(zip(edges[:-1], edges[1:])):
        last = k == len(edges) - 2
        sel = (times_s >= ta) & ((times_s <= tb) if last else (times_s < tb))
        t_eval = np.unique(np.concatenate([times_s[sel], [tb]]))
        sol = solve_ivp(rhs, (ta, tb), y, method=method, t_eval=t_eval, jac=jac, rtol=rtol,
                        atol=atol, max_step=max_step_s)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{ta}, {tb}] s: {sol.message}")
        y = sol.y[:, -1]
        keep = np.isin(sol.t, times_s[sel])
        w_out[sel, 1:] = sol.y[:m, keep].T
        w_out[sel, 0] = [ub(t) for t in times_s[sel]]
    return np.linspace(0.0, length_m, n_nodes), w_out


def simulate_base_driven(length_m: float, bending_stiffness_n_m2: float,
                         mass_per_length_kg_per_m: float, drag_per_length_n_s_per_m2: float,
                         base_displacement: Callable[[float], float], t_end_s: float,
                         times_s: np.ndarray, n_nodes: int = 101, breakpoints_s=(),
                         **solver_kwargs) -> np.ndarray:
    """Tip displacement w(L, t) (m, absolute) at times_s for base w(0,t) = u_b(t), w_x(0,t) = 0,
    free tip, starting from rest and straight. t_end_s must be >= max(times_s)."""
    return _tip_series(times_s, t_end_s, length_m, bending_stiffness_n_m2, mass_per_length_kg_per_m,
                       drag_per_length_n_s_per_m2, base_displacement=base_displacement, n_nodes=n_nodes,
                       breakpoints_s=breakpoints_s, **solver_kwargs)


def simulate_tip_force(length_m: float, bending_stiffness_n_m2: float,
                       mass_per_length_kg_per_m: float, drag_per_length_n_s_per_m2: float,
                       tip_force: Callable[[float], float], t_end_s: float, times_s: np.ndarray,
                       n_nodes: int = 101, breakpoints_s=(), **solver_kwargs) -> np.ndarray:
    """Tip displacement w(L, t) (m) at times_s for a clamped base (w = w_x = 0) and a point force
    F(t) (N) at the free tip; EI w_xxx(L) = -F, so F > 0 deflects towards +w. From rest."""
    return _tip_series(times_s, t_end_s, length_m, bending_stiffness_n_m2, mass_per_length_kg_per_m,
                       drag_per_length_n_s_per_m2, tip_force=tip_force, n_nodes=n_nodes,
                       breakpoints_s=breakpoints_s, **solver_kwargs)


def _tip_series(times_s, t_end_s: float, *beam_args, **beam_kwargs) -> np.ndarray:
    """w(L, t) at times_s from simulate_beam run to t_end_s (>= the last of times_s)."""
    times_s = np.asarray(times_s, dtype=float)
    if t_end_s < times_s[-1]:
        raise ValueError("t_end_s must be >= the last of times_s")
    t_all = np.append(times_s, t_end_s) if t_end_s > times_s[-1] else times_s
    _, w = simulate_beam(*beam_args, t_all, **beam_kwargs)
    return w[:times_s.size, -1]
