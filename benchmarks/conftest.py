"""pytest-benchmark set-up for `pytest benchmarks --benchmark-only`.

TAICHI_RODS_BENCH_QUICK=1 selects a CI-sized subset (workloads 1 and 2, a batch of 2, few
rounds); TAICHI_RODS_BENCH_THREADS=1,2 picks the thread counts (default 1 and 2).
"""
import os

import pytest

QUICK_ENV = "TAICHI_RODS_BENCH_QUICK"
THREADS_ENV = "TAICHI_RODS_BENCH_THREADS"


def quick_mode() -> bool:
    return os.environ.get(QUICK_ENV, "").strip().lower() not in ("", "0", "false", "no")


def bench_threads() -> list[int]:
    raw = os.environ.get(THREADS_ENV, "").strip()
    if not raw:
        return [1, 2]
    return sorted({int(t) for t in raw.replace(" ", "").split(",") if t})


@pytest.fixture(scope="session")
def bench_plan():
    from taichi_rods_benchmarks.runner import FULL, QUICK

    return QUICK if quick_mode() else FULL


def pytest_report_header(config):
    return f"taichi-rods benchmarks: {'quick' if quick_mode() else 'full'} mode ({QUICK_ENV}), threads {bench_threads()}"
