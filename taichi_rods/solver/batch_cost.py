"""How long a batch of independent runs takes on the reference machine of 2 cores, and the cuts of
a list of runs into consecutive batches that take the least time in all.

A batch runs every member for as many steps as its longest member needs (the smallest time step,
or the longest duration). The lane kernel (lanes.py) runs groups of lanes.width_for(n) systems,
COST_THREADS groups at once; the per-system kernel runs one system per thread at PER_SYSTEM_COST
times a lane's cost. The model never reads the thread count of this machine, so the cuts, and therefore
the bits of every result, are the same on any machine.
"""
from __future__ import annotations

import math
from typing import Sequence

from .lanes import REFERENCE_THREADS, pays as lane_pays, width_for

# measured on 2 threads: 16 reduced swimmers, 209 ns per element-step one system per thread
# against 105 ns in lanes
COST_THREADS = REFERENCE_THREADS
PER_SYSTEM_COST = 2.0


def batch_cost(n: int, steps: float, in_lanes: bool) -> float:
    """Estimated wall time of a batch of n systems run for `steps` steps, in units of one lane's
    step: in lanes (in_lanes, and n as lanes.pays) ceil(groups / COST_THREADS) rounds of a group's
    width, otherwise ceil(n / COST_THREADS) rounds of PER_SYSTEM_COST."""
    if in_lanes and lane_pays(n):
        width = width_for(n)
        return math.ceil(math.ceil(n / width) / COST_THREADS) * width * steps
    return math.ceil(n / COST_THREADS) * PER_SYSTEM_COST * steps


def cheapest_batches(steps: Sequence[float], in_lanes: bool, max_size: int | None = None) -> list[list[int]]:
    """Indices of `steps` (each run's own step count) cut into batches of consecutive step counts
    (sorted, fewest first; ties in given order) with the least total batch_cost, found by dynamic
    programming over the cut points; at most max_size per batch, each batch's indices ascending."""
    order = sorted(range(len(steps)), key=lambda i: steps[i])
    limit = max_size or len(order)
    best = [0.0] + [math.inf] * len(order)  # best[j]: the least cost of the first j
    cut = [0] * (len(order) + 1)
    for j in range(1, len(order) + 1):
        for i in range(max(0, j - limit), j):
            c = best[i] + batch_cost(j - i, steps[order[j - 1]], in_lanes)
            if c < best[j]:
                best[j], cut[j] = c, i
    parts, j = [], len(order)
    while j > 0:
        parts.append(sorted(order[cut[j]:j]))
        j = cut[j]
    return parts[::-1]
