"""Solves with several sparse LU factorisations in one launch.

SuperLU (scipy.sparse.linalg.splu) factorises a matrix as Pr A Pc = L U, with L unit lower and U
upper triangular. `Factors` keeps the L and U of a few such matrices in compressed columns, and
`Factors.solve` finds x with A x = b for each of them in one launch, one matrix per CPU thread:

    z = Pr b          z[perm_r[j]] = b[j]
    L U y = z         forward, then backward substitution, column by column
    x = Pc y          x[j] = y[perm_c[j]]

The implicit integrator (implicit.py) factorises its Jacobians once and solves with them at
many Newton iterations; this is those solves, without a call into SuperLU per matrix.
"""

import numpy as np

from .. import runtime
from ..runtime.backend import ti

nd1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


class Factors:
    """The L and U factors of `count` matrices of at most `size` rows each."""

    def __init__(self, count: int, size: int):
        runtime.init(None)  # the architecture already initialised, the CPU if none
        self.count, self.size = count, size
        self._lu: list = [None] * count
        self._arrays: tuple | None = None  # the factors as the kernel reads them, made on the next solve
        self._work = np.zeros((count, size))

    def set(self, k: int, lu) -> None:
        """Matrix k's factorisation (a SuperLU object), or None."""
        self._lu[k] = lu
        self._arrays = None

    def _pack(self) -> tuple:
        """Every matrix's permutations and L, U columns, one row (or one run of the flat arrays) each."""
        c, n = self.count, self.size
        perm_r, perm_c = np.zeros((c, n), np.int32), np.zeros((c, n), np.int32)
        rows = np.zeros(c, np.int32)
        parts = {"L": [], "U": []}
        ptr = {"L": np.zeros((c, n + 1), np.int32), "U": np.zeros((c, n + 1), np.int32)}
        offset = {"L": 0, "U": 0}
        for k, lu in enumerate(self._lu):
            if lu is None:
                continue
            m = lu.shape[0]
            rows[k] = m
            perm_r[k, :m], perm_c[k, :m] = lu.perm_r, lu.perm_c
            for name, factor in (("L", lu.L), ("U", lu.U)):
                ptr[name][k, : m + 1] = factor.indptr + offset[name]
                ptr[name][k, m + 1:] = factor.indptr[-1] + offset[name]
                offset[name] += factor.nnz
                parts[name].append(factor)
        flat = []
        for name in ("L", "U"):
            mats = parts[name]
            flat += [np.concatenate([f.indices for f in mats] or [np.zeros(0)]).astype(np.int32),
                     np.concatenate([f.data for f in mats] or [np.zeros(0)]).astype(np.float64)]
        return rows, perm_r, perm_c, ptr["L"], flat[0], flat[1], ptr["U"], flat[2], flat[3]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x (count, size) with A_k x_k = rhs_k for every matrix k that has factors (its first
        rows entries; the rest, and the rows of a matrix without factors, are 0)."""
        if self._arrays is None:
            self._arrays = self._pack()
        out = np.zeros((self.count, self.size))
        solve_all(np.ascontiguousarray(rhs, dtype=np.float64), *self._arrays, self._work, out)
        return out


@ti.kernel
def solve_all(rhs: nd2, rows: ni1, perm_r: ni2, perm_c: ni2, l_ptr: ni2, l_row: ni1, l_val: nd1, u_ptr: ni2,
              u_row: ni1, u_val: nd1, z: nd2, x: nd2):
    """x_k = Pc U^-1 L^-1 Pr rhs_k for each matrix k (the module docstring): its L and U in
    compressed columns (columns j: entries l_ptr[k, j] to l_ptr[k, j + 1] of l_row, l_val), its
    rows entries; z is working space of x's shape."""
    for k in range(rhs.shape[0]):  # one task per matrix
        n = rows[k]
        for j in range(n):
            z[k, perm_r[k, j]] = rhs[k, j]
        for j in range(n):  # L z' = z, unit diagonal
            zj = z[k, j]
            for p in range(l_ptr[k, j], l_ptr[k, j + 1]):
                if l_row[p] != j:
                    z[k, l_row[p]] -= l_val[p] * zj
        for jj in range(n):  # U y = z', from the last column
            j = n - 1 - jj
            diagonal = 1.0
            for p in range(u_ptr[k, j], u_ptr[k, j + 1]):
                if u_row[p] == j:
                    diagonal = u_val[p]
            yj = z[k, j] / diagonal
            z[k, j] = yj
            for p in range(u_ptr[k, j], u_ptr[k, j + 1]):
                if u_row[p] != j:
                    z[k, u_row[p]] -= u_val[p] * yj
        for j in range(n):
            x[k, j] = z[k, perm_c[k, j]]
