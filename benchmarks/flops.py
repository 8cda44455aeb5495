"""Floating-point operations per element-step of the fused kernel, and the machine's FP64 rate.

The count is by hand from `taichi_rods/solver/kernels.py` (kernel `advance` and the stages it calls:
damping_forces, strains_and_internal_forces, bending_and_twisting_couples, point_forces,
dynamic_update, prescribed_rates, kinematic_update, prescribed_values; the path of a step
between records, which is every timed step: `sim.advance(K)` records only at the end). It is the
count of one step of one system, split into what runs per node, per element, per Voronoi region
and once per step.

Convention: +, -, *, / and sqrt count 1 each (an FMA is 2); sin, cos, acos would count 1 each
but none is evaluated on the small-angle paths the benchmark takes (listed apart below);
comparisons, min/max, negation, integer index arithmetic and loads/stores count 0. Arithmetic
with the literal constants 0 and 1 that the compiler folds (fast_math: the zero entries of
`s * I` and of the skew matrix, `- vec3(0, 0, 1)` on two components) is not counted;
constant-by-constant arithmetic (`1.0 / 6.0`) is folded at compile time and not counted; a
subexpression written twice is counted once where it is literally the same (`phi.dot(phi)` in
`kinematic_update` and `rotation`).

Branches: `rotation(phi)` takes its Taylor branch when |omega dt|^2 <= 1e-4 and
`rotation_vector` its series branch when sin^2(theta) <= 2.5e-3 (an element-to-element turn
under ~2.9 degrees); both hold throughout these workloads. The other branches cost
LARGE_ANGLE_EXTRA more.

A system split across threads (taichi_rods/solver/partition.py) does, per extra part, one element's
force work twice (the element below the part's range) and recomputes two element lengths at the
part's Voronoi boundary: 0.2% of a 1000-element step at 2 parts, not counted. Ownership tests are
comparisons (0).
"""


import time

import numpy as np

# The count below is of these versions of the step's sources; `breakdown()` reports whether the
# files on disk still match them (a changed kernel needs a recount, not a silent stale number),
# and the bench's peak-fraction bar fails while they do not. The lane kernel, which runs the
# bench's batches, has not been counted: its entry is None until it is.
COUNTED_SOURCES = {
    "taichi_rods/solver/kernels.py": "88fcaa19c1983fd4075581ed003cead16e229721173fe31b83d06450a52f8b75",
    "taichi_rods/solver/lanes.py": None,
}
COUNTED_KERNEL_COMMIT = "after a launch's first prescribed values took the time expression of the step after a record (one multiply and one add per launch, as before), and the kernel's stages became named ti.funcs with ti from backend.py (the per-step arithmetic in the same order, so the count stands; element path as counted at dc9c46a; joint, muscle and contact loops are empty in the counted workloads; ownership tests and barriers are 0)"

# --- per node (n + 1 per rod) -----------------------------------------------------------------
PER_NODE = {
    "force init: -gamma m v (damping term, always evaluated)": 1 + 3,
    "dynamic: v += (dt / m) F  (1 mul, 3 mul, 3 add)": 1 + 3 + 3,
    "kinematic: x += dt v": 3 + 3,
    "kinematic: instability check += sum(x) + sum(v)": 2 + 2 + 1 + 1,
}

# --- per element (n per rod) ------------------------------------------------------------------
PER_ELEMENT = {
    "d = x[a+1] - x[a]": 3,
    "l = |d| + 1e-300 (3 mul, 2 add, sqrt, add)": 7,
    "1 / l (the element's one division)": 1,
    "tangent = d / l": 3,
    "dilatation e = l / l0 and 1 / e = l0 / l": 1 + 1,
    "sigma = Q (d / l0) - d3 (3 mul, mat-vec 9 mul + 6 add, 1 sub)": 19,
    "stress n = S sigma (diagonal)": 3,
    "lab = Q^T n / e (mat-vec 15, 3 mul)": 18,
    "scatter +lab, -lab to the two nodes": 6,
    "J omega": 3,
    "dv = v[a+1] - v[a]": 3,
    "de/dt = d . dv / l / l0": 7,
    "torque: (Q t) x n l0  (mat-vec 15, cross 9, scale 3)": 27,
    "torque: (J omega / e) x omega  (3 mul, cross 9)": 12,
    "torque: J omega de/dt / e^2  (2 mul, 3 mul)": 5,
    "torque: - gamma J omega": 3,
    "torque: sum of the four terms": 9,
    "dynamic: omega += dt e J^-1 tau  (3 mul, 1 mul, 3 mul, 3 add)": 10,
    "kinematic: phi = dt omega": 3,
    "kinematic: th2 = phi . phi": 5,
    "rotation: Taylor s(th2), c2(th2)": 5 + 5,
    "rotation: (1 - c2 th2) I  (2, then 3 on the diagonal)": 2 + 3,
    "rotation: - s [phi]x  (6 non-zero entries)": 6,
    "rotation: c2 phi phi^T  (outer 9, scale 9)": 18,
    "rotation: sum of the three terms (9 entries overlap)": 9,
    "kinematic: Q = R Q  (3x3 by 3x3: 27 mul + 18 add)": 45,
}

