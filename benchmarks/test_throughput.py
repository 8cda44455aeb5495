"""Throughput of taichi_rods and PyElastica on the bench workloads, as pytest-benchmark cases.

Run with `pytest benchmarks --benchmark-only` (TAICHI_RODS_BENCH_QUICK=1 for CI). Each case is
timed in pedantic mode: the model is built and its first 1-step launch (kernel compilation or
numba compilation) happens before timing; K steps per round are calibrated, one warm-up round
runs untimed, then `repeats` rounds of K steps are timed. `extra_info` carries
element_steps_per_s computed from the median round.
"""
import pytest

from taichi_rods_benchmarks import workloads as W
from taichi_rods_benchmarks.conftest import bench_threads, quick_mode
from taichi_rods_benchmarks.runner import OURS, OursCase, PyElasticaCase, calibrate, set_numba_threads


def _cases():
    quick = quick_mode()
    wl = W.workloads(quick)
    if quick:
        wl = [w for w in wl if w.workload in (W.SINGLE_TAIL, W.SINGLE_TAIL_SBT, W.BATCH)]
    out = []
    for t in bench_threads():          # threads outermost: Taichi re-initialises once per count
        for w in wl:
            for code in (OURS,) if w.swimmer_model else (OURS, "pyelastica"):
                out.append(pytest.param(w, code, t, id=f"{w.workload}-n{w.n_elements}-b{w.batch}-{code}-t{t}"))
    return out


@pytest.mark.parametrize("workload,code,threads", _cases())
def test_throughput(benchmark, bench_plan, workload, code, threads):
    from taichi_rods import runtime

    runtime.init("cpu", threads)
    if code == OURS:
        case = OursCase(workload, "cpu", threads)
    else:
        pytest.importorskip("elastica")
        set_numba_threads(threads)
        case = PyElasticaCase(workload, "cpu", threads)
    case.step(1)                                   # compilation, excluded from timing
    k = bench_plan.fixed_steps if workload.fixed_steps else calibrate(case, bench_plan)
    benchmark.pedantic(case.step, args=(k,), rounds=max(bench_plan.repeats, 1), iterations=1,
                       warmup_rounds=bench_plan.warmup_launches)
    benchmark.extra_info.update({"workload": workload.workload, "code": code, "n_elements": workload.n_elements,
                                 "batch": workload.batch, "threads": threads, "steps_per_round": k,
                                 "dt_s": workload.dt_s})
    stats = getattr(benchmark, "stats", None)
    if stats is not None and getattr(stats, "stats", None) is not None:
        median = stats.stats.median
        benchmark.extra_info["steps_per_s"] = k / median
        benchmark.extra_info["element_steps_per_s"] = k * workload.element_count / median
        assert median > 0
