"""Which unknowns of the implicit step couple, and a colouring that gives its finite-difference
Jacobian in a few batched residual evaluations.

Unknowns of one system: the new node velocities and element angular velocities, u = (v (N, 3),
omega (E, 3)) flattened, 3 per entity (entity i < N: node i; entity N + e: element e). Two
entities are linked where one's forces depend on the other's state at one remove: a node and
its elements, neighbouring elements of a rod (a Voronoi region), and every entity of a joint, a
muscle rod (with the elements it is anchored beside) or a contact pair with every other. A node's force and an element's torque depend on
the entities at most two links away, so the Jacobian's pattern is the square of the linked
graph, in 3 x 3 blocks. Columns whose rows never meet (entities more than four links apart) are
perturbed together; a greedy colouring gives each entity one colour, and each of its 3
components one Jacobian column per colour.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..model.layouts import CONTACT_INDEX, JOINT_INDEX, MUSCLE_INDEX
from ..model.system import Model


def linked_entities(model: Model) -> sp.csr_matrix:
    """(N + E) x (N + E) boolean adjacency of the model's entities, with the diagonal."""
    m = model
    n, e_count = m.n_nodes, m.n_elements
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    e = np.arange(e_count)
    first = e + m.elem_rod
    pairs += [(first, n + e), (first + 1, n + e)]
    left = m.vor_left.astype(np.int64)
    pairs.append((n + left, n + left + 1))

    def element_entities(lo: int, hi: int) -> list[int]:
        els = list(range(lo, hi))
        nodes = sorted({int(x + m.elem_rod[x]) + d for x in els for d in (0, 1)})
        return nodes + [n + x for x in els]

    groups: list[list[int]] = []
    for j in range(m.n_joints):
        row = m.joint_index[j]
        groups.append([int(row[JOINT_INDEX.node_a]), n + int(row[JOINT_INDEX.element_a]),
                       int(row[JOINT_INDEX.node_b])]
                      + ([n + int(row[JOINT_INDEX.element_b])] if row[JOINT_INDEX.element_b] >= 0 else []))
    for k in range(m.n_muscles):
        row = m.muscle_index[k]
        lo = int(row[MUSCLE_INDEX.first_element])
        group = element_entities(lo, lo + int(row[MUSCLE_INDEX.elements]))
        for column in (MUSCLE_INDEX.anchor_0, MUSCLE_INDEX.anchor_1):  # the elements it is anchored beside
            if row[column] >= 0:
                group += element_entities(int(row[column]), int(row[column]) + 1)
        groups.append(group)
    for k in range(m.n_contacts):
        row = m.contact_index[k]
        groups.append(element_entities(int(row[CONTACT_INDEX.a_lo]), int(row[CONTACT_INDEX.a_hi]))
                      + element_entities(int(row[CONTACT_INDEX.b_lo]), int(row[CONTACT_INDEX.b_hi])))
    for g in groups:
        a, b = np.meshgrid(np.asarray(g), np.asarray(g))
        pairs.append((a.ravel(), b.ravel()))
    rows = np.concatenate([p[0] for p in pairs] + [p[1] for p in pairs] + [np.arange(n + e_count)])
    cols = np.concatenate([p[1] for p in pairs] + [p[0] for p in pairs] + [np.arange(n + e_count)])
    size = n + e_count
    adj = sp.csr_matrix((np.ones(rows.size, dtype=bool), (rows, cols)), shape=(size, size))
    adj.sum_duplicates()
    return adj.astype(bool)


def greedy_colours(conflict: sp.csr_matrix) -> np.ndarray:
    """A colour per vertex, no two conflicting vertices alike (largest degree first)."""
    size = conflict.shape[0]
    colours = -np.ones(size, dtype=np.int64)
    degree = np.diff(conflict.indptr)
    for v in np.argsort(-degree, kind="stable"):
        nbr = conflict.indices[conflict.indptr[v]:conflict.indptr[v + 1]]
        used = set(colours[nbr].tolist())
        c = 0
        while c in used:
            c += 1
        colours[v] = c
    return colours


@dataclass
class Pattern:
    """The Jacobian's sparsity in compressed columns, and its colouring.

    n: unknowns per system; colour (n,): the batch evaluation each column is perturbed in;
    count: how many colours; rows, indptr: the CSC structure; nz_rows, nz_cols (nnz,): each
    stored entry's row and column, in CSC order."""

    n: int
    colour: np.ndarray
    count: int
    rows: np.ndarray
    indptr: np.ndarray
    nz_rows: np.ndarray
    nz_cols: np.ndarray

    @classmethod
    def of(cls, model: Model) -> "Pattern":
        adj = linked_entities(model).astype(np.int32)
        reach = (adj @ adj).astype(bool).astype(np.int32).tocsr()  # rows: which entities each row depends on
        conflict = (reach.T @ reach).astype(bool).tocsr()
        ent_colour = greedy_colours(conflict)
        colour = (3 * np.repeat(ent_colour, 3) + np.tile(np.arange(3), ent_colour.size)).astype(np.int64)
        coo = reach.tocoo()
        r = (3 * coo.row[:, None, None] + np.arange(3)[None, :, None] + 0 * np.arange(3)[None, None, :]).ravel()
        c = (3 * coo.col[:, None, None] + 0 * np.arange(3)[None, :, None] + np.arange(3)[None, None, :]).ravel()
        order = np.lexsort((r, c))
        r, c = r[order], c[order]
        n = 3 * adj.shape[0]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(c, minlength=n))])
        return cls(n, colour, int(colour.max()) + 1, r.astype(np.int32), indptr.astype(np.int32), r, c)

    def matrix(self, delta_r: np.ndarray, delta_u: np.ndarray) -> sp.csc_matrix:
        """One system's Jacobian from the residual changes delta_r (count, n) of the coloured
        perturbations delta_u (n,)."""
        data = delta_r[self.colour[self.nz_cols], self.nz_rows] / delta_u[self.nz_cols]
        return sp.csc_matrix((data, self.rows, self.indptr), shape=(self.n, self.n))
