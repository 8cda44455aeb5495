"""Stable time step estimate for position Verlet on the discretised rod.

Verlet is stable while dt < 2 / omega_max. omega_max^2 is bounded (Gershgorin) by the largest
row sum of the mass-normalised stiffness of the linearised rod: axial/shear springs S/l0
between nodes, bending springs B/D0 between elements, and the shear coupling of node
translation and element rotation (S1 per unit angle, S1 l0 on the rotation itself). Viscous
terms add dt < 2 m / c per node (Stokes spheres excepted: the kernel integrates them implicitly),
and a joint's damping dt < 2 / rate of its rank-one term, which reaches element a's rotation through
the offset.
Joints add their springs (and an offset's lever arm) to the rows of the nodes and elements they
join; contact pairs add k to every node that can touch, whether or not it touches now. A muscle's
side anchors (System.anchor_muscle) add k to its end nodes' rows, with their coupling to the
anchoring elements' nodes (through the element's centre and the arm's turn with its tangent),
and the couples' dependence on those nodes to the elements' rotational rows.
The estimate is conservative by construction.
"""
from __future__ import annotations

import numpy as np

from ..model.system import Model
from ..model.layouts import CONTACT, ELEMENT, JOINT, MUSCLE, MUSCLE_INDEX, SYSTEM, VORONOI


def stable_time_step(model: Model) -> np.ndarray:
    """Per-system stable time step estimate in s, shape (B,)."""
    out = np.empty(model.batch)
    for b in range(model.batch):
        out[b] = system_stable_time_step(model, b)
    return out


def stable_dt(model: Model) -> float:
    """The stable time step estimate of the whole batch (its smallest member's), in s."""
    return float(np.min(stable_time_step(model)))


def system_stable_time_step(model: Model, b: int) -> float:
    """The stable time step estimate of system b of the batch, in s."""
    ep, vp, m = model.element_params[b], model.voronoi_params[b], model.node_mass[b]
    l0 = ep[:, ELEMENT.l0]
    s = ep[:, ELEMENT.slice("s")]
    j = ep[:, ELEMENT.slice("j")]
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
    k_bend = vp[:, VORONOI.slice("b")].max(axis=1) / vp[:, VORONOI.d0]
    jmin = j.min(axis=1)
    np.add.at(row_r, left, 2.0 * k_bend / jmin[left])
    np.add.at(row_r, left + 1, 2.0 * k_bend / jmin[left + 1])
    for jj, (na_, ea_, nb_, eb_, _) in enumerate(model.joint_index[:model.n_joints]):
        k, kt = model.joint_params[b, jj, JOINT.k], model.joint_params[b, jj, JOINT.kt]
        lever = float(np.linalg.norm(model.joint_params[b, jj, JOINT.slice("offset")]))
        ja = ep[ea_, ELEMENT.slice("j")].min()
        cross = k / np.sqrt(m[na_] * m[nb_])
        arm = k * lever / np.sqrt(m[na_] * ja) + k * lever / np.sqrt(m[nb_] * ja)
        row_t[na_] += k / m[na_] + cross + arm
        row_t[nb_] += k / m[nb_] + cross + arm
        row_r[ea_] += k * lever**2 / ja + 2.0 * arm
        if eb_ >= 0 and kt > 0:
            jb = ep[eb_, ELEMENT.slice("j")].min()
            row_r[ea_] += kt / ja + kt / np.sqrt(ja * jb)
            row_r[eb_] += kt / jb + kt / np.sqrt(ja * jb)
    for mm, row in enumerate(model.muscle_index[:model.n_muscles]):
        if row[MUSCLE_INDEX.anchor_0] < 0:
            continue
        k, arm = model.muscle_params[b, mm, MUSCLE.anchor_k], model.muscle_params[b, mm, MUSCLE.anchor_arm]
        e0, n = int(row[MUSCLE_INDEX.first_element]), int(row[MUSCLE_INDEX.elements])
        ends = (e0 + int(model.elem_rod[e0]), e0 + n + int(model.elem_rod[e0]))
        for node, e in zip(ends, (row[MUSCLE_INDEX.anchor_0], row[MUSCLE_INDEX.anchor_1])):
            g = 0.5 + arm / l0[e]  # the anchor's move per move of one of the element's nodes
            cross = k * g / np.sqrt(m[node] * np.minimum(m[na[e]], m[nb[e]]))
            row_t[node] += k / m[node] + 2.0 * cross
            je = j[e].min()
            row_r[e] += 0.5 * k * arm / np.sqrt(je * m[node]) + 0.5 * k * arm * g * 2.0 / np.sqrt(
                je * np.minimum(m[na[e]], m[nb[e]]))
    # every node of an element that can touch, per contact pair: (nodes, k, gamma)
    contact = [(np.unique(np.concatenate([na[lo:hi], nb[lo:hi]])), model.contact_params[b, c, CONTACT.k],
                model.contact_params[b, c, CONTACT.gamma])
               for c, (a0, a1, b0, b1) in enumerate(model.contact_index[:model.n_contacts]) for lo, hi in ((a0, a1), (b0, b1))]
    for nodes, k, _ in contact:
        row_t[nodes] += 2.0 * k / m[nodes]
    omega_max = np.sqrt(max(row_t.max(), row_r.max()))
    dt = 2.0 / omega_max

    # viscous terms treated explicitly: c dt / m < 2 per node (damping, slender body); Stokes
    # spheres are integrated implicitly and set no limit
    c = model.system_params[b, SYSTEM.damping] * m
    zeta_l = ep[:, ELEMENT.zeta] * l0
    np.add.at(c, na, 0.5 * zeta_l)
    np.add.at(c, nb, 0.5 * zeta_l)
    for jj, (na_, _, nb_, _, _) in enumerate(model.joint_index[:model.n_joints]):
        c[na_] += model.joint_params[b, jj, JOINT.nu]
        c[nb_] += model.joint_params[b, jj, JOINT.nu]
    for nodes, _, gamma in contact:
        c[nodes] += 2.0 * gamma
    if np.any(c > 0):
        dt = min(dt, float(np.min(2.0 * m[c > 0] / c[c > 0])))
    # a joint's damping acts on the slip v_a + omega_a x o - v_b, so through the offset's lever it
    # also damps element a's rotation: the rate of that rank-one term is nu (1/m_a + 1/m_b + o^2/J_a)
    for jj, (na_, ea_, nb_, _, _) in enumerate(model.joint_index[:model.n_joints]):
        nu = model.joint_params[b, jj, JOINT.nu]
        lever = float(np.linalg.norm(model.joint_params[b, jj, JOINT.slice("offset")]))
        rate = nu * (1.0 / m[na_] + 1.0 / m[nb_] + lever**2 / ep[ea_, ELEMENT.slice("j")].min())
        if rate > 0:
            dt = min(dt, 2.0 / rate)
    return float(dt)
