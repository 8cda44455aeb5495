"""LU factors of every system's Jacobian on one fixed pattern of 3 x 3 blocks, formed in one
launch and solved with in one launch.

The implicit step's Jacobians (jacobian.Pattern) share one pattern of 3 x 3 blocks, a block per
pair of entities (nodes and elements, 3 unknowns each), and it is structurally symmetric:
entity i's forces depend on entity j's state where j's depend on i's. So the batch's factors
share one block pattern too, found once (`Elimination.of`):

    A' = P A P^T = L U      P: the reverse Cuthill-McKee order of the entities (few fills)
                            L block unit lower, U block upper triangular, the pivot blocks U_ii
                            on the block diagonal of A'

The fill is that of the elimination tree: block column k of L holds A''s blocks below the
diagonal and every block of its children's columns below k (the parent of column k is its
first block below the diagonal). The factors are kept block row by block row, system after
system in one array, L's part of row i (columns below i) then U's (i and above), each block its
9 entries row by row, and formed row by row (`factorise`):

    W = block row i of A'
    for each k < i in L's part of row i, in order:  W_k = W_k U_kk^-1,  W_j -= W_k U_kj (j > k)
    block row i of L, U = W;  U_ii kept as its inverse

The solve (`substitute`) is the substitution L z = P r forward, U y = z backward, x = P^T y.

The pivot blocks are not chosen by size: the step's Jacobian is I + c dF/du scaled by each
entity's mass or inertia, so that for small c it is near the identity and for large c it is
dominated by the elastic stiffness, symmetric and positive (implicit.py). A pivot block that is
singular or not finite marks its system's Jacobian as singular; Newton's method then stops
(implicit.py).
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from ..runtime.backend import ti
from . import layout
from .jacobian import Pattern

nd1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
nv2 = ti.types.ndarray(dtype=ti.math.vec3, ndim=2)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@dataclass
class Elimination:
    """The block pattern of every system's factors (the module docstring).

    order (m,): block row i of A' is entity order[i]; ptr (m + 1,), col (blocks,): the factors'
    block row i is in blocks ptr[i] to ptr[i + 1], at the block columns col (ascending) of A';
    diag (m,): the block U_ii; position (nnz,): the entry of the factors' array (block * 9 +
    3 * row + column) each stored entry of the Jacobian's pattern (its CSC order, Pattern.nz_rows
    / nz_cols) goes to."""

    order: np.ndarray
    ptr: np.ndarray
    col: np.ndarray
    diag: np.ndarray
    position: np.ndarray

    @property
    def blocks(self) -> int:
        """Blocks of L and U together (L's identity blocks on the diagonal not stored)."""
        return int(self.col.size)

    @classmethod
    def of(cls, pattern: Pattern) -> "Elimination":
        m = pattern.n // 3
        rows, cols = pattern.nz_rows // 3, pattern.nz_cols // 3
        a = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(m, m))
        order = reverse_cuthill_mckee(a, symmetric_mode=True).astype(np.int64)
        rank = np.empty(m, dtype=np.int64)
        rank[order] = np.arange(m)
        ap = a[order][:, order].tocsc()
        below = [set(ap.indices[ap.indptr[k]:ap.indptr[k + 1]][ap.indices[ap.indptr[k]:ap.indptr[k + 1]] > k].tolist())
                 for k in range(m)]
        for k in range(m):  # the elimination tree: a column's fill passes to its parent
            if below[k]:
                parent = min(below[k])
                below[parent] |= below[k] - {parent}
        left = [[] for _ in range(m)]  # by symmetry, L's row i holds the columns k whose fill holds i
        for k in range(m):
            for i in below[k]:
                left[i].append(k)
        col, diag, ptr = [], np.zeros(m, np.int64), np.zeros(m + 1, np.int64)
        for i in range(m):
            row = sorted(left[i]) + [i] + sorted(below[i])
            diag[i] = ptr[i] + len(left[i])
            col += row
            ptr[i + 1] = ptr[i] + len(row)
        col = np.asarray(col, dtype=np.int64)
        block = {(i, int(j)): p for i in range(m) for p, j in zip(range(ptr[i], ptr[i + 1]), col[ptr[i]:ptr[i + 1]])}
        position = np.array([9 * block[(int(rank[r]), int(rank[c]))] for r, c in zip(rows, cols)], dtype=np.int64)
        position += 3 * (pattern.nz_rows % 3) + pattern.nz_cols % 3
        return cls(order, ptr, col, diag, position)


