"""Floating-point operations per element-step of each kernel, counted from the step's own
source, and the machine's FP64 rate.

`count_step(model, kernel)` runs one step of one system of `model` through the stages of
taichi_rods/solver/stages.py, in the order of the kernel's `advance` between records (every
timed step: `sim.advance(K)` records only at the end), on numbers that count their arithmetic
(flop_trace.py gives the convention). The same stages run in both kernels; they differ in:
- the waveforms: the per-system kernel evaluates a waveform where a stage uses it, the lane
  kernel evaluates every waveform of its systems twice per step (lanes.waveforms_at);
- work the per-system kernel skips by a test (`stages.tested` at width 1: the slender body drag
  of an element without drag), which the lane kernel does in every lane.

The count is made from the model itself, so joints, muscles, contact and waveforms are counted
where the workload has them, and branches follow its initial state (the small-angle series of
the rotations throughout a tail's run). A system split across threads (taichi_rods/solver/
partition.py) does, per extra part, one element's force work twice and measures two element
lengths again: 0.2% of a 1000-element step at 2 parts, not counted.

`sequence_matches_kernels()` checks the counted sequence of stages against both kernels'
`advance`: the peak-fraction bar holds only while it does.
"""

import ast
import inspect
import time

import numpy as np

from . import flop_trace

# the stages of one step between records, in the order both kernels call them
COUNTED_STEP = ("damping_forces", "strains_and_internal_forces", "bending_and_twisting_couples", "point_forces",
                "joint_forces", "muscle_forces", "contact_forces", "dynamic_update", "stokes_spheres",
                "prescribed_rates", "kinematic_update", "unstable", "prescribed_values")
NOT_PER_STEP = ("record", "whole", "Part")  # at a record; a launch's setup
KERNELS = ("per system", "lanes")
REPRESENTATIVE_TIME_S = 0.5  # the time of the counted step (waveforms whose cost depends on it)


def _kernel_module(kernel: str):
    from taichi_rods.solver import kernels, lanes

    return {"per system": kernels, "lanes": lanes}[kernel]


def stage_calls(kernel: str) -> list[str]:
    """The stages.* calls of the kernel's `advance`, in source order."""
    module = _kernel_module(kernel)
    tree = ast.parse(inspect.getsource(module))
    advance = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "advance")
    calls = [n for n in ast.walk(advance) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and isinstance(n.func.value, ast.Name) and n.func.value.id == "stages"]
    return [c.func.attr for c in sorted(calls, key=lambda c: (c.lineno, c.col_offset))]


def sequence_matches_kernels() -> bool:
    """Whether each kernel's `advance` calls exactly the counted stages per step (apart from
    records and setup), the forces and the dynamic update in the counted order (the lane kernel's
    loop starts at the kinematic update, so the step's order is only cyclic there)."""
    forces_and_update = COUNTED_STEP[:COUNTED_STEP.index("kinematic_update")]
    for kernel in KERNELS:
        calls = stage_calls(kernel)
        if set(calls) - set(NOT_PER_STEP) != set(COUNTED_STEP):
            return False
        it = iter(calls)
        if not all(any(c == name for c in it) for name in forces_and_update):
            return False
    return True


