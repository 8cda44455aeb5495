"""Kinetic and elastic energy of the discretised rods (the energy the scheme of Ref. 4 conserves
in the absence of dissipation and external work), from a Simulator's current state."""
from __future__ import annotations

import numpy as np

from ..model.rotations import relative_rotation_vector
from ..model.system import Model
from ..model.layouts import ELEMENT, VORONOI


def energies(model: Model, x: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
    """Per system (B,): translational and rotational kinetic, shear/stretch and bend/twist
    elastic energy, and their total, all in J."""
    ep, vp = model.element_params, model.voronoi_params
    na = np.arange(model.n_elements) + model.elem_rod
    out = {k: np.zeros(model.batch) for k in ("kinetic_translational", "kinetic_rotational",
                                               "shear_stretch", "bend_twist")}
    for b in range(model.batch):
        out["kinetic_translational"][b] = 0.5 * np.sum(model.node_mass[b] * np.sum(v[b] ** 2, axis=1))
        out["kinetic_rotational"][b] = 0.5 * np.sum(ep[b, :, ELEMENT.slice("j")] * w[b] ** 2)
        l0 = ep[b, :, 0]
        d = x[b, na + 1] - x[b, na]
        sigma = np.einsum("kij,kj->ki", q[b], d / l0[:, None]) - np.array([0.0, 0.0, 1.0])
        out["shear_stretch"][b] = 0.5 * np.sum(ep[b, :, ELEMENT.slice("s")] * sigma**2 * l0[:, None])
        left = model.vor_left
        kappa = np.array([relative_rotation_vector(q[b, e + 1], q[b, e]) for e in left]) / vp[b, :, VORONOI.d0, None]
        dk = kappa - vp[b, :, VORONOI.slice("k0")]
        out["bend_twist"][b] = 0.5 * np.sum(vp[b, :, VORONOI.slice("b")] * dk**2 * vp[b, :, VORONOI.d0, None])
    out["total"] = sum(out.values())
    return out
