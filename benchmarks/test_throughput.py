"""Throughput of taichi_rods and PyElastica on the bench workloads, as pytest-benchmark cases.

Run with `pytest benchmarks --benchmark-only` (TAICHI_RODS_BENCH_QUICK=1 for CI). Each case is
timed in pedantic mode: the model is built and its first 1-step launch (kernel compilation or
numba compilation) happens before timing; K steps per round are calibrated, one warm-up round
runs untimed, then `repeats` rounds of K steps are timed. `extra_info` carries
element_steps_per_s computed from the median round.

In both modes (timed, or `--benchmark-disable`, which runs the K steps once) each case must have
advanced every step asked of it to a finite state that a tail under its tip load can reach, and
the single tail must end where PyElastica's does after the same steps.
"""
import numpy as np
import pytest

from taichi_rods_benchmarks import workloads as W
from taichi_rods_benchmarks.conftest import bench_threads, quick_mode
from taichi_rods_benchmarks.runner import (AGREEMENT_TOLERANCE, OURS, THEIRS, OursCase, PyElasticaCase, calibrate,
                                           set_numba_threads)

pytestmark = pytest.mark.slow  # the throughput benchmark


# tip positions after the steps each case took, by (workload, threads, steps) then code: the
# second code of a pair is compared against the first
_TIPS: dict[tuple, dict[str, np.ndarray]] = {}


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
    before = case.steps
    rounds = max(bench_plan.repeats, 1)
    benchmark.pedantic(case.step, args=(k,), rounds=rounds, iterations=1, warmup_rounds=bench_plan.warmup_launches)
    launches = 1 if benchmark.disabled else rounds + bench_plan.warmup_launches
    assert case.steps - before == k * launches      # every launch ran its k steps
    tip = case.tip_m()
    assert tip.shape == (3,) and np.all(np.isfinite(tip))
    if not workload.swimmer_model:
        assert_tip_under_its_load(tip)
        if workload.workload == W.SINGLE_TAIL:
            assert_agrees_with_the_other_code(workload, threads, case.steps, code, tip)
    benchmark.extra_info.update({"workload": workload.workload, "code": code, "n_elements": workload.n_elements,
                                 "batch": workload.batch, "threads": threads, "steps_per_round": k,
                                 "dt_s": workload.dt_s})
    stats = getattr(benchmark, "stats", None)
    if stats is not None and getattr(stats, "stats", None) is not None:
        median = stats.stats.median
        benchmark.extra_info["steps_per_s"] = k / median
        benchmark.extra_info["element_steps_per_s"] = k * workload.element_count / median
        assert median > 0


def assert_tip_under_its_load(tip: np.ndarray) -> None:
    """A clamped tail started at rest under a tip load ramped up and held: the tip has moved along
    the load, and by at most the dynamic overshoot of its static deflection F L^3 / 3 E I (twice
    it; 2.2 leaves room for shear and large slopes)."""
    moved = tip - W.tip_rest_position_m()
    static = W.TIP_FORCE_N * W.LENGTH_M**3 / (3.0 * W.E_PDMS_PA * W.WIDTH_M * W.THICKNESS_M**3 / 12.0)
    assert float(moved @ W.FORCE_DIRECTION) > 0.0
    assert float(np.linalg.norm(moved)) <= 2.2 * static


def assert_agrees_with_the_other_code(workload, threads: int, steps: int, code: str, tip: np.ndarray) -> None:
    """The single tail's tip after the same steps in both codes, within the bench's agreement bar
    (relative to the tip's deflection); only where both ran (PyElastica may be missing)."""
    seen = _TIPS.setdefault((workload.workload, workload.n_elements, workload.batch, threads, steps), {})
    seen[code] = tip
    if OURS in seen and THEIRS in seen:
        deflection = float(np.linalg.norm(seen[THEIRS] - W.tip_rest_position_m()))
        assert float(np.linalg.norm(seen[OURS] - seen[THEIRS])) <= AGREEMENT_TOLERANCE * deflection
