"""The bench compares with PyElastica as its users run it: a batch on t cores as t processes of
one numba thread each, a single system at its fastest thread count up to t."""
from taichi_rods_benchmarks.pyelastica_processes import shares
from taichi_rods_benchmarks.runner import ratios


def test_a_batch_splits_evenly_over_the_processes_and_none_is_empty():
    assert shares(16, 2) == [8, 8]
    assert shares(5, 2) == [3, 2]
    assert shares(1, 2) == [1]
    assert sum(shares(257, 4)) == 257 and max(shares(257, 4)) - min(shares(257, 4)) <= 1


def row(code, batch, threads, rate, processes=1):
    return {"workload": "w", "code": code, "n_elements": 50, "batch": batch, "threads": threads, "arch": "cpu",
            "element_steps_per_s": rate, "processes": processes}


def test_a_single_system_is_compared_with_pyelasticas_fastest_thread_count_up_to_ours():
    rows = [row("taichi_rods", 1, 1, 10.0), row("taichi_rods", 1, 2, 12.0),
            row("pyelastica", 1, 1, 2.0), row("pyelastica", 1, 2, 1.0)]
    got = {r["threads"]: r for r in ratios(rows)}
    assert got[1]["ratio"] == 5.0 and got[1]["pyelastica_threads"] == 1
    assert got[2]["ratio"] == 6.0 and got[2]["pyelastica_threads"] == 1  # its 2 threads were slower


def test_a_batch_is_compared_with_pyelastica_in_as_many_processes_as_threads():
    rows = [row("taichi_rods", 16, 2, 40.0), row("pyelastica", 16, 1, 2.0), row("pyelastica", 16, 2, 4.0, processes=2)]
    (r,) = [r for r in ratios(rows) if r["threads"] == 2]
    assert r["ratio"] == 10.0 and r["pyelastica_processes"] == 2


def test_the_lane_bar_compares_the_two_kernels_on_the_same_full_swimmers():
    from taichi_rods_benchmarks import workloads as W
    from taichi_rods_benchmarks.runner import LANE_BAR, bars

    name, workload, t, need = LANE_BAR
    rows = [{**row("taichi_rods", 8, t, rate), "workload": workload, "kernel": k}
            for k, rate in (("lanes", 3.0 * need), ("per system", 3.0))]
    (bar,) = [b for b in bars([], {}, [1, t], {}, rows) if "lane kernel" in b["bar"]]
    assert bar["measured_ratio"] == need and bar["pass"] is True
    rows[0]["element_steps_per_s"] = 2.9
    (bar,) = [b for b in bars([], {}, [1, t], {}, rows) if "lane kernel" in b["bar"]]
    assert bar["pass"] is False
    assert {w.kernel for w in W.workloads(quick=False) if w.workload == workload} == set(W.KERNELS)