def count_step(model, kernel: str = "per system", system: int = 0, dt_s: float = 1e-7, state=None,
               one_launch: bool = False) -> dict:
    """Flops of one step of system `system` of `model` in `kernel`: {"per_stage": {stage: flops},
    "flops": total, "libm": sin/cos/acos/exp calls, "n_elements": elements of the system, "state":
    the system's x, v, q, w after the step}, from `state` (a State; default the model's rest
    state) at REPRESENTATIVE_TIME_S, or at the state's own step.

    one_launch: the step as a launch of one step runs it, from the first kinematic half step to
    the last (uncounted), which gives the values `Simulator.advance(1)` gives from `state`."""
    from taichi_rods.model.layouts import ELEMENT, SYSTEM
    from taichi_rods.solver import kernels, stages

    if kernel not in KERNELS:
        raise ValueError(f"kernel: got {kernel!r}; allowed: {KERNELS}")
    lanes = kernel == "lanes"
    sp = flop_trace.rebound(stages, kernels, overrides={"tested": (lambda switch, cond: True)} if lanes else None)
    A = flop_trace.Array
    m, b = model, system
    bn, n, e = m.batch, m.n_nodes, m.n_elements
    nv = int(np.asarray(m.vor_left).size)
    with flop_trace.counting() as tally:
        tally.on = False
        if state is None:
            x, q = A(m.positions), A(m.directors)
            v, w = A(np.zeros((bn, n, 3))), A(np.zeros((bn, e, 3)))
        else:
            x, q, v, w = A(state.x), A(state.q), A(state.v), A(state.w)
        force, torque, length, dil = A(None, (bn, n, 3)), A(None, (bn, e, 3)), A(None, (bn, e)), A(np.ones((bn, e)))
        mass, inv_mass = A(m.node_mass), A(1.0 / np.asarray(m.node_mass))
        ep, vp, sysp = A(m.element_params), A(m.voronoi_params), A(m.system_params)
        elem_rod, vor_left = A(np.asarray(m.elem_rod, dtype=np.int32)), A(np.asarray(m.vor_left, dtype=np.int32))
        feat = {name: (int(getattr(m, f"n_{name}")), A(np.asarray(getattr(m, f"{idx}_index"), dtype=np.int32)),
                       A(getattr(m, f"{idx}_params")))
                for name, idx in (("constraints", "constraint"), ("forces", "force"), ("spheres", "sphere"),
                                  ("joints", "joint"), ("muscles", "muscle"), ("contacts", "contact"))}
        wav, tab = A(m.waveform_params), A(m.waveform_tables)
        own = flop_trace.CountingPart(0, n, 0, e, 0, 0, nv)
        gamma = sysp[b, SYSTEM.damping]
        dt = flop_trace.Counted(dt_s)
        h = 0.5 * dt  # once per launch
        s = 0 if one_launch else 3
        step0 = flop_trace.Counted(float(state.step if one_launch else round(REPRESENTATIVE_TIME_S / dt_s)))
        n_waves = int(np.asarray(m.waveform_params).shape[1])
        if lanes:  # the stages read the waveforms waveforms_at evaluated
            def drive(wav_, tab_, b_, w_, t_):
                was, tally.on = tally.on, False
                r = sp.waveform(wav_, tab_, b_, w_, t_)
                tally.on = was
                return r[0], r[1]
        else:
            drive = sp.waveform_drive
        drag = bool(np.any(np.asarray(m.element_params)[b, :, ELEMENT.zeta] > 0.0)) if lanes else True
        per_stage: dict[str, int] = {}

        def run(name, *args):
            before = tally.flops
            out = getattr(sp, name)(*args)
            per_stage[name] = per_stage.get(name, 0) + tally.flops - before
            return out

        if one_launch:  # the launch's first kinematic half step
            sp.kinematic_update(b, h, x, v, q, w, own, 1)
            sp.prescribed_values(b, step0 * dt + h, *feat["constraints"], wav, tab, drive, x, q, own, 1)
        tally.on = True
        before = tally.flops
        t_half = (step0 + (s + 0.5)) * dt
        t_next = (step0 + (s + 1)) * dt
        t_pos = t_next + h
        per_stage["times"] = tally.flops - before
        if lanes:
            before = tally.flops
            for t in (t_half, t_pos):
                for k in range(n_waves):
                    sp.waveform(wav, tab, b, k, t)
            per_stage["waveforms_at"] = tally.flops - before
        c, f, sph, jnt, mus, cnt = (feat[k] for k in ("constraints", "forces", "spheres", "joints", "muscles",
                                                      "contacts"))
        run("damping_forces", b, gamma, mass, v, force, own, 1)
        run("strains_and_internal_forces", b, gamma, drag, elem_rod, ep, x, v, q, w, force, torque, length, dil, own,
            False, 1)
        run("bending_and_twisting_couples", b, vor_left, elem_rod, vp, x, q, torque, length, own, False, 1)
        run("point_forces", b, t_half, *f, wav, tab, drive, force, own, 1)
        run("joint_forces", b, t_half, *jnt, wav, tab, drive, x, v, q, w, force, torque, 1)
        run("muscle_forces", b, t_half, *mus, wav, tab, drive, elem_rod, ep, x, q, length, force, torque, 1)
        run("contact_forces", b, *cnt, elem_rod, ep, x, v, length, force, 1)
        run("dynamic_update", b, dt, inv_mass, ep, force, torque, dil, v, w, own, 1)
        run("stokes_spheres", b, dt, *sph, inv_mass, ep, dil, v, w, own, 1)
        run("prescribed_rates", b, t_half, *c, wav, tab, drive, v, w, own, 1)
        check, spin = run("kinematic_update", b, h if one_launch else dt, x, v, q, w, own, 1)
        run("unstable", check, spin)
        run("prescribed_values", b, t_next if one_launch else t_pos, *c, wav, tab, drive, x, q, own, 1)
        value = (lambda arr, shape: np.array([float(arr[(b, *i)]) for i in np.ndindex(*shape)]).reshape(shape))
        after = {"x": value(x, (n, 3)), "v": value(v, (n, 3)), "q": value(q, (e, 3, 3)), "w": value(w, (e, 3))}
        return {"per_stage": per_stage, "flops": tally.flops, "libm": tally.by_kind.get("libm", 0),
                "by_operation": {k: v for k, v in tally.by_kind.items() if k != "libm"},
                "n_elements": e, "kernel": kernel, "state": after}


_CACHE: dict = {}


def flops_per_element_step(model, kernel: str) -> float:
    """count_step's flops over the system's elements (one count per model object and kernel)."""
    key = (id(model), kernel)
    if key not in _CACHE:
        _CACHE[key] = (model, count_step(model, kernel))
    return _CACHE[key][1]["flops"] / _CACHE[key][1]["n_elements"]


def breakdown(model, kernel: str, label: str) -> dict:
    """A JSON-ready account of one workload's count."""
    c = count_step(model, kernel)
    return {
        "source": "taichi_rods/solver/stages.py, run stage by stage in the order of the kernel's advance between "
                  "records, on counted float64 values (benchmarks/flop_trace.py)",
        "convention": "+ - * / sqrt = 1 (FMA = 2); compare, min/max, select, negation, loads/stores = 0; constant "
                      "folding and common subexpressions as the compiler does; sin/cos/acos/exp tallied apart",
        "workload": label, "kernel": kernel, "n_elements": c["n_elements"],
        "per_step_total": c["flops"], "per_element_step": c["flops"] / c["n_elements"],
        "per_stage": c["per_stage"], "by_operation": c["by_operation"], "libm_calls_per_step": c["libm"],
        "counted_step": list(COUNTED_STEP),
        "count_matches_kernel_source": sequence_matches_kernels(),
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