PER_ELEMENT_SBT = {
    "SBT: v_e = (v[a] + v[a+1]) / 2": 6,
    "SBT: half = -zeta l (v_e - (v_e . t) t / 2) / 2": 17,
    "SBT: add half to both nodes' forces": 6,
}

# --- per Voronoi region (n - 1 per rod) -------------------------------------------------------
PER_VORONOI = {
    "rotation_vector: M = Q[k+1] Q[k]^T  (27 mul + 18 add)": 45,
    "rotation_vector: axial vector of M - M^T": 3,
    "rotation_vector: sin^2 = |v|^2 / 4": 6,
    "rotation_vector: theta / sin(theta) series (Horner)": 9,
    "rotation_vector: branch test trace(M)": 2,
    "rotation_vector: -ratio v / 2": 4,
    "kappa = rotation vector / D0 (stored 1 / D0)": 3,
    "kappa - kappa0": 3,
    "couple = B (kappa - kappa0)": 3,
    "voronoi dilatation eps = (l[k] + l[k+1]) / 2 / D0": 3,
    "1 / eps^3 (the region's one division)": 3,
    "bend couple / eps^3": 3,
    "twist term kappa x couple D0 / (2 eps^3)  (cross 9, three scalings)": 18,
    "scatter to both elements": 12,
}

# --- once per step and system (one clamp, one tabulated point force) --------------------------
PER_STEP = {
    "times t + dt/2, t + dt, t + 3 dt/2": 6,
    "clamp: prescribed rates (v = rate d)": 3,
    "clamp: prescribed values (x = x0 + w d)": 6,
    "point force: tabulated waveform (inside the ramp; 2 divisions)": 8,
    "point force: F += w d": 6,
}

# what the untaken branches would add
LARGE_ANGLE_EXTRA = {
    "rotation, |omega dt|^2 > 1e-4: sqrt, sin/th, 1 - cos, /th2 (+ sin, cos)": 4,
    "rotation_vector, sin^2 > 2.5e-3: tr/2 - 1/2, th/sin (+ acos, sin)": 3,
}

DIVISIONS = {
    "per node": 0,
    "per element": 1,
    "per Voronoi region": 1,
    "per step": 2,
}


def source_sha256(relative: str) -> str | None:
    """The sha256 of one of the repository's files now (None where it cannot be read)."""
    import hashlib
    from pathlib import Path

    try:
        return hashlib.sha256((Path(__file__).resolve().parent.parent / relative).read_bytes()).hexdigest()
    except OSError:
        return None


def count_matches_sources() -> bool:
    """Whether every source the count covers is the version it was counted on."""
    return all(counted is not None and source_sha256(path) == counted for path, counted in COUNTED_SOURCES.items())


def per_node() -> int:
    return sum(PER_NODE.values())


def per_element(sbt: bool = False) -> int:
    return sum(PER_ELEMENT.values()) + (sum(PER_ELEMENT_SBT.values()) if sbt else 0)


def per_voronoi() -> int:
    return sum(PER_VORONOI.values())


def per_step() -> int:
    return sum(PER_STEP.values())


def flops_per_step(n_elements: int, sbt: bool = False) -> int:
    """One step of one system holding one clamped rod of n_elements with one point force."""
    n = int(n_elements)
    return (n + 1) * per_node() + n * per_element(sbt) + (n - 1) * per_voronoi() + per_step()


def flops_per_element_step(n_elements: int, sbt: bool = False) -> float:
    return flops_per_step(n_elements, sbt) / n_elements


