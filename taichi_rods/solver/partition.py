"""Splitting one system across CPU threads: which nodes, elements and Voronoi regions each
thread (part) advances in the fused kernel (kernels.advance, `Part`).

A batch fills the threads one system per thread. When there are fewer systems than threads,
each system is cut into contiguous element ranges, one per spare thread; the parts of a system
then step together, meeting at two or three spin barriers per time step (about 0.3 us each
here), so a part must carry enough elements for its share of the step to outweigh them.
"""
from __future__ import annotations


import numpy as np

from ..errors import InputError


MIN_PART_ELEMENTS = 24  # below this a part's work (~0.1 us per element) no longer hides the barriers
MAX_PARTS = 8           # every arrival at a barrier takes the same cache line; measured only up to 2


def auto_parts(batch: int, n_elements: int, threads: int) -> int:
    """Parts per system: the threads left over by the batch, at most n_elements // MIN_PART_ELEMENTS
    and MAX_PARTS. Pass threads no larger than the cores (a part waiting at a barrier spins)."""
    if threads <= batch:
        return 1
    return max(1, min(threads // batch, n_elements // MIN_PART_ELEMENTS, MAX_PARTS))


def partition(elem_rod: np.ndarray, vor_left: np.ndarray, n_nodes: int, n_parts: int) -> np.ndarray:
    """(n_parts, 7) int32 rows (n_lo, n_hi, e_lo, e_hi, e_ext, k_lo, k_hi), see kernels.Part.

    Elements are cut into n_parts near-equal contiguous ranges; a part owns the nodes from its
    first element's first node to the next part's, the Voronoi regions that touch its elements,
    and looks one element below its range for the force on its first node.
    """
    n_e = len(elem_rod)
    if not isinstance(n_parts, (int, np.integer)) or not 1 <= n_parts <= max(1, n_e):
        raise InputError(f"parts: got {n_parts!r}; allowed range 1..{max(1, n_e)} (one element per part at least)")
    if np.any(np.diff(vor_left) < 0):
        raise ValueError("Voronoi regions must be ordered by their left element")
    cuts = [n_e * p // n_parts for p in range(n_parts + 1)]
    rows = []
    for p in range(n_parts):
        e_lo, e_hi = cuts[p], cuts[p + 1]
        n_lo = 0 if p == 0 else e_lo + int(elem_rod[e_lo])
        n_hi = n_nodes if p == n_parts - 1 else cuts[p + 1] + int(elem_rod[cuts[p + 1]])
        e_ext = max(e_lo - 1, 0)
        k_lo = int(np.searchsorted(vor_left, e_lo - 1, side="left"))
        k_hi = int(np.searchsorted(vor_left, e_hi, side="left"))
        rows.append((n_lo, n_hi, e_lo, e_hi, e_ext, k_lo, k_hi))
    return np.asarray(rows, dtype=np.int32)
