"""Time-step throughput of taichi_rods beside PyElastica on the same workloads.

- `benchmarks.workloads`: the workloads (rods, forces, time step), built identically in both codes.
- `benchmarks.flops`: floating-point operations per element-step of each kernel on each workload,
  counted from the stages' own source (`benchmarks.flop_trace`), and a Taichi FMA loop that
  measures the machine's sustained FP64 rate.
- `benchmarks.runner`: `run_bench(...)`, behind `taichi-rods bench`: timings, ratios, limit,
  projection, agreement, one JSON file and a table.
- `benchmarks/test_throughput.py`: the same workloads as pytest-benchmark cases
  (`pytest benchmarks --benchmark-only`; TAICHI_RODS_BENCH_QUICK=1 for a CI-sized subset).
"""