def breakdown(n_elements: int = 50, sbt: bool = False) -> dict:
    """A JSON-ready account of the count."""
    n = int(n_elements)
    return {
        "source": "taichi_rods/solver/kernels.py: advance() and its stages, the step between records; counted by hand "
                  "(see benchmarks/flops.py for the item list and the convention)",
        "convention": "+ - * / sqrt = 1 (FMA = 2); compare, min/max, negation, loads/stores = 0; "
                      "small-angle branches (taken throughout)",
        "per_node": per_node(), "per_element": per_element(False), "per_element_sbt_extra": per_element(True) - per_element(False),
        "per_voronoi": per_voronoi(), "per_step": per_step(),
        "divisions": dict(DIVISIONS),
        "n_elements": n, "sbt": sbt,
        "per_step_total": flops_per_step(n, sbt),
        "per_element_step": flops_per_element_step(n, sbt),
        "per_element_step_asymptotic": per_node() + per_element(sbt) + per_voronoi(),
        "large_angle_branch_extra": dict(LARGE_ANGLE_EXTRA),
        "counted_sources_sha256": dict(COUNTED_SOURCES),
        "counted_kernel_commit": COUNTED_KERNEL_COMMIT,
        "sources_sha256_now": {path: source_sha256(path) for path in COUNTED_SOURCES},
        "count_matches_kernel_source": count_matches_sources(),
    }


# --- the machine's sustained FP64 rate --------------------------------------------------------
# Each chain iterates x <- x * x + a (one multiply-add, 2 flops, on the chain's own value). The
# recurrence is non-linear on purpose: with Taichi's fast_math, LLVM reassociates a linear one
# (x <- x m + a) across unrolled iterations and "beats" the hardware. With a = 0.2 every chain
# converges to the fixed point 0.2764 and stays finite. 64 chains per work item fill the FMA
# pipelines (latency x ports x vector lanes); LLVM vectorises them (256-bit on this CPU).
CHAINS = 64
# Taichi 1.7.4's CPU backend hands a parallel range-for to its threads in blocks of 512
# iterations (`loop_config(block_dim=...)` applies to GPUs only): a range of <= 512 items runs on
# one thread. 1024 items per thread give every thread two blocks.
ITEMS_PER_THREAD = 1024

_kernel = None


def _fma_kernel():
    global _kernel
    if _kernel is None:
        from taichi_rods.runtime.backend import ti

        acc_t = ti.types.vector(CHAINS, ti.f64)

        @ti.kernel
        def fma_chains(n_iter: ti.i32, a: ti.f64, out: ti.types.ndarray(dtype=ti.f64, ndim=1)):
            ti.loop_config(block_dim=1)
            for item in range(out.shape[0]):
                acc = acc_t(0.0)
                for c in ti.static(range(CHAINS)):
                    acc[c] = 0.1 + 1e-3 * c + 1e-6 * item
                for _ in range(n_iter):
                    acc = acc * acc + a   # CHAINS independent multiply-adds (2 flops each)
                out[item] = acc.sum()

        _kernel = fma_chains
    return _kernel


def measure_fp64_peak(threads: int, arch: str = "cpu", seconds: float = 0.5, repeats: int = 5) -> dict:
    """Sustained FP64 rate of a Taichi multiply-add loop (float64, CHAINS independent chains per
    work item, ITEMS_PER_THREAD items per thread), median of `repeats` launches of ~`seconds`.

    Initialises Taichi for (arch, threads) through taichi_rods.runtime.
    """
    import warnings

    from taichi_rods import runtime

    runtime.init(arch, threads)
    out = np.zeros(ITEMS_PER_THREAD * threads)
    with warnings.catch_warnings():   # Taichi warns about unrolling more than 32 chains
        warnings.simplefilter("ignore", SyntaxWarning)
        kernel = _fma_kernel()
        t0 = time.perf_counter()
        kernel(10, 0.2, out)                   # compile
        compile_s = time.perf_counter() - t0
    n_iter = 16
    while True:
        t0 = time.perf_counter()
        kernel(n_iter, 0.2, out)
        wall = time.perf_counter() - t0
        if wall > 0.05 or n_iter > 1 << 26:
            break
        n_iter *= 4
    n_iter = int(max(1, min(2**31 - 1, n_iter * seconds / wall)))
    kernel(n_iter, 0.2, out)                   # warm-up
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        kernel(n_iter, 0.2, out)
        walls.append(time.perf_counter() - t0)
    if not np.all(np.isfinite(out)):
        raise RuntimeError("FMA loop produced non-finite values")
    flops = 2.0 * CHAINS * n_iter * out.size
    med = float(np.median(walls))
    return {"threads": threads, "arch": arch, "gflop_per_s": flops / med / 1e9,
            "gflop_per_s_best": flops / min(walls) / 1e9, "n_iter": n_iter, "work_items": int(out.size),
            "chains_per_item": CHAINS, "repeats": repeats, "compile_s": compile_s,
            "kernel": "benchmarks/flops.py: x <- x * x + a on 64 independent float64 chains per work item"}
