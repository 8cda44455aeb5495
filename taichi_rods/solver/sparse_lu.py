"""LU factors of every system's Jacobian on one fixed pattern, formed in one launch and solved
with in one launch.

The implicit step's Jacobians (jacobian.Pattern) share one pattern, and it is structurally
symmetric: entity i's forces depend on entity j's state where j's depend on i's. So the batch's
factors share one pattern too, found once (`Elimination.of`):

    A' = P A P^T = L U      P: the reverse Cuthill-McKee order of the pattern (few fills)
                            L unit lower, U upper triangular, the pivots on the diagonal of A'

The fill is that of the elimination tree: column k of L holds A''s entries below the diagonal
and every entry of its children's columns below k (the parent of column k is its first entry
below the diagonal). The factors are kept row by row in one array per system, L's part of row
i (columns below i) then U's (i and above), and formed row by row (`factorise`):

    w = row i of A'
    for each k < i in L's part of row i, in order:  w_k = w_k / U_kk,  w_j -= w_k U_kj (j > k)
    row i of L, U = w

The solve (`solve`) is the substitution L z = P r forward, U y = z backward, x = P^T y.

The pivots are not chosen by size: the step's Jacobian is I + c dF/du scaled by each entity's
mass or inertia, so that for small c it is near the identity and for large c it is dominated by
the elastic stiffness, symmetric and positive (implicit.py). A pivot that is zero or not finite
marks its system's Jacobian as singular; Newton's method then stops (implicit.py).
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from ..runtime.backend import ti
from .jacobian import Pattern

nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@dataclass
class Elimination:
    """The pattern of every system's factors (the module docstring).

    order (n,): row i of A' is row order[i] of A; ptr (n + 1,), col (fill,): the factors' row i
    is in entries ptr[i] to ptr[i + 1], at the columns col (ascending) of A'; diag (n,): the
    entry of U_ii; slot (nnz,): the entry each stored entry of the Jacobian's pattern (its CSC
    order, Pattern.nz_rows / nz_cols) goes to."""

    order: np.ndarray
    ptr: np.ndarray
    col: np.ndarray
    diag: np.ndarray
    slot: np.ndarray

    @property
    def fill(self) -> int:
        """Entries of L and U together (L's unit diagonal not stored)."""
        return int(self.col.size)

    @classmethod
    def of(cls, pattern: Pattern) -> "Elimination":
        n = pattern.n
        a = sp.csr_matrix((np.ones(pattern.nz_rows.size), (pattern.nz_rows, pattern.nz_cols)), shape=(n, n))
        order = reverse_cuthill_mckee(a, symmetric_mode=True).astype(np.int64)
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        ap = a[order][:, order].tocsc()
        below = [set(ap.indices[ap.indptr[k]:ap.indptr[k + 1]][ap.indices[ap.indptr[k]:ap.indptr[k + 1]] > k].tolist())
                 for k in range(n)]
        for k in range(n):  # the elimination tree: a column's fill passes to its parent
            if below[k]:
                parent = min(below[k])
                below[parent] |= below[k] - {parent}
        rows = [[] for _ in range(n)]  # by symmetry, L's row i and U's column i are U's row i reflected
        for k in range(n):
            for i in below[k]:
                rows[i].append(k)
        cols, diag, ptr = [], np.zeros(n, np.int64), np.zeros(n + 1, np.int64)
        for i in range(n):
            row = sorted(rows[i]) + [i] + sorted(below[i])
            diag[i] = ptr[i] + len(rows[i])
            cols += row
            ptr[i + 1] = ptr[i] + len(row)
        col = np.asarray(cols, dtype=np.int64)
        where = {(i, int(j)): p for i in range(n) for p, j in zip(range(ptr[i], ptr[i + 1]), col[ptr[i]:ptr[i + 1]])}
        slot = np.array([where[(int(rank[r]), int(rank[c]))] for r, c in zip(pattern.nz_rows, pattern.nz_cols)])
        return cls(order, ptr, col, diag, slot)


class Factors:
    """Every system's factors on one Elimination: formed from the finite differences of the
    residual (`form`), then solved with (`solve`), each in one launch over the systems."""

    def __init__(self, pattern: Pattern, batch: int):
        self.pattern = pattern
        self.elimination = e = Elimination.of(pattern)
        self.batch = batch
        ints = (lambda a: _ints(a))
        self._structure = (ints(e.order), ints(e.ptr), ints(e.col), ints(e.diag))
        self._entries = (ints(pattern.colour[pattern.nz_cols]), ints(pattern.nz_rows), ints(pattern.nz_cols),
                         ints(e.slot))
        self._factors = ti.ndarray(ti.f64, shape=(batch, max(e.fill, 1)))
        self._work = ti.ndarray(ti.f64, shape=(batch, pattern.n))
        self._failed = np.zeros(batch, dtype=np.int32)

    def form(self, delta_r: np.ndarray, r0: np.ndarray, delta_u: np.ndarray) -> np.ndarray:
        """Factorise every system's Jacobian J[i, j] = (delta_r[colour j * B + b, i] - r0[b, i]) /
        delta_u[b, j] (delta_r (count * B, n): the residuals of the coloured perturbations,
        r0 (B, n): the residual, delta_u (B, n): the perturbations); the mask (B,) of the systems
        whose Jacobian has a zero or non-finite pivot."""
        self._failed[...] = 0
        factorise(np.ascontiguousarray(delta_r), np.ascontiguousarray(r0), np.ascontiguousarray(delta_u),
                  *self._entries, *self._structure[1:], self._factors, self._work, self._failed)
        return self._failed.astype(bool)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x (B, n) with J_b x_b = rhs_b for every system b, on the factors of the last `form`."""
        out = np.empty_like(rhs, dtype=np.float64)
        solve(np.ascontiguousarray(rhs, dtype=np.float64), *self._structure, self._factors, self._work, out)
        return out


def _ints(a: np.ndarray):
    """a as a Taichi int32 ndarray."""
    out = ti.ndarray(ti.i32, shape=a.shape)
    out.from_numpy(np.ascontiguousarray(a, dtype=np.int32))
    return out


@ti.kernel
def factorise(delta_r: nd2, r0: nd2, delta_u: nd2, colour: ni1, rows: ni1, cols: ni1, slot: ni1, ptr: ni1,
              col: ni1, diag: ni1, f: nd2, w: nd2, failed: ni1):
    """Each system's Jacobian from its finite differences into its factors' entries f, then L
    and U row by row (the module docstring), w working space (B, n); failed[b] = 1 for a zero or
    non-finite pivot."""
    n_b = r0.shape[0]
    for b in range(n_b):
        for p in range(f.shape[1]):
            f[b, p] = 0.0
        for q in range(rows.shape[0]):
            i = rows[q]
            f[b, slot[q]] = (delta_r[colour[q] * n_b + b, i] - r0[b, i]) / delta_u[b, cols[q]]
        for i in range(diag.shape[0]):
            for p in range(ptr[i], ptr[i + 1]):
                w[b, col[p]] = f[b, p]
            for p in range(ptr[i], diag[i]):
                k = col[p]
                lik = w[b, k] / f[b, diag[k]]
                w[b, k] = lik
                for pp in range(diag[k] + 1, ptr[k + 1]):
                    j = col[pp]
                    w[b, j] = w[b, j] - lik * f[b, pp]  # (not -=, which Taichi makes atomic)
            for p in range(ptr[i], ptr[i + 1]):
                f[b, p] = w[b, col[p]]
            pivot = f[b, diag[i]]
            if pivot == 0.0 or not (ti.abs(pivot) < ti.math.inf):
                failed[b] = 1


@ti.kernel
def solve(rhs: nd2, order: ni1, ptr: ni1, col: ni1, diag: ni1, f: nd2, z: nd2, x: nd2):
    """x_b = P^T U^-1 L^-1 P rhs_b for each system b (the module docstring); z working space."""
    n = order.shape[0]
    for b in range(rhs.shape[0]):
        for i in range(n):
            zi = rhs[b, order[i]]
            for p in range(ptr[i], diag[i]):
                zi -= f[b, p] * z[b, col[p]]
            z[b, i] = zi
        for ii in range(n):
            i = n - 1 - ii
            zi = z[b, i]
            for p in range(diag[i] + 1, ptr[i + 1]):
                zi -= f[b, p] * z[b, col[p]]
            z[b, i] = zi / f[b, diag[i]]
        for i in range(n):
            x[b, order[i]] = z[b, i]
