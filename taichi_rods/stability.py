"""Stable time step estimate for position Verlet on the discretised rod.

Verlet is stable while dt < 2 / omega_max. omega_max^2 is bounded (Gershgorin) by the largest
row sum of the mass-normalised stiffness of the linearised rod: axial/shear springs S/l0
between nodes, bending springs B/D0 between elements, and the shear coupling of node
translation and element rotation (S1 per unit angle, S1 l0 on the rotation itself). Viscous
terms add dt < 2 m / c per node (Stokes spheres excepted: the kernel integrates them implicitly).
The estimate is conservative by construction.
"""
from __future__ import annotations

import numpy as np

from .system import EP_J, EP_S, EP_ZETA, VP_B, VP_D0, Model


def stable_time_step(model: Model) -> np.ndarray:
    """Per-system stable time step estimate in s, shape (B,)."""
    out = np.empty(model.batch)
    for b in range(model.batch):
        out[b] = _one(model, b)
    return out


def stable_dt(model: Model) -> float:
    """The stable time step estimate of the whole batch (its smallest member's), in s."""
    return float(np.min(stable_time_step(model)))


def _one(model: Model, b: int) -> float:
    ep, vp, m = model.ep[b], model.vp[b], model.node_mass[b]
    l0 = ep[:, 0]
    s = ep[:, EP_S:EP_S + 3]
    j = ep[:, EP_J:EP_J + 3]
    na = np.arange(model.n_elements) + model.elem_rod
    nb = na + 1
    k_axial = s.max(axis=1) / l0

    # translational rows: springs to both neighbours plus shear coupling to the elements' rotation
    row_t = np.zeros(model.n_nodes)
    for ends, other in ((na, nb), (nb, na)):
        np.add.at(row_t, ends, k_axial / m[ends] + k_axial / np.sqrt(m[ends] * m[other])
                  + s[:, 0] / np.sqrt(m[ends] * j[:, 0]))

    # rotational rows: bending springs to neighbours, shear stiffness on the rotation, coupling
    row_r = s[:, 0] * l0 / j[:, 0] + 2.0 * s[:, 0] / np.sqrt(j[:, 0] * np.minimum(m[na], m[nb]))
    left = model.vor_left
    k_bend = vp[:, VP_B:VP_B + 3].max(axis=1) / vp[:, VP_D0]
    jmin = j.min(axis=1)
    np.add.at(row_r, left, 2.0 * k_bend / jmin[left])
    np.add.at(row_r, left + 1, 2.0 * k_bend / jmin[left + 1])
    omega_max = np.sqrt(max(row_t.max(), row_r.max()))
    dt = 2.0 / omega_max

    # viscous terms treated explicitly: c dt / m < 2 per node (damping, slender body); Stokes
    # spheres are integrated implicitly and set no limit
    c = model.sysp[b, 0] * m
    zeta_l = ep[:, EP_ZETA] * l0
    np.add.at(c, na, 0.5 * zeta_l)
    np.add.at(c, nb, 0.5 * zeta_l)
    if np.any(c > 0):
        dt = min(dt, float(np.min(2.0 * m[c > 0] / c[c > 0])))
    return float(dt)