class Factors:
    """Every system's factors on one Elimination: formed from the finite differences of the
    residual (`form`), then solved with (`solve`), each in one launch over the systems."""

    def __init__(self, pattern: Pattern, batch: int):
        self.pattern = pattern
        self.elimination = e = Elimination.of(pattern)
        self.batch = batch
        self._structure = tuple(_ints(a) for a in (e.order, e.ptr, e.col, e.diag))
        colour = pattern.colour[pattern.nz_cols]
        by_copy = np.lexsort((pattern.nz_rows, colour))  # the entries in the order their differences lie in memory
        self._entries = tuple(_ints(a[by_copy]) for a in (colour, pattern.nz_rows, pattern.nz_cols, e.position))
        self._factors = ti.ndarray(ti.f64, shape=(batch * 9 * e.blocks,))  # system b's from b * 9 * blocks on
        self._work = ti.ndarray(ti.f64, shape=(batch * 9 * e.order.size,))  # and its working space from b * 9 * m
        self._failed = np.zeros(batch, dtype=np.int32)

    def form(self, delta_r: np.ndarray, r0: np.ndarray, delta_u: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Factorise the Jacobian J[i, j] = (delta_r[colour j * B + b, i] - r0[b, i]) /
        delta_u[b, j] of every system b in mask (B,) (delta_r (count * B, n): the residuals of
        the coloured perturbations, r0 (B, n): the residual, delta_u (B, n): the
        perturbations); the others keep their factors. The mask (B,) of those formed whose
        Jacobian has a singular or non-finite pivot block."""
        self._failed[...] = 0
        factorise(np.ascontiguousarray(delta_r), np.ascontiguousarray(r0), np.ascontiguousarray(delta_u),
                  np.ascontiguousarray(mask, dtype=np.int32), *self._entries, *self._structure[1:], self._factors,
                  self._work, self._failed)
        return self._failed.astype(bool)

    @property
    def kernel_arrays(self) -> tuple:
        """(order, ptr, col, diag, factors, working space): what `substitute` reads."""
        return (*self._structure, self._factors, self._work)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x (B, n) with J_b x_b = rhs_b for every system b, on the factors of the last `form`."""
        b = rhs.shape[0]
        out = np.empty((b, self.pattern.n // 3, 3))
        solve(np.ascontiguousarray(rhs, dtype=np.float64).reshape(b, -1, 3), *self.kernel_arrays, out)
        return out.reshape(b, -1)


def _ints(a: np.ndarray):
    """a as a Taichi int32 ndarray."""
    out = ti.ndarray(ti.i32, shape=a.shape)
    out.from_numpy(np.ascontiguousarray(a, dtype=np.int32))
    return out


@ti.func
def block(a: ti.template(), o):
    """The 3 x 3 block whose 9 entries (row by row) start at a[o]."""
    return ti.Matrix([[a[o + 3 * r + c] for c in ti.static(range(3))] for r in ti.static(range(3))], ti.f64)


@ti.func
def set_block(a: ti.template(), o, m):
    for r, c in ti.static(ti.ndrange(3, 3)):
        a[o + 3 * r + c] = m[r, c]


@ti.kernel
def factorise(delta_r: nd2, r0: nd2, delta_u: nd2, mask: ni1, colour: ni1, rows: ni1, cols: ni1, position: ni1,
              ptr: ni1, col: ni1, diag: ni1, f: nd1, w: nd1, failed: ni1):
    """The Jacobian of each system b in mask from its finite differences into its factors'
    entries (f from b * 9 * blocks), then L and U block row by block row (the module
    docstring), w working space (from b * 9 * m); failed[b] = 1 for a singular or non-finite
    pivot block."""
    n_b, m = r0.shape[0], diag.shape[0]
    blocks = ptr[m]
    for b, it in ti.ndrange(n_b, ti.static(layout.iterations_per_system())):  # a task per system (layout.py)
        if it == 0 and mask[b] != 0:
            fo, wo = 9 * b * blocks, 9 * b * m
            for p in range(9 * blocks):
                f[fo + p] = 0.0
            for q in range(rows.shape[0]):
                i = rows[q]
                f[fo + position[q]] = (delta_r[colour[q] * n_b + b, i] - r0[b, i]) / delta_u[b, cols[q]]
            for i in range(m):
                for p in range(ptr[i], ptr[i + 1]):
                    set_block(w, wo + 9 * col[p], block(f, fo + 9 * p))
                for p in range(ptr[i], diag[i]):
                    k = col[p]
                    lik = block(w, wo + 9 * k) @ block(f, fo + 9 * diag[k])  # (U_kk kept as its inverse)
                    set_block(w, wo + 9 * k, lik)
                    for pp in range(diag[k] + 1, ptr[k + 1]):
                        j = wo + 9 * col[pp]
                        set_block(w, j, block(w, j) - lik @ block(f, fo + 9 * pp))
                for p in range(ptr[i], ptr[i + 1]):
                    set_block(f, fo + 9 * p, block(w, wo + 9 * col[p]))
                pivot = block(f, fo + 9 * diag[i])
                det = pivot.determinant()
                if det == 0.0 or not (ti.abs(det) < ti.math.inf):
                    failed[b] = 1
                else:
                    set_block(f, fo + 9 * diag[i], pivot.inverse())


@ti.func
def substitute(b, rhs: ti.template(), order: ti.template(), ptr: ti.template(), col: ti.template(),
               diag: ti.template(), f: ti.template(), z: ti.template(), x: ti.template()):
    """x_b = P^T U^-1 L^-1 P rhs_b for system b (the module docstring): rhs and x (B, m)
    3-vectors, an entity each; z working space."""
    m = order.shape[0]
    fo, zo = 9 * b * ptr[m], 9 * b * m
    for i in range(m):
        zi = rhs[b, order[i]]
        for p in range(ptr[i], diag[i]):
            zi -= block(f, fo + 9 * p) @ ti.Vector([z[zo + 3 * col[p] + d] for d in ti.static(range(3))], ti.f64)
        for d in ti.static(range(3)):
            z[zo + 3 * i + d] = zi[d]
    for ii in range(m):
        i = m - 1 - ii
        zi = ti.Vector([z[zo + 3 * i + d] for d in ti.static(range(3))], ti.f64)
        for p in range(diag[i] + 1, ptr[i + 1]):
            zi -= block(f, fo + 9 * p) @ ti.Vector([z[zo + 3 * col[p] + d] for d in ti.static(range(3))], ti.f64)
        yi = block(f, fo + 9 * diag[i]) @ zi
        for d in ti.static(range(3)):
            z[zo + 3 * i + d] = yi[d]
        x[b, order[i]] = yi


@ti.kernel
def solve(rhs: nv2, order: ni1, ptr: ni1, col: ni1, diag: ni1, f: nd1, z: nd1, x: nv2):
    """substitute() for each system."""
    for b, it in ti.ndrange(rhs.shape[0], ti.static(layout.iterations_per_system())):  # a task per system
        if it == 0:
            substitute(b, rhs, order, ptr, col, diag, f, z, x)
