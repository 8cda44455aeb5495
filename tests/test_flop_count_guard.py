"""The bench's peak-fraction bar holds only while the hand count of flops is of the kernel sources
on disk: a changed (or never counted) source fails the bar however fast the kernel runs."""
from taichi_rods_benchmarks import flops
from taichi_rods_benchmarks.runner import PEAK_BAR, bars


def peak_bar(limit):
    return [b for b in bars([], {}, [2], limit) if "FMA peak" in b["bar"]][0]


def test_a_count_of_other_sources_fails_the_peak_bar():
    _, key, need = PEAK_BAR
    fast = {f"fraction_{key}": 2 * need, f"fraction_{key}_threads": 2}
    assert peak_bar({**fast, "flops": {"count_matches_kernel_source": True}})["pass"] is True
    stale = peak_bar({**fast, "flops": {"count_matches_kernel_source": False}})
    assert stale["pass"] is False and stale["count_matches_kernel_source"] is False
    assert peak_bar({f"fraction_{key}": 0.5 * need, "flops": {"count_matches_kernel_source": True}})["pass"] is False


def test_the_guard_compares_every_counted_source_with_the_file_on_disk(monkeypatch):
    paths = list(flops.COUNTED_SOURCES)
    assert "taichi_rods/solver/kernels.py" in paths and "taichi_rods/solver/lanes.py" in paths
    now = {p: flops.source_sha256(p) for p in paths}
    assert all(now.values())  # each file is there to be hashed
    monkeypatch.setattr(flops, "COUNTED_SOURCES", dict(now))
    assert flops.count_matches_sources() and flops.breakdown()["count_matches_kernel_source"] is True
    monkeypatch.setattr(flops, "COUNTED_SOURCES", {**now, paths[0]: "0" * 64})
    assert not flops.count_matches_sources()
    monkeypatch.setattr(flops, "COUNTED_SOURCES", {**now, paths[1]: None})
    assert not flops.count_matches_sources()
